//! `sphkit._native.solve` and `sphkit._native.Factorisation`: the Rust solves behind
//! `sphkit.solve` and `sphkit.factorise`. Right-hand sides travel as (k, n) C-contiguous arrays,
//! which is the column-major (n, k) layout the core takes.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Arc, Mutex, MutexGuard, TryLockError};

use super::convert::{copy_of, cost, indices_from_i64, run, run_abandonable, seconds_dict, MatrixIn};
use super::errors::to_py;
use super::particles::PyParticles;
use crate::solve::{self, ColumnOrdering, Factorisation, LuKernel, SolveMethod, SolveOptions};
use crate::sparse::SquareView;
use crate::SphError;

fn parse_kernel(name: &str) -> Result<LuKernel, SphError> {
    match name {
        "auto" => Ok(LuKernel::Auto),
        "simplicial" => Ok(LuKernel::Simplicial),
        "supernodal" => Ok(LuKernel::Supernodal),
        other => Err(SphError::invalid(
            "lu_kernel",
            format!("unknown LU kernel {other:?}; choose one of [\"auto\", \"simplicial\", \"supernodal\"]"),
        )),
    }
}

/// The ordering from its name, or from `permutation` (int64, checked to be one of `0..n`).
fn parse_ordering(name: &str, permutation: Option<&PyReadonlyArray1<'_, i64>>, n: usize) -> PyResult<ColumnOrdering> {
    match permutation {
        Some(p) => {
            let perm = indices_from_i64(p.as_slice()?, "ordering").map_err(to_py)?;
            ColumnOrdering::given(perm, n).map_err(to_py)
        }
        None => ColumnOrdering::from_name(name).map_err(to_py),
    }
}

/// The sparse LU's knobs, shared by `solve` and `Factorisation`: faer's LU kernel ("auto",
/// "simplicial", "supernodal") and the column ordering, one of `ORDERINGS` by name or a
/// `permutation` (int64, checked to be one of `0..n` when used).
#[pyclass(name = "LuOptions", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PyLuOptions {
    kernel: LuKernel,
    ordering: OrderingIn,
}

/// The ordering as [`PyLuOptions`] holds it: the permutation waits for the matrix's size.
#[derive(Debug)]
enum OrderingIn {
    Named(ColumnOrdering),
    Permutation(Vec<usize>),
}

#[pymethods]
impl PyLuOptions {
    #[new]
    #[pyo3(signature = (*, lu_kernel="auto", ordering="auto", permutation=None))]
    fn new(lu_kernel: &str, ordering: &str, permutation: Option<PyReadonlyArray1<'_, i64>>) -> PyResult<Self> {
        let ordering = match permutation {
            Some(p) => OrderingIn::Permutation(indices_from_i64(p.as_slice()?, "ordering").map_err(to_py)?),
            None => OrderingIn::Named(ColumnOrdering::from_name(ordering).map_err(to_py)?),
        };
        Ok(PyLuOptions { kernel: parse_kernel(lu_kernel).map_err(to_py)?, ordering })
    }
}

impl PyLuOptions {
    /// faer's LU kernel and the ordering for an `n` x `n` matrix (the defaults without options).
    fn for_size(options: Option<&PyLuOptions>, n: usize) -> PyResult<(LuKernel, ColumnOrdering)> {
        let Some(options) = options else {
            return Ok((LuKernel::Auto, ColumnOrdering::Auto));
        };
        let ordering = match &options.ordering {
            OrderingIn::Named(o) => o.clone(),
            OrderingIn::Permutation(p) => ColumnOrdering::given(p.clone(), n).map_err(to_py)?,
        };
        Ok((options.kernel, ordering))
    }
}

fn ordering_name(f: &Factorisation) -> &'static str {
    f.ordering().map_or("", ColumnOrdering::as_str)
}

/// The CSR pattern converted to `usize` (the only copy the binding makes of the matrix).
pub(super) struct Pattern {
    pub(super) indptr: Vec<usize>,
    pub(super) indices: Vec<usize>,
}

impl Pattern {
    pub(super) fn new(indptr: &PyReadonlyArray1<'_, i64>, indices: &PyReadonlyArray1<'_, i64>) -> PyResult<Pattern> {
        Ok(Pattern {
            indptr: indices_from_i64(indptr.as_slice()?, "indptr").map_err(to_py)?,
            indices: indices_from_i64(indices.as_slice()?, "indices").map_err(to_py)?,
        })
    }
    pub(super) fn csr<'a>(&'a self, n: usize, data: &'a [f64]) -> Result<SquareView<'a>, SphError> {
        SquareView::try_new(n, &self.indptr, &self.indices, data)
    }
}

/// A copy of the (k, n) array `rhs` (column after column in the core's layout) and k.
pub(super) fn rhs_parts(
    rhs: &PyReadonlyArray2<'_, f64>,
    n: usize,
    argument: &'static str,
) -> PyResult<(Vec<f64>, usize)> {
    let shape = rhs.shape();
    if shape[1] != n {
        return Err(to_py(SphError::invalid(argument, format!("must have shape (k, {n}), got {shape:?}"))));
    }
    Ok((copy_of(rhs.as_slice()?, argument).map_err(to_py)?, shape[0]))
}

/// The outcome of `solve`: the solution `x` (shape (k, n)), the normwise backward error, the
/// 1-norm condition estimate, the method and ordering used and the seconds per stage.
#[pyclass(name = "SolveReport", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PySolveReport {
    #[pyo3(get)]
    x: Py<PyArray2<f64>>,
    #[pyo3(get)]
    backward_error: f64,
    #[pyo3(get)]
    condition: f64,
    #[pyo3(get)]
    method: &'static str,
    #[pyo3(get)]
    ordering: &'static str,
    times: [(&'static str, f64); 4],
}

#[pymethods]
impl PySolveReport {
    /// Seconds per stage: factorisation, solve, condition, backward_error.
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        seconds_dict(py, &self.times)
    }
}

/// The estimated serial work (ns) of factorising and solving an `n` x `n` system with `nnz`
/// stored entries by `method`, for deciding where it runs: a row's cost grows with its entries
/// (a 3D 7-point Laplacian of 27k rows takes 2.6 s to LU-factorise), and a dense LU's with n^3.
fn solve_work(n: usize, nnz: usize, method: SolveMethod) -> f64 {
    let n = n as f64;
    let rows = n * cost::SOLVE_ROW * (1.0 + nnz as f64 / n.max(1.0));
    match method {
        SolveMethod::DenseLu => rows + n * n * n * cost::DENSE_LU_CUBE,
        _ => rows,
    }
}

/// The knobs of `solve` besides the method: the sparse LU's (`lu`, None: its defaults), whether
/// to estimate the condition number, whether to equilibrate the rows first.
#[pyclass(name = "SolveOptions", module = "sphkit._native", frozen)]
#[derive(Debug)]
pub struct PySolveOptions {
    lu: Option<Py<PyLuOptions>>,
    estimate_condition: bool,
    equilibrate: bool,
}

#[pymethods]
impl PySolveOptions {
    #[new]
    #[pyo3(signature = (*, lu=None, estimate_condition=true, equilibrate=false))]
    fn new(lu: Option<Py<PyLuOptions>>, estimate_condition: bool, equilibrate: bool) -> Self {
        PySolveOptions { lu, estimate_condition, equilibrate }
    }
}

/// Solves A X = B for the `n` x `n` matrix A, CSR `(indptr, indices, data)` (int64, int64,
/// float64), and `rhs` of shape (k, n) by `method`, under `options` (None: the defaults).
#[pyfunction]
#[pyo3(name = "solve", signature = (n, matrix, rhs, method, options=None))]
pub fn solve_system<'py>(
    py: Python<'py>,
    n: usize,
    matrix: MatrixIn<'py>,
    rhs: PyReadonlyArray2<'py, f64>,
    method: &str,
    options: Option<PyRef<'py, PySolveOptions>>,
) -> PyResult<PySolveReport> {
    let method = method.parse().map_err(to_py)?;
    let lu = options.as_ref().and_then(|o| o.lu.as_ref()).map(Py::get);
    let (lu_kernel, ordering) = PyLuOptions::for_size(lu, n)?;
    let (estimate_condition, equilibrate) =
        options.as_ref().map_or((true, false), |o| (o.estimate_condition, o.equilibrate));
    let options =
        SolveOptions { method, lu_kernel, ordering, estimate_condition, equilibrate, ..SolveOptions::default() };
    let (indptr, indices, data) = &matrix;
    let pattern = Pattern::new(indptr, indices)?;
    let data = copy_of(data.as_slice()?, "data").map_err(to_py)?;
    let (b, nrhs) = rhs_parts(&rhs, n, "rhs")?;
    let work = solve_work(n, pattern.indices.len(), options.method);
    // on a worker that owns its inputs, abandoned on Ctrl-C: faer's factorisations cannot stop;
    // the band LU is serial code, which gains nothing from the parallel pool
    let parallel = options.method != SolveMethod::BandLu;
    let report =
        run_abandonable(py, work, parallel, move || solve::solve(&pattern.csr(n, &data)?, &b, nrhs, &options))?;
    let t = report.times;
    Ok(PySolveReport {
        x: report.solution.into_pyarray(py).reshape([nrhs, n])?.unbind(),
        backward_error: report.backward_error,
        condition: report.condition,
        method: report.method.as_str(),
        ordering: report.ordering.as_ref().map_or("", ColumnOrdering::as_str),
        times: [
            ("factorisation", t.factorisation),
            ("solve", t.solve),
            ("condition", t.condition),
            ("backward_error", t.backward_error),
        ],
    })
}

/// A kept factorisation: solve many right-hand sides, refactorise on the same pattern.
///
/// The factors sit behind a mutex shared with the worker thread of each long call, so that
/// a refactorisation, solve or condition estimate abandoned on Ctrl-C finishes in the
/// background and the next call on this object waits for it (checking for signals).
#[pyclass(name = "Factorisation", module = "sphkit._native")]
#[derive(Debug)]
pub struct PyFactorisation {
    inner: Arc<Mutex<Factorisation>>,
    n: usize,
    /// the estimated serial work of a factorisation (ns), for [`run_abandonable`]
    work: f64,
    /// whether its calls use the parallel pool (all but the band LU, which is serial code)
    parallel: bool,
}

/// `inner`, waited for on a worker thread (the caller checks for signals meanwhile).
fn lock(inner: &Mutex<Factorisation>) -> Result<MutexGuard<'_, Factorisation>, SphError> {
    inner.lock().map_err(|_| {
        SphError::invalid("factorisation", "an earlier call on this factorisation failed part-way; factorise again")
    })
}

impl PyFactorisation {
    /// The factors, waited for on this thread while work abandoned earlier holds them: tries
    /// every few milliseconds with the GIL released, checking for signals between tries.
    fn wait(&self, py: Python<'_>) -> PyResult<MutexGuard<'_, Factorisation>> {
        loop {
            match self.inner.try_lock() {
                Ok(guard) => return Ok(guard),
                Err(TryLockError::Poisoned(_)) => return Err(to_py(lock(&self.inner).unwrap_err())),
                Err(TryLockError::WouldBlock) => {
                    py.detach(|| std::thread::sleep(std::time::Duration::from_millis(5)));
                    py.check_signals()?;
                }
            }
        }
    }

    /// The estimated serial work of `nrhs` solves with the factors (ns).
    fn work_of_solves(&self, py: Python<'_>, nrhs: usize) -> PyResult<f64> {
        let entries = self.wait(py)?.fill().unwrap_or(self.n * self.n.min(64));
        Ok((entries + self.n) as f64 * nrhs as f64 * cost::ROW_ENTRY)
    }
}

#[pymethods]
impl PyFactorisation {
    /// The factors of the `n` x `n` matrix, CSR `(indptr, indices, data)`, by `method`, with
    /// the sparse LU's options `lu`.
    #[new]
    #[pyo3(signature = (n, matrix, method, lu=None))]
    fn new(
        py: Python<'_>,
        n: usize,
        matrix: MatrixIn<'_>,
        method: &str,
        lu: Option<PyRef<'_, PyLuOptions>>,
    ) -> PyResult<Self> {
        let method: SolveMethod = method.parse().map_err(to_py)?;
        let (kernel, ordering) = PyLuOptions::for_size(lu.as_deref(), n)?;
        let (indptr, indices, data) = &matrix;
        let pattern = Pattern::new(indptr, indices)?;
        let data = copy_of(data.as_slice()?, "data").map_err(to_py)?;
        let work = solve_work(n, pattern.indices.len(), method);
        let parallel = method != SolveMethod::BandLu;
        let inner = run_abandonable(py, work, parallel, move || {
            Factorisation::with_ordering(&pattern.csr(n, &data)?, method, kernel, &ordering)
        })?;
        Ok(PyFactorisation { inner: Arc::new(Mutex::new(inner)), n, work, parallel })
    }

    /// Refactorise new values on the same CSR pattern (the symbolic analysis is reused).
    fn refactorise(
        &self,
        py: Python<'_>,
        indptr: PyReadonlyArray1<'_, i64>,
        indices: PyReadonlyArray1<'_, i64>,
        data: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        {
            // the pattern is compared as given (no converted copy of it: a time loop calls this)
            let mut kept = self.wait(py)?;
            if !kept.has_pattern(indptr.as_slice()?, indices.as_slice()?) {
                let pattern = Pattern::new(&indptr, &indices)?;
                return kept.refactorise(&pattern.csr(self.n, data.as_slice()?).map_err(to_py)?).map_err(to_py);
            }
        }
        let data = copy_of(data.as_slice()?, "data").map_err(to_py)?;
        let inner = Arc::clone(&self.inner);
        run_abandonable(py, self.work, self.parallel, move || lock(&inner)?.refactorise_values(&data))
    }

    /// X for `rhs` of shape (k, n) (no checks of the solution: the Python wrapper does them).
    fn solve<'py>(&self, py: Python<'py>, rhs: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (b, nrhs) = rhs_parts(&rhs, self.n, "rhs")?;
        let inner = Arc::clone(&self.inner);
        let work = self.work_of_solves(py, nrhs)?;
        let x = run_abandonable(py, work, self.parallel, move || lock(&inner)?.solve(&b, nrhs))?;
        x.into_pyarray(py).reshape([nrhs, self.n])
    }

    /// The normwise backward error of X for B, both of shape (k, n).
    fn backward_error(
        &self,
        py: Python<'_>,
        x: PyReadonlyArray2<'_, f64>,
        rhs: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<f64> {
        let n = self.n;
        let (b, nrhs) = rhs_parts(&rhs, n, "rhs")?;
        let (x, kx) = rhs_parts(&x, n, "x")?;
        if kx != nrhs {
            return Err(to_py(SphError::invalid("x", format!("must have the shape of rhs ({nrhs}, {n})"))));
        }
        let kept = self.wait(py)?;
        let kept: &Factorisation = &kept;
        Ok(run(py, (n * nrhs) as f64 * cost::SOLVE_ROW, || kept.backward_error(&x, &b, nrhs)))
    }

    /// Hager/Higham estimate of the 1-norm condition number (inf on a zero pivot).
    fn condition(&self, py: Python<'_>) -> PyResult<f64> {
        // about ten solves with the factors
        let work = self.work_of_solves(py, 10)?;
        let inner = Arc::clone(&self.inner);
        run_abandonable(py, work, self.parallel, move || Ok(lock(&inner)?.condition_estimate()))
    }

    #[getter]
    fn method(&self, py: Python<'_>) -> PyResult<&'static str> {
        Ok(self.wait(py)?.method().as_str())
    }

    /// The column ordering used ("colamd", "natural", "permutation"; "" unless sparse LU).
    #[getter]
    fn ordering(&self, py: Python<'_>) -> PyResult<&'static str> {
        Ok(ordering_name(&*self.wait(py)?))
    }

    /// Entries of the sparse LU's L + U (None unless sparse LU).
    #[getter]
    fn fill(&self, py: Python<'_>) -> PyResult<Option<usize>> {
        Ok(self.wait(py)?.fill())
    }

    /// The sparse LU kernel faer ran ("simplicial", "supernodal"; "" unless sparse LU).
    #[getter]
    fn lu_kernel(&self, py: Python<'_>) -> PyResult<&'static str> {
        Ok(match self.wait(py)?.is_supernodal() {
            Some(true) => "supernodal",
            Some(false) => "simplicial",
            None => "",
        })
    }

    #[getter]
    fn n(&self) -> usize {
        self.n
    }
}

/// faer's predicted flops, entries of L + U and bytes of a sparse LU of the CSR matrix under
/// the column ordering (a name, or `permutation`), from its pattern alone, and the bytes of
/// memory the process can still have (None when the system does not say).
#[pyfunction]
#[pyo3(signature = (n, indptr, indices, data, *, ordering="auto", permutation=None))]
pub fn predict_sparse_lu(
    py: Python<'_>,
    n: usize,
    indptr: PyReadonlyArray1<'_, i64>,
    indices: PyReadonlyArray1<'_, i64>,
    data: PyReadonlyArray1<'_, f64>,
    ordering: &str,
    permutation: Option<PyReadonlyArray1<'_, i64>>,
) -> PyResult<(f64, f64, f64, Option<f64>)> {
    let ordering = parse_ordering(ordering, permutation.as_ref(), n)?;
    let pattern = Pattern::new(&indptr, &indices)?;
    let data = data.as_slice()?;
    let work = pattern.indices.len() as f64 * cost::ROW_ENTRY * 20.0;
    let p = run(py, work, || solve::predict_sparse_lu(&pattern.csr(n, data)?, &ordering)).map_err(to_py)?;
    Ok((p.flops, p.entries, p.bytes, crate::memory::available_memory().map(|b| b as f64)))
}

/// Sets faer's global parallelism: `threads == 1` sequential, `threads == 0` all of rayon's
/// threads, otherwise that many (developer knob used by bench/solve.py; process-wide).
#[pyfunction]
pub fn set_faer_threads(threads: usize) {
    let par = match threads {
        1 => faer::Par::Seq,
        n => faer::Par::rayon(n),
    };
    faer::set_global_parallelism(par);
}

/// The nested-dissection elimination order of `points`, separators `radius` either side of
/// each cut (see `sphkit::solve::nested_dissection`), as int64.
#[pyfunction]
pub fn nested_dissection<'py>(
    py: Python<'py>,
    points: &PyParticles,
    radius: f64,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let particles = points.view();
    let perm = run(py, particles.len() as f64 * cost::BIN_POINT, || solve::nested_dissection(&particles, radius))
        .map_err(to_py)?;
    Ok(super::convert::indices_to_numpy(py, perm))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(solve_system, m)?)?;
    m.add_function(wrap_pyfunction!(nested_dissection, m)?)?;
    m.add_function(wrap_pyfunction!(predict_sparse_lu, m)?)?;
    m.add("ORDERINGS", ColumnOrdering::NAMES.to_vec())?;
    m.add_function(wrap_pyfunction!(set_faer_threads, m)?)?;
    m.add_class::<PyFactorisation>()?;
    m.add_class::<PySolveReport>()?;
    m.add_class::<PyLuOptions>()?;
    m.add_class::<PySolveOptions>()?;
    m.add("SOLVE_METHODS", SolveMethod::NAMES.to_vec())?;
    m.add("DENSE_MAX_N", solve::DENSE_MAX_N)?;
    m.add("SINGULAR_CONDITION", solve::SINGULAR_CONDITION)?;
    m.add("CONDITION_WARNING", solve::CONDITION_WARNING)?;
    m.add("SINGULAR_ADVICE", solve::SINGULAR_ADVICE)?;
    Ok(())
}
