//! Bindings for operator assembly: particles in, CSR arrays `(indptr, indices, data)` out.
//!
//! `_native.Assembly` holds what the forms share, as the core's [`Assembly`] does, and has a
//! method per form. It takes the neighbour pattern of the targets among the sources (`pattern`:
//! kept in Rust, or int64 `(indptr, indices)`), or finds it at each assembly when none is
//! given: every source within `kernel.support * h` of each target, in one call with the
//! assembly.

use std::sync::Arc;

use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::convert::{
    copy_of, cost, indices_from_i64, matrix_from_numpy, matrix_to_numpy, pattern_from_numpy, pattern_to_numpy, run,
    run_cancellable, MatrixArrays, MatrixIn, PatternArrays,
};
use super::errors::to_py;
use super::kernels::PyKernel;
use super::particles::PyParticles;
use super::sparse::PyPattern;
use crate::interrupt::Interrupt;
use crate::neighbours::{NeighbourOptions, NeighbourSearch};
use crate::operators::pairwise::PairwiseForm;
use crate::operators::reproducing::{Smoothing, KERNEL_ORDERS as REPRODUCING_ORDERS};
use crate::operators::{bonet_lok, Assembly, AssemblyOptions, Functional, ReproducingOptions, RowFunctionals};
use crate::sparse::{CsrMatrix, CsrRef, Pattern};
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

/// The radial kernel derivatives the named assembly evaluates in `dim` dimensions (the
/// pairwise forms as in `Assembly.pairwise`, and "reproducing").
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

/// The smoothing length a [`PyAssembly`] holds.
#[derive(Debug)]
enum HeldSmoothing {
    Uniform(f64),
    PerTarget(Vec<f64>),
}

impl HeldSmoothing {
    fn view(&self) -> Smoothing<'_> {
        match self {
            HeldSmoothing::Uniform(h) => Smoothing::Uniform(*h),
            HeldSmoothing::PerTarget(hs) => Smoothing::PerTarget(hs),
        }
    }
}

/// The neighbour pattern a [`PyAssembly`] holds as given: read (and checked) at each
/// assembly, as a pattern passed with the call would be.
#[derive(Debug)]
enum HeldPattern {
    Kept(Py<PyPattern>),
    Arrays(Py<PyArray1<i64>>, Py<PyArray1<i64>>),
}

impl HeldPattern {
    fn new(given: PatternIn<'_>) -> HeldPattern {
        match given {
            PatternIn::Kept(kept) => HeldPattern::Kept(kept.unbind()),
            PatternIn::Arrays(indptr, indices) => HeldPattern::Arrays(
                indptr.as_unbound().clone_ref(indptr.py()),
                indices.as_unbound().clone_ref(indices.py()),
            ),
        }
    }

    fn bind<'py>(&self, py: Python<'py>) -> PyResult<PatternIn<'py>> {
        Ok(match self {
            HeldPattern::Kept(kept) => PatternIn::Kept(kept.bind(py).clone()),
            HeldPattern::Arrays(indptr, indices) => {
                PatternIn::Arrays(indptr.bind(py).try_readonly()?, indices.bind(py).try_readonly()?)
            }
        })
    }
}

/// The inputs every operator form shares: target and source particles (volumes on the
/// sources), the kernel, `h` (one length, or one per target) and the neighbour pattern of
/// the targets among the sources (`pattern`: kept in Rust or int64 `(indptr, indices)`;
/// without one, each assembly searches within `kernel.support * h` itself). Each form is a
/// method; results are CSR arrays on the pattern.
#[pyclass(name = "Assembly", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyAssembly {
    targets: Py<PyParticles>,
    sources: Py<PyParticles>,
    kernel: Py<PyKernel>,
    h: HeldSmoothing,
    pattern: Option<HeldPattern>,
}

impl PyAssembly {
    /// `f` of the core's assembly on the pattern (the held one, checked, or a search's), run
    /// with the GIL released and cancellable when its estimated work (`work` of the pattern,
    /// ns) is long; and the held pattern, which the result's pattern arrays may view.
    fn run<'py, T: Send>(
        &self,
        py: Python<'py>,
        work: impl FnOnce(&Pattern) -> f64,
        f: impl FnOnce(&Assembly<'_>, &Interrupt) -> Result<T, SphError> + Send,
    ) -> PyResult<(T, Option<PatternIn<'py>>)> {
        let given = self.pattern.as_ref().map(|p| p.bind(py)).transpose()?;
        let (targets, sources) = (self.targets.bind(py), self.sources.bind(py));
        let kernel = &self.kernel.get().inner;
        let arc = neighbour_pattern(py, targets, sources, kernel.support() * self.h.view().largest(), &given)?;
        let (t, s) = (targets.get().view(), sources.get().view());
        let h = self.h.view();
        let out = run_cancellable(py, work(&arc), |interrupt| f(&Assembly::new(&t, &s, &arc, kernel, h)?, interrupt))?;
        Ok((out, given))
    }
}

#[pymethods]
impl PyAssembly {
    #[new]
    #[pyo3(signature = (targets, sources, kernel, h, *, pattern=None))]
    fn new(
        targets: Bound<'_, PyParticles>,
        sources: Bound<'_, PyParticles>,
        kernel: Bound<'_, PyKernel>,
        h: SmoothingIn<'_>,
        pattern: Option<PatternIn<'_>>,
    ) -> PyResult<PyAssembly> {
        let h = match h {
            SmoothingIn::Uniform(h) => HeldSmoothing::Uniform(h),
            SmoothingIn::PerTarget(hs) => HeldSmoothing::PerTarget(copy_of(hs.as_slice()?, "h").map_err(to_py)?),
        };
        // the search radius needs a valid h; the rest is checked with the pattern, at assembly
        crate::kernels::check_h(h.view().largest()).map_err(to_py)?;
        Ok(PyAssembly {
            targets: targets.unbind(),
            sources: sources.unbind(),
            kernel: kernel.unbind(),
            h,
            pattern: pattern.map(HeldPattern::new),
        })
    }

    /// Kernel-sum operators: "interpolation", "shepard", "gradient", "direct", "brookshaw"
    /// (`eta` in units of h), and "corrected_gradient" (Bonet-Lok). Returns
    /// `(indptr, indices, [data, ...])`: one pattern and the values of each output (one per
    /// axis for the gradients).
    #[pyo3(signature = (form, eta=0.1))]
    #[allow(clippy::type_complexity)]
    fn pairwise<'py>(
        &self,
        py: Python<'py>,
        form: &str,
        eta: f64,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, Vec<Bound<'py, PyArray1<f64>>>)> {
        let form = pairwise_form(form, eta).map_err(to_py)?;
        let work = |pattern: &Pattern| pattern.nnz() as f64 * cost::PAIRWISE_ENTRY;
        let (mats, given) = self.run(py, work, |assembly, interrupt| {
            let options = AssemblyOptions { interrupt };
            match form {
                None => assembly.bonet_lok_gradient(&options),
                Some(form) => assembly.pairwise(form, &options),
            }
        })?;
        let pattern = mats[0].pattern().clone();
        let data: Vec<_> = mats.into_iter().map(|m| m.into_parts().1.into_pyarray(py)).collect();
        let (indptr, indices) = pattern_out(py, pattern, &given);
        Ok((indptr, indices, data))
    }

    /// Polynomial-reproducing weights of a functional, exact to `degree`: `functional` is
    /// `(second, first, value)` for `sum_a second[a] u_aa + sum_a first[a] u_a + value u` at
    /// every row, or `directions` (k, dim) for the derivative along each row's own direction
    /// (Neumann rows); at every target or at the targets `rows` only (row k of the result is
    /// target `rows[k]`). Returns `(indptr, indices, data)`.
    #[pyo3(signature = (degree, functional, rows=None))]
    fn reproducing<'py>(
        &self,
        py: Python<'py>,
        degree: usize,
        functional: FunctionalIn<'py>,
        rows: Option<PyReadonlyArray1<'py, i64>>,
    ) -> PyResult<MatrixArrays<'py>> {
        let targets = self.targets.get().view();
        let rows = match &rows {
            Some(r) => Some(indices_from_i64(r.as_slice()?, "rows").map_err(to_py)?),
            None => None,
        };
        let n_rows = rows.as_ref().map_or(targets.len(), Vec::len);
        let per_row: Vec<Functional>;
        let functionals = match functional {
            FunctionalIn::Coefficients(second, first, value) => {
                RowFunctionals::Same(Functional { second, first, value })
            }
            FunctionalIn::Directions(directions) => {
                per_row = directional(&directions, targets.dim(), n_rows)?;
                RowFunctionals::PerRow(&per_row)
            }
        };
        // every row with its own functional: selected (a pattern of its own, moved to numpy)
        let all: Vec<usize>;
        let rows = match (&rows, functionals) {
            (None, RowFunctionals::PerRow(_)) => {
                all = (0..targets.len()).collect();
                Some(all.as_slice())
            }
            (rows, _) => rows.as_deref(),
        };
        let terms = crate::operators::reproducing::basis_size(targets.dim(), degree) as f64;
        let work = |pattern: &Pattern| {
            let entries: usize = match rows {
                Some(r) => r.iter().map(|&i| pattern.span(i.min(pattern.nrows().saturating_sub(1))).len()).sum(),
                None => pattern.nnz(),
            };
            entries as f64 * terms * cost::REPRODUCING_ENTRY_TERM
        };
        let (matrix, given) = self.run(py, work, |assembly, interrupt| {
            let options = ReproducingOptions { degree, interrupt, ..Default::default() };
            match rows {
                Some(rows) => assembly.reproducing_rows(rows, functionals, &options),
                None => assembly.reproducing(functionals, &options),
            }
        })?;
        let (result_pattern, data) = matrix.into_parts();
        let (indptr, indices) = pattern_out(py, result_pattern, &given);
        Ok((indptr, indices, data.into_pyarray(py)))
    }
}

/// A functional from Python: one for every row, or one direction per row.
#[derive(FromPyObject)]
pub enum FunctionalIn<'py> {
    /// `(second, first, value)`.
    Coefficients([f64; 3], [f64; 3], f64),
    /// `(k, dim)` directions: the derivative along each row's own.
    Directions(PyReadonlyArray2<'py, f64>),
}

/// One directional functional per row from `directions` (rows, dim).
fn directional(directions: &PyReadonlyArray2<'_, f64>, dim: usize, rows: usize) -> PyResult<Vec<Functional>> {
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
/// in canonical form; its rows `rows` only (row k is row `rows[k]`), and with `base` (CSR
/// arrays of one row per result row, at least `ncols` columns: `base_ncols`) the sum `base +
/// scale G[rows]` in one pass. Interruptible; an allocation that fails is a MemoryError.
#[pyfunction]
#[pyo3(signature = (ncols, indptr, indices, data, weights, *, rows=None, base=None, base_ncols=None, scale=1.0))]
#[allow(clippy::too_many_arguments)]
pub fn weighted_gram<'py>(
    py: Python<'py>,
    ncols: usize,
    indptr: PyReadonlyArray1<'py, i64>,
    indices: PyReadonlyArray1<'py, i64>,
    data: PyReadonlyArray1<'py, f64>,
    weights: PyReadonlyArray1<'py, f64>,
    rows: Option<PyReadonlyArray1<'py, i64>>,
    base: Option<MatrixIn<'py>>,
    base_ncols: Option<usize>,
    scale: f64,
) -> PyResult<MatrixArrays<'py>> {
    let r = matrix_from_numpy(ncols, &indptr, &indices, &data)?;
    let weights = weights.as_slice()?;
    if let Some(bad) = weights.iter().position(|w| !w.is_finite()) {
        return Err(to_py(SphError::invalid("weights", format!("must be finite, got {} at row {bad}", weights[bad]))));
    }
    if !scale.is_finite() {
        return Err(to_py(SphError::invalid("scale", format!("must be finite, got {scale}"))));
    }
    let rows = match &rows {
        Some(rows) => Some(indices_from_i64(rows.as_slice()?, "rows").map_err(to_py)?),
        None => None,
    };
    let nrows = rows.as_ref().map_or(ncols, Vec::len);
    let base = match &base {
        Some((p, i, d)) => matrix_from_numpy(base_ncols.unwrap_or(ncols), p, i, d)?,
        None if base_ncols.is_some() => {
            return Err(to_py(SphError::invalid("base_ncols", "is the column count of base: give base too")));
        }
        None => CsrMatrix::new(
            Arc::new(Pattern::try_new(ncols, vec![0; nrows + 1], Vec::new()).map_err(to_py)?),
            Vec::new(),
        )
        .map_err(to_py)?,
    };
    // each selected row of the Gram matrix sums about a row of R for each entry of a row of R
    let per_row = r.nnz() as f64 / r.nrows().max(1) as f64;
    let work = nrows as f64 * per_row * per_row * cost::ROW_ENTRY;
    let gram = run_cancellable(py, work, |interrupt| {
        crate::sparse::product::add_weighted_gram(base.csr(), scale, r.csr(), weights, rows.as_deref(), interrupt)
    })?;
    Ok(matrix_to_numpy(py, gram))
}

/// How much of each row's l1 norm its entry in column `columns[k]` holds, for the CSR arrays
/// of an `ncols`-column matrix (int64 `indptr`, `indices`, float64 `data`): the diagonal's share
/// of each operator row (0 for an empty row), computed in parallel with the GIL released.
#[pyfunction]
pub fn diagonal_shares<'py>(
    py: Python<'py>,
    ncols: usize,
    matrix: MatrixIn<'py>,
    columns: PyReadonlyArray1<'py, i64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (indptr, indices, data) = &matrix;
    let indptr = indices_from_i64(indptr.as_slice()?, "indptr").map_err(to_py)?;
    let indices = indices_from_i64(indices.as_slice()?, "indices").map_err(to_py)?;
    let columns = indices_from_i64(columns.as_slice()?, "columns").map_err(to_py)?;
    let a = CsrRef::try_new(ncols, &indptr, &indices, data.as_slice()?).map_err(to_py)?;
    let shares = run(py, a.nnz() as f64 * cost::ROW_ENTRY, || a.diagonal_shares(&columns)).map_err(to_py)?;
    Ok(shares.into_pyarray(py))
}
