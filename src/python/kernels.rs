//! `sphkit._native.Kernel`: the Rust kernel behind `sphkit.Kernel`.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::errors::to_py;
use crate::kernels::{Kernel, KernelName, KernelSpec, WEpsNormalisation};
use crate::SphError;

#[pyclass(name = "Kernel", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyKernel {
    pub(crate) inner: Kernel,
}

#[pymethods]
impl PyKernel {
    #[new]
    #[pyo3(signature = (name, dim, *, truncation=None, renormalise=None, normalisation=None))]
    fn new(
        name: &str,
        dim: i64,
        truncation: Option<f64>,
        renormalise: Option<bool>,
        normalisation: Option<&str>,
    ) -> PyResult<Self> {
        let kernel_name: KernelName = name.parse().map_err(to_py)?;
        let only_for = |option: &'static str, owner: KernelName| {
            to_py(SphError::invalid(option, format!("applies only to the {owner} kernel, not {name:?}")))
        };
        let mut spec = KernelSpec::new(kernel_name);
        if truncation.is_some() || renormalise.is_some() {
            if kernel_name != KernelName::Gaussian {
                let option = if truncation.is_some() { "truncation" } else { "renormalise" };
                return Err(only_for(option, KernelName::Gaussian));
            }
            spec.truncation = truncation.unwrap_or(spec.truncation);
            spec.renormalise = renormalise.unwrap_or(false);
        }
        if let Some(n) = normalisation {
            if kernel_name != KernelName::WEps {
                return Err(only_for("normalisation", KernelName::WEps));
            }
            spec.normalisation = match n {
                "unit" => WEpsNormalisation::Unit,
                "paper" => WEpsNormalisation::Paper,
                other => {
                    return Err(to_py(SphError::invalid(
                        "normalisation",
                        format!("must be \"unit\" or \"paper\", got {other:?}"),
                    )))
                }
            };
        }
        let dim = usize::try_from(dim).unwrap_or(0);
        Ok(PyKernel { inner: Kernel::new(&spec, dim).map_err(to_py)? })
    }

    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name().as_str()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    #[getter]
    fn support(&self) -> f64 {
        self.inner.support()
    }
    #[getter]
    fn sigma(&self) -> f64 {
        self.inner.sigma()
    }
    #[getter]
    fn h_power(&self) -> i32 {
        self.inner.h_power()
    }
    #[getter]
    fn continuous_at_edge(&self) -> bool {
        self.inner.continuous_at_edge()
    }
    #[getter]
    fn smoothness(&self) -> Option<u32> {
        self.inner.smoothness()
    }

    /// d^order W / dr^order at the distances `r` (1-D, contiguous float64).
    fn eval<'py>(
        &self,
        py: Python<'py>,
        r: PyReadonlyArray1<'py, f64>,
        h: f64,
        order: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let r = r.as_slice()?;
        let out = output(py, r.len());
        {
            let mut rw = out.readwrite();
            let o = rw.as_slice_mut()?;
            py.detach(|| self.inner.eval_many(r, h, order, o)).map_err(to_py)?;
        }
        Ok(out)
    }

    /// Gradient of W at displacement vectors `dx` of shape (N, dim).
    fn gradient<'py>(
        &self,
        py: Python<'py>,
        dx: PyReadonlyArray2<'py, f64>,
        h: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let shape = dx.shape().to_vec();
        let dx = dx.as_slice()?;
        let out = output(py, dx.len());
        {
            let mut rw = out.readwrite();
            let o = rw.as_slice_mut()?;
            py.detach(|| self.inner.gradient_many(dx, h, o)).map_err(to_py)?;
        }
        out.reshape([shape[0], shape[1]])
    }
}

/// A numpy-allocated output (numpy asks the kernel for huge pages on large arrays, which saves
/// most of the page faults a fresh Vec would take), every entry written before it is read.
fn output(py: Python<'_>, len: usize) -> Bound<'_, PyArray1<f64>> {
    // SAFETY: the caller fills every element before the array reaches Python.
    unsafe { PyArray1::<f64>::new(py, len, false) }
}
