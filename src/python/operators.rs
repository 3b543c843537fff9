//! Bindings for operator assembly: particles in, CSR arrays `(indptr, indices, data)` out.
//!
//! Each function takes the neighbour pattern of the targets among the sources (`pattern`, int64
//! `(indptr, indices)`), or finds it itself when none is given: every source within
//! `kernel.support * h` of each target, in one call with the assembly.

use std::sync::Arc;

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::convert::{
    cost, indices_from_i64, matrix_from_numpy, matrix_to_numpy, pattern_from_numpy, pattern_to_numpy, run_cancellable,
    MatrixArrays, PatternArrays,
};
use super::errors::to_py;
use super::kernels::PyKernel;
use super::particles::PyParticles;
use super::sparse::PyPattern;
use crate::neighbours::{NeighbourOptions, NeighbourSearch};
use crate::operators::pairwise::PairwiseForm;
use crate::operators::reproducing::{Smoothing, KERNEL_ORDERS as REPRODUCING_ORDERS};
use crate::operators::{bonet_lok, Assembly, AssemblyOptions, Functional, ReproducingOptions, RowFunctionals};
use crate::particles::Particles;
use crate::sparse::Pattern;
use crate::SphError;

/// A neighbour pattern: one kept in Rust (no copy, no check), or numpy `(indptr, indices)`.
#[derive(FromPyObject)]
pub enum PatternIn<'py> {
    Kept(Bound<'py, PyPattern>),
    Arrays(PyReadonlyArray1<'py, i64>, PyReadonlyArray1<'py, i64>),
}

/// The result's pattern as numpy arrays: views of the caller's kept pattern when the result is
/// on it (the two share it, read-only), else the result's own vectors, moved.
fn pattern_out<'py>(py: Python<'py>, pattern: Arc<Pattern>, given: &Option<PatternIn<'py>>) -> PatternArrays<'py> {
    match given {
        Some(PatternIn::Kept(kept)) if Arc::ptr_eq(&kept.get().inner, &pattern) => {
            (PyPattern::indptr(kept), PyPattern::indices(kept))
        }
        _ => pattern_to_numpy(py, pattern),
    }
}

/// The pattern of `targets` among `sources`: the given one (checked), or a search within the
/// kernel's support (of the sources among themselves when `targets` is `sources`).
fn neighbour_pattern(
    py: Python<'_>,
    targets: &Bound<'_, PyParticles>,
    sources: &Bound<'_, PyParticles>,
    radius: f64,
    given: &Option<PatternIn<'_>>,
) -> PyResult<Arc<Pattern>> {
    let (t, s) = (targets.get().view(), sources.get().view());
    let pattern = match given {
        Some(PatternIn::Kept(kept)) => kept.get().inner.clone(),
        Some(PatternIn::Arrays(indptr, indices)) => Arc::new(pattern_from_numpy(s.len(), indptr, indices)?),
        None => {
            let same = targets.is(sources);
            let work = s.len() as f64 * cost::BIN_POINT + t.len() as f64 * cost::SEARCH_ROW;
            run_cancellable(py, work, |interrupt| -> Result<Pattern, SphError> {
                let search = NeighbourSearch::new(&s, radius, &NeighbourOptions::default())?;
                let other = if same { None } else { Some(&t) };
                Ok(search.search_pooled(other, false, None, interrupt)?.0)
            })
            .map(Arc::new)?
        }
    };
    if pattern.nrows() != t.len() || pattern.ncols() != s.len() {
        return Err(to_py(SphError::invalid(
            "pattern",
            format!("is {} x {} for {} targets and {} sources", pattern.nrows(), pattern.ncols(), t.len(), s.len()),
        )));
    }
    Ok(pattern)
}

/// The radius the assembly needs: the kernel's support, `kernel.support * h`.
fn support_radius(kernel: &PyKernel, h: f64) -> PyResult<f64> {
    crate::kernels::check_h(h).map_err(to_py)?;
    Ok(kernel.inner.support() * h)
}

fn pairwise_form(form: &str, eta: f64) -> Result<Option<PairwiseForm>, SphError> {
    Ok(Some(match form {
        "corrected_gradient" => return Ok(None),
        "interpolation" => PairwiseForm::Interpolation { shepard: false },
        "shepard" => PairwiseForm::Interpolation { shepard: true },
        "gradient" => PairwiseForm::Gradient,
        "direct" => PairwiseForm::DirectLaplacian,
        "brookshaw" => PairwiseForm::Brookshaw { eta },
        other => return Err(SphError::invalid("form", format!("unknown pairwise form {other:?}"))),
    }))
}

/// Kernel-sum operators: "interpolation", "shepard", "gradient", "direct", "brookshaw", and
/// "corrected_gradient" (Bonet-Lok). Returns `(indptr, indices, [data, ...])`: one pattern and
/// the values of each output (one per axis for the gradients).
#[pyfunction]
#[pyo3(signature = (form, targets, sources, kernel, h, *, pattern=None, eta=0.1))]
#[allow(clippy::type_complexity)]
pub fn assemble_pairwise<'py>(
    py: Python<'py>,
    form: &str,
    targets: &Bound<'py, PyParticles>,
    sources: &Bound<'py, PyParticles>,
    kernel: &PyKernel,
    h: f64,
    pattern: Option<PatternIn<'py>>,
    eta: f64,
) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, Vec<Bound<'py, PyArray1<f64>>>)> {
    let form = pairwise_form(form, eta).map_err(to_py)?;
    let arc = neighbour_pattern(py, targets, sources, support_radius(kernel, h)?, &pattern)?;
    let (t, s, k) = (targets.get().view(), sources.get().view(), &kernel.inner);
    let mats = run_cancellable(py, arc.nnz() as f64 * cost::PAIRWISE_ENTRY, |interrupt| {
        let assembly = Assembly::new(&t, &s, &arc, k, h)?;
        let options = AssemblyOptions { interrupt };
        match form {
            None => assembly.bonet_lok_gradient(&options),
            Some(form) => assembly.pairwise(form, &options),
        }
    })?;
    let data: Vec<_> = mats.into_iter().map(|m| m.into_parts().1.into_pyarray(py)).collect();
    let (indptr, indices) = pattern_out(py, arc, &pattern);
    Ok((indptr, indices, data))
}

/// The radial kernel derivatives the named assembly evaluates in `dim` dimensions (the
/// pairwise forms as in `assemble_pairwise`, and "reproducing").
#[pyfunction]
pub fn kernel_orders(form: &str, dim: usize) -> PyResult<Vec<usize>> {
    if form == "reproducing" {
        return Ok(REPRODUCING_ORDERS.to_vec());
    }
    Ok(match pairwise_form(form, 0.1).map_err(to_py)? {
        Some(f) => f.kernel_orders(dim).to_vec(),
        None => bonet_lok::KERNEL_ORDERS.to_vec(),
    })
}

/// A smoothing length from Python: one number for every row, or one per target.
#[derive(FromPyObject)]
pub enum SmoothingIn<'py> {
    Uniform(f64),
    PerTarget(PyReadonlyArray1<'py, f64>),
}

/// Polynomial-reproducing weights of `sum_a second[a] u_aa + sum_a first[a] u_a + value u`, or
/// with `directions` (k, dim) the derivative along each row's own direction (Neumann rows), at
/// every target or at the targets `rows` only (row k of the result is target `rows[k]`).
/// `h` is one length, or one per target (each row then weighs by its own h). Returns
/// `(indptr, indices, data)`.
#[pyfunction]
#[pyo3(signature = (targets, sources, kernel, h, degree, *, pattern=None, rows=None, second=[0.0; 3], first=[0.0; 3], value=0.0, directions=None))]
#[allow(clippy::too_many_arguments)]
pub fn assemble_reproducing<'py>(
    py: Python<'py>,
    targets: &Bound<'py, PyParticles>,
    sources: &Bound<'py, PyParticles>,
    kernel: &PyKernel,
    h: SmoothingIn<'py>,
    degree: usize,
    pattern: Option<PatternIn<'py>>,
    rows: Option<PyReadonlyArray1<'py, i64>>,
    second: [f64; 3],
    first: [f64; 3],
    value: f64,
    directions: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<MatrixArrays<'py>> {
    let h = match &h {
        SmoothingIn::Uniform(v) => Smoothing::Uniform(*v),
        SmoothingIn::PerTarget(a) => Smoothing::PerTarget(a.as_slice()?),
    };
    let arc = neighbour_pattern(py, targets, sources, support_radius(kernel, h.largest())?, &pattern)?;
    let (t, s, k) = (targets.get().view(), sources.get().view(), &kernel.inner);
    let rows = match &rows {
        Some(r) => Some(indices_from_i64(r.as_slice()?, "rows").map_err(to_py)?),
        None => None,
    };
    let per_row = match &directions {
        Some(d) => Some(directional(d, &t, rows.as_ref().map_or(t.len(), Vec::len), [second, first, [value; 3]])?),
        None => None,
    };
    let functionals = match &per_row {
        Some(fs) => RowFunctionals::PerRow(fs),
        None => RowFunctionals::Same(Functional { second, first, value }),
    };
    let entries = match &rows {
        Some(r) => r.iter().map(|&i| arc.span(i.min(arc.nrows().saturating_sub(1))).len()).sum(),
        None => arc.nnz(),
    };
    let terms = crate::operators::reproducing::basis_size(t.dim(), degree) as f64;
    let matrix = run_cancellable(py, entries as f64 * terms * cost::REPRODUCING_ENTRY_TERM, |interrupt| {
        // every row with its own functional: selected (a pattern of its own), as before
        let all: Vec<usize>;
        let rows = match (&rows, functionals) {
            (None, RowFunctionals::PerRow(_)) => {
                all = (0..t.len()).collect();
                Some(all.as_slice())
            }
            (rows, _) => rows.as_deref(),
        };
        let assembly = Assembly::new(&t, &s, &arc, k, h)?;
        let options = ReproducingOptions { degree, interrupt, ..Default::default() };
        match rows {
            Some(rows) => assembly.reproducing_rows(rows, functionals, &options),
            None => assembly.reproducing(functionals, &options),
        }
    })?;
    drop(arc);
    let (result_pattern, data) = matrix.into_parts();
    let (indptr, indices) = pattern_out(py, result_pattern, &pattern);
    Ok((indptr, indices, data.into_pyarray(py)))
}

/// One directional functional per row from `directions` (k, dim); the uniform coefficients
/// must then all be zero.
fn directional(
    directions: &PyReadonlyArray2<'_, f64>,
    targets: &Particles,
    rows: usize,
    uniform: [[f64; 3]; 3],
) -> PyResult<Vec<Functional>> {
    let dim = targets.dim();
    if uniform.iter().flatten().any(|&c| c != 0.0) {
        return Err(to_py(SphError::invalid("directions", "replace second, first and value: give one or the other")));
    }
    if directions.shape() != [rows, dim] {
        return Err(to_py(SphError::invalid(
            "directions",
            format!("must have shape ({rows}, {dim}), got {:?}", directions.shape()),
        )));
    }
    Ok(directions
        .as_slice()?
        .chunks_exact(dim)
        .map(|d| {
            let mut first = [0.0; 3];
            first[..dim].copy_from_slice(d);
            Functional::directional(first)
        })
        .collect())
}

/// `R^T diag(weights) R` for the CSR matrix `R` (`ncols` columns; int64 `indptr`, `indices`,
/// float64 `data`) and one finite weight per row: the residual damping's matrix, as CSR arrays
/// in canonical form. Interruptible; an allocation that fails is a MemoryError.
#[pyfunction]
pub fn weighted_gram<'py>(
    py: Python<'py>,
    ncols: usize,
    indptr: PyReadonlyArray1<'py, i64>,
    indices: PyReadonlyArray1<'py, i64>,
    data: PyReadonlyArray1<'py, f64>,
    weights: PyReadonlyArray1<'py, f64>,
) -> PyResult<MatrixArrays<'py>> {
    let r = matrix_from_numpy(ncols, &indptr, &indices, &data)?;
    let weights = weights.as_slice()?;
    if let Some(bad) = weights.iter().position(|w| !w.is_finite()) {
        return Err(to_py(SphError::invalid("weights", format!("must be finite, got {} at row {bad}", weights[bad]))));
    }
    // each entry of R meets about a row's worth of entries of R^T
    let rows = r.nrows().max(1) as f64;
    let work = r.nnz() as f64 * (r.nnz() as f64 / rows) * cost::ROW_ENTRY;
    let gram =
        run_cancellable(py, work, |interrupt| crate::sparse::product::weighted_gram(r.csr(), weights, interrupt))?;
    Ok(matrix_to_numpy(py, gram))
}
