//! Bindings for operator assembly: arrays in, CSR triples (data, indices, indptr) out.

use std::borrow::Cow;

use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::errors::to_py;
use super::kernels::PyKernel;
use crate::operators::pairwise::{self, PairwiseForm};
use crate::operators::{bonet_lok, reproducing, Functional, Neighbourhood, Particles, ReproducingOptions};
use crate::sparse::CsrMatrix;
use crate::SphError;

type Csr<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>);

fn to_csr(py: Python<'_>, m: CsrMatrix) -> Csr<'_> {
    let idx = |v: Vec<usize>| v.into_iter().map(|x| x as i64).collect::<Vec<i64>>().into_pyarray(py);
    (m.data.into_pyarray(py), idx(m.indices), idx(m.indptr))
}

/// The int64 index array as usize: borrowed as it is on 64-bit targets (bytemuck checks size
/// and alignment), copied elsewhere. Negative entries are rejected here, ranges by Neighbourhood.
fn indices<'a>(name: &'static str, a: &'a PyReadonlyArray1<'_, i64>) -> PyResult<Cow<'a, [usize]>> {
    let raw = a.as_slice()?;
    // the OR of all entries is negative iff one is (a vectorised pass); which one only on failure
    if raw.iter().fold(0, |acc, &v| acc | v) < 0 {
        let v = raw.iter().find(|&&v| v < 0).unwrap();
        return Err(to_py(SphError::invalid(name, format!("has a negative entry {v}"))));
    }
    Ok(match bytemuck::try_cast_slice::<i64, usize>(raw) {
        Ok(same) => Cow::Borrowed(same),
        Err(_) => Cow::Owned(raw.iter().map(|&v| v as usize).collect()),
    })
}

/// Inputs shared by every assembly: targets, sources with volumes, neighbour CSR.
struct Inputs<'a> {
    targets: Particles<'a>,
    sources: Particles<'a>,
    indptr: Cow<'a, [usize]>,
    indices: Cow<'a, [usize]>,
}

impl<'a> Inputs<'a> {
    fn new(
        targets: &'a PyReadonlyArray2<'_, f64>,
        sources: &'a PyReadonlyArray2<'_, f64>,
        volumes: &'a PyReadonlyArray1<'_, f64>,
        indptr: &'a PyReadonlyArray1<'_, i64>,
        nbr: &'a PyReadonlyArray1<'_, i64>,
    ) -> PyResult<Inputs<'a>> {
        let dim = sources.shape()[1];
        if targets.shape()[1] != dim {
            return Err(to_py(SphError::invalid("targets", "must have as many columns as the sources")));
        }
        let sources = Particles::new(sources.as_slice()?, volumes.as_slice()?, dim).map_err(to_py)?;
        let targets = Particles::points_only(targets.as_slice()?, dim).map_err(to_py)?;
        Ok(Inputs { targets, sources, indptr: indices("indptr", indptr)?, indices: indices("indices", nbr)? })
    }
    fn neighbourhood(&self) -> PyResult<Neighbourhood<'_>> {
        Neighbourhood::new(&self.indptr, &self.indices, self.sources.len()).map_err(to_py)
    }
}

/// Kernel-sum operators: "interpolation", "shepard", "gradient", "direct", "brookshaw", and
/// "corrected_gradient" (Bonet-Lok); one CSR per output (per axis for the gradients).
#[pyfunction]
#[pyo3(signature = (form, targets, sources, volumes, indptr, indices, kernel, h, eta=0.1))]
pub fn assemble_pairwise<'py>(
    py: Python<'py>,
    form: &str,
    targets: PyReadonlyArray2<'py, f64>,
    sources: PyReadonlyArray2<'py, f64>,
    volumes: PyReadonlyArray1<'py, f64>,
    indptr: PyReadonlyArray1<'py, i64>,
    indices: PyReadonlyArray1<'py, i64>,
    kernel: &PyKernel,
    h: f64,
    eta: f64,
) -> PyResult<Vec<Csr<'py>>> {
    let inputs = Inputs::new(&targets, &sources, &volumes, &indptr, &indices)?;
    let nbr = inputs.neighbourhood()?;
    let (t, src, k) = (&inputs.targets, &inputs.sources, &kernel.inner);
    let form = match form {
        "corrected_gradient" => {
            let mats = py.detach(|| bonet_lok::assemble(t, src, &nbr, k, h)).map_err(to_py)?;
            return Ok(mats.into_iter().map(|m| to_csr(py, m)).collect());
        }
        "interpolation" => PairwiseForm::Interpolation { shepard: false },
        "shepard" => PairwiseForm::Interpolation { shepard: true },
        "gradient" => PairwiseForm::Gradient,
        "direct" => PairwiseForm::DirectLaplacian,
        "brookshaw" => PairwiseForm::Brookshaw { eta },
        other => return Err(to_py(SphError::invalid("form", format!("unknown pairwise form {other:?}")))),
    };
    let mats = py.detach(|| pairwise::assemble(form, t, src, &nbr, k, h)).map_err(to_py)?;
    Ok(mats.into_iter().map(|m| to_csr(py, m)).collect())
}

/// Polynomial-reproducing weights of sum_a second[a] u_aa + sum_a first[a] u_a + value u:
/// the values only, in the order of `indices` (the caller keeps the pattern).
#[pyfunction]
#[pyo3(signature = (targets, sources, volumes, indptr, indices, kernel, h, second, first, value, degree))]
pub fn assemble_reproducing<'py>(
    py: Python<'py>,
    targets: PyReadonlyArray2<'py, f64>,
    sources: PyReadonlyArray2<'py, f64>,
    volumes: PyReadonlyArray1<'py, f64>,
    indptr: PyReadonlyArray1<'py, i64>,
    indices: PyReadonlyArray1<'py, i64>,
    kernel: &PyKernel,
    h: f64,
    second: [f64; 3],
    first: [f64; 3],
    value: f64,
    degree: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let inputs = Inputs::new(&targets, &sources, &volumes, &indptr, &indices)?;
    let nbr = inputs.neighbourhood()?;
    let functional = Functional { second, first, value };
    let options = ReproducingOptions { degree, ..Default::default() };
    // SAFETY: `fill` writes every value before the array is returned; on error it is dropped.
    let out = unsafe { PyArray1::<f64>::new(py, inputs.indices.len(), false) };
    {
        let mut rw = out.readwrite();
        let data = rw.as_slice_mut()?;
        py.detach(|| {
            reproducing::fill(&inputs.targets, &inputs.sources, &nbr, &kernel.inner, h, &functional, &options, data)
        })
        .map_err(to_py)?;
    }
    Ok(out)
}
