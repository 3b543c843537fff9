//! `sphkit._native.solve_iterative`: the Krylov solves behind `sphkit.solve(method="gmres" |
//! "bicgstab" | "cg")`. Right-hand sides travel as (k, n) arrays, as for the direct solves; the
//! preconditioner is built once for all k.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::convert::{copy_of, cost, indices_from_i64, run_interruptible, seconds_dict, MatrixIn};
use super::errors::to_py;
use super::solve::{rhs_parts, Pattern};
use crate::error::SphError;
use crate::solve::amg::AmgOptions;
use crate::solve::iterative::{IterativeOptions, IterativeSolver};
use crate::sparse::{CsrMatrix, SquareView};

/// The outcome of `solve_iterative`: `x` (shape (k, n)), per column the iterations and the
/// relative residual history, the worst true relative residual and backward error, and the
/// hierarchy's shape.
#[pyclass(name = "IterativeReport", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyIterativeReport {
    #[pyo3(get)]
    x: Py<PyArray2<f64>>,
    #[pyo3(get)]
    iterations: Vec<usize>,
    histories: Vec<Vec<f64>>,
    #[pyo3(get)]
    relative_residual: f64,
    #[pyo3(get)]
    backward_error: f64,
    #[pyo3(get)]
    method: &'static str,
    #[pyo3(get)]
    preconditioner: &'static str,
    #[pyo3(get)]
    levels: usize,
    /// The multigrid's finest smoother at the end ("" without multigrid).
    #[pyo3(get)]
    smoother: &'static str,
    /// Iterations after which the smoother switched to block ILU(0) (None: it did not).
    #[pyo3(get)]
    escalated_after: Option<usize>,
    #[pyo3(get)]
    operator_complexity: f64,
    times: [(&'static str, f64); 2],
}

#[pymethods]
impl PyIterativeReport {
    /// One float64 array per column: the relative residual after each iteration.
    #[getter]
    fn residual_history<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.histories.iter().map(|h| PyArray1::from_slice(py, h)))
    }

    /// Seconds per stage: setup (the preconditioner), solve (the iterations, every column).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        seconds_dict(py, &self.times)
    }
}

/// The multigrid's knobs: `strength` (theta), `max_coarse`, `sweeps`, `cycles` (V-cycles per
/// application) (None: the core's defaults) and the finest level's `smoother` ("auto", "gauss_seidel", "ilu0").
#[pyclass(name = "AmgOptions", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyAmgOptions {
    inner: AmgOptions,
}

#[pymethods]
impl PyAmgOptions {
    #[new]
    #[pyo3(signature = (*, strength=None, max_coarse=None, sweeps=None, smoother="auto", cycles=None))]
    fn new(
        strength: Option<f64>,
        max_coarse: Option<usize>,
        sweeps: Option<usize>,
        smoother: &str,
        cycles: Option<usize>,
    ) -> PyResult<Self> {
        let defaults = AmgOptions::default();
        Ok(PyAmgOptions {
            inner: AmgOptions {
                strength: strength.unwrap_or(defaults.strength),
                max_coarse: max_coarse.unwrap_or(defaults.max_coarse),
                sweeps: sweeps.unwrap_or(defaults.sweeps),
                cycles: cycles.unwrap_or(defaults.cycles),
                smoother: smoother.parse().map_err(super::errors::to_py)?,
                ..defaults
            },
        })
    }
}

/// The knobs of `solve_iterative` besides the method and preconditioner: stop at relative
/// residual `rtol` or after `maxiter` iterations, GMRES's `restart`; with `equilibrate`, each
/// row of A and B is first divided by the row's largest entry; with `give_up_early`, GMRES
/// stops unconverged once its residual's rate projects past `maxiter`; `amg`: the multigrid's
/// (None: its defaults).
#[pyclass(name = "IterativeOptions", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyIterativeOptions {
    /// The core's options, its method and preconditioner those `solve_iterative` is given.
    inner: IterativeOptions,
    equilibrate: bool,
}

#[pymethods]
impl PyIterativeOptions {
    #[new]
    #[pyo3(signature = (*, rtol=1e-10, maxiter=1000, restart=40, equilibrate=false, give_up_early=false, amg=None))]
    fn new(
        rtol: f64,
        maxiter: usize,
        restart: usize,
        equilibrate: bool,
        give_up_early: bool,
        amg: Option<PyRef<'_, PyAmgOptions>>,
    ) -> Self {
        let amg = amg.map_or_else(AmgOptions::default, |a| a.inner.clone());
        let inner = IterativeOptions { rtol, maxiter, restart, amg, give_up_early, ..IterativeOptions::default() };
        PyIterativeOptions { inner, equilibrate }
    }
}

/// A matrix the core owns, canonical (sorted and merged) for ILU(0) and multigrid.
enum Owned {
    AsGiven(Pattern, Vec<f64>),
    Sorted(CsrMatrix),
}

impl Owned {
    /// Sorts and merges the rows (of the copies) when they are not canonical; checks the arrays.
    fn canonical(n: usize, pattern: Pattern, data: Vec<f64>) -> Result<Owned, SphError> {
        if pattern.csr(n, &data)?.is_canonical() {
            return Ok(Owned::AsGiven(pattern, data));
        }
        Ok(Owned::Sorted(CsrMatrix::from_unsorted(n, pattern.indptr, pattern.indices, data)?))
    }

    fn view(&self, n: usize) -> Result<SquareView<'_>, SphError> {
        match self {
            Owned::AsGiven(pattern, data) => pattern.csr(n, data),
            Owned::Sorted(m) => m.as_square(),
        }
    }
}

/// A core error about the preconditioner matrix's arrays, named as the argument it came from.
fn about_preconditioner_matrix(e: SphError) -> SphError {
    match e {
        SphError::InvalidArgument { argument, message } => SphError::invalid(
            "preconditioner_matrix",
            if argument == "preconditioner_matrix" { message } else { format!("{argument}: {message}") },
        ),
        other => other,
    }
}

/// Solves A X = B iteratively for the `n` x `n` matrix A, CSR `(indptr, indices, data)` (int64,
/// int64, float64), and `rhs` of shape (k, n) by `method` ("gmres", "bicgstab", "cg") with
/// `preconditioner`, under `options` (None: the defaults). With `preconditioner_matrix` (CSR
/// arrays of another `n` x `n` matrix) the preconditioner is built from it instead of A; under
/// `equilibrate` its rows are scaled by A's row scales. Ctrl-C ends it with KeyboardInterrupt
/// within about 0.1 s of an iteration.
#[pyfunction]
#[pyo3(signature = (n, matrix, rhs, method, preconditioner, options=None, preconditioner_matrix=None))]
#[allow(clippy::too_many_arguments)]
pub fn solve_iterative<'py>(
    py: Python<'py>,
    n: usize,
    matrix: MatrixIn<'py>,
    rhs: PyReadonlyArray2<'py, f64>,
    method: &str,
    preconditioner: &str,
    options: Option<PyRef<'py, PyIterativeOptions>>,
    preconditioner_matrix: Option<MatrixIn<'py>>,
) -> PyResult<PyIterativeReport> {
    let (core, equilibrate) = match &options {
        Some(o) => (o.inner.clone(), o.equilibrate),
        None => (IterativeOptions::default(), false),
    };
    let options = IterativeOptions {
        method: method.parse().map_err(super::errors::to_py)?,
        preconditioner: preconditioner.parse().map_err(super::errors::to_py)?,
        ..core
    };
    let (indptr, indices, data) = &matrix;
    let pattern = Pattern::new(indptr, indices)?;
    let mut data = copy_of(data.as_slice()?, "data").map_err(super::errors::to_py)?;
    let mut surrogate = match &preconditioner_matrix {
        Some((indptr, indices, data)) => {
            let indices_of = |a: &PyReadonlyArray1<'py, i64>| -> PyResult<Vec<usize>> {
                indices_from_i64(a.as_slice()?, "preconditioner_matrix").map_err(to_py)
            };
            let pattern = Pattern { indptr: indices_of(indptr)?, indices: indices_of(indices)? };
            let data = copy_of(data.as_slice()?, "preconditioner_matrix").map_err(super::errors::to_py)?;
            Some((pattern, data))
        }
        None => None,
    };
    let (mut b, nrhs) = rhs_parts(&rhs, n, "rhs")?;
    let work = (data.len() + surrogate.as_ref().map_or(0, |s| s.1.len())) as f64 * cost::ROW_ENTRY * 50.0;
    let (x, reports) = run_interruptible(py, work, |interrupt| {
        if let Some((pattern, data)) = &surrogate {
            pattern.csr(n, data).map_err(about_preconditioner_matrix)?; // its arrays, before any work
        }
        if equilibrate {
            let scale = crate::solve::row_scales(&pattern.csr(n, &data)?)?;
            for (i, row) in pattern.indptr.windows(2).enumerate() {
                data[row[0]..row[1]].iter_mut().for_each(|v| *v *= scale[i]);
            }
            // the preconditioner approximates the scaled system's inverse: scale its rows alike
            if let Some((pattern, data)) = &mut surrogate {
                for (i, row) in pattern.indptr.windows(2).enumerate() {
                    data[row[0]..row[1]].iter_mut().for_each(|v| *v *= scale[i]);
                }
            }
            b.iter_mut().enumerate().for_each(|(p, v)| *v *= scale[p % n]);
        }
        // multigrid and ILU(0) need canonical rows: sort and merge (our copies) when they are not
        let owned = Owned::canonical(n, pattern, data)?;
        let a = owned.view(n)?;
        let owned_p = match surrogate {
            Some((pattern, data)) => Some(Owned::canonical(n, pattern, data).map_err(about_preconditioner_matrix)?),
            None => None,
        };
        let p = match &owned_p {
            Some(o) => Some(o.view(n).map_err(about_preconditioner_matrix)?),
            None => None,
        };
        let mut solver = IterativeSolver::with_preconditioner_matrix(&a, p.as_ref(), &options, interrupt)?;
        let mut x = Vec::with_capacity(n * nrhs);
        let mut reports = Vec::with_capacity(nrhs);
        for column in b.chunks_exact(n) {
            let mut report = solver.solve(column, interrupt)?;
            x.append(&mut report.solution);
            reports.push(report);
        }
        Ok((x, reports))
    })?;
    let first = &reports[0];
    Ok(PyIterativeReport {
        x: x.into_pyarray(py).reshape([nrhs, n])?.unbind(),
        iterations: reports.iter().map(|r| r.iterations).collect(),
        relative_residual: reports.iter().map(|r| r.relative_residual).fold(0.0, f64::max),
        backward_error: reports.iter().map(|r| r.backward_error).fold(0.0, f64::max),
        method: first.method.as_str(),
        preconditioner: first.preconditioner.as_str(),
        levels: first.levels,
        smoother: first.smoother.map_or("", |s| s.as_str()),
        escalated_after: reports.iter().filter_map(|r| r.escalated_after).min(),
        operator_complexity: first.operator_complexity,
        times: [("setup", first.setup_seconds), ("solve", reports.iter().map(|r| r.solve_seconds).sum())],
        histories: reports.into_iter().map(|r| r.residual_history).collect(),
    })
}

/// The method `method="auto"` stands for on the CSR matrix (int64 `indptr`, `indices`;
/// float64 `data`): `"dense_lu"`, `"band_lu"`, `"sparse_lu"` or `"gmres"` (with multigrid).
#[pyfunction]
pub fn choose_method(
    n: usize,
    indptr: PyReadonlyArray1<'_, i64>,
    indices: PyReadonlyArray1<'_, i64>,
    data: PyReadonlyArray1<'_, f64>,
) -> PyResult<&'static str> {
    let pattern = Pattern::new(&indptr, &indices)?;
    let a = pattern.csr(n, data.as_slice()?).map_err(super::errors::to_py)?;
    Ok(crate::solve::choose_method(&a).as_str())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(solve_iterative, m)?)?;
    m.add_function(wrap_pyfunction!(choose_method, m)?)?;
    m.add_class::<PyIterativeReport>()?;
    m.add_class::<PyIterativeOptions>()?;
    m.add_class::<PyAmgOptions>()?;
    m.add("KRYLOV_METHODS", crate::solve::iterative::KrylovMethod::NAMES.to_vec())?;
    m.add("PRECONDITIONERS", crate::solve::iterative::PreconditionerKind::NAMES.to_vec())?;
    m.add("AMG_SMOOTHERS", crate::solve::amg::AmgSmoother::NAMES.to_vec())?;
    m.add("ESCALATE_BEYOND", crate::solve::iterative::ESCALATE_BEYOND)?;
    m.add("ITERATIVE_MIN_N", crate::solve::ITERATIVE_MIN_N)?;
    Ok(())
}
