//! `sphkit._native.Kernel`: the Rust kernel behind `sphkit.Kernel`.

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::convert::{cost, run_cancellable};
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

    /// d^order W / dr^order at the distances `r` (1-D, contiguous float64), written into `out`
    /// (same length; allocated by the caller, so that numpy's own MemoryError reaches Python).
    /// Ctrl-C ends a long batch with KeyboardInterrupt (`out` then partly written).
    fn eval(
        &self,
        py: Python<'_>,
        r: PyReadonlyArray1<'_, f64>,
        h: f64,
        order: usize,
        mut out: PyReadwriteArray1<'_, f64>,
    ) -> PyResult<()> {
        let r = r.as_slice()?;
        let o = out.as_slice_mut()?;
        if o.len() != r.len() {
            return Err(to_py(SphError::invalid("out", format!("must have {} entries, got {}", r.len(), o.len()))));
        }
        // on the parallel pool when large, Ctrl-C ending it between chunks
        run_cancellable(py, r.len() as f64 * cost::KERNEL_VALUE, |interrupt| {
            self.inner.eval_many(r, h, order, o, interrupt)
        })
    }

    /// Gradient of W at displacement vectors `dx` of shape (N, dim), written into `out` (the
    /// same shape, allocated by the caller). Ctrl-C ends it as `eval`.
    fn gradient(
        &self,
        py: Python<'_>,
        dx: PyReadonlyArray2<'_, f64>,
        h: f64,
        mut out: PyReadwriteArray2<'_, f64>,
    ) -> PyResult<()> {
        if out.shape() != dx.shape() {
            return Err(to_py(SphError::invalid(
                "out",
                format!("must have shape {:?}, got {:?}", dx.shape(), out.shape()),
            )));
        }
        let dx = dx.as_slice()?;
        let o = out.as_slice_mut()?;
        run_cancellable(py, dx.len() as f64 * cost::KERNEL_VALUE, |interrupt| {
            self.inner.gradient_many(dx, h, o, interrupt)
        })
    }
}
