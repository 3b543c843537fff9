//! What crosses the boundary, and how.
//!
//! - Arrays coming in are copied (while the GIL is held) and checked once: the core then works
//!   on memory no other thread can change. Index arrays are numpy int64 here and `usize` in the
//!   core; nothing else speaks int64.
//! - Arrays going out are the core's own vectors handed to numpy without a copy (numpy owns
//!   them: ordinary writable arrays), or copies when the core still shares them.
//! - A compressed-sparse-row matrix always crosses as `(indptr, indices, data)`, in that order;
//!   a pattern as `(indptr, indices)`.

use std::sync::Arc;

use std::sync::LazyLock;

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use super::errors::to_py;
use crate::sparse::{CsrMatrix, Pattern};
use crate::SphError;

/// Calls whose work is estimated below this many nanoseconds run on the calling thread alone.
/// A second thread saves at most half the work, and waking the pool's sleeping threads costs
/// 50-450 µs on a 2-core AMD EPYC, the more the longer they slept: measured with
/// the native corrected assembly on 1000 particles (degree 7, 1D; 660 µs alone), 468 µs on the
/// pool called back to back, 572 µs after 100 µs of other work, 923 µs after 10 ms. Between
/// the stages of a pipeline the pool sleeps, so parallel pays from about 1 ms of work.
pub const PARALLEL_MIN_WORK_NS: f64 = 1e6;

/// Rough serial costs per unit of work on a 2-core AMD EPYC (nanoseconds), for deciding
/// where a call runs; they need only be right within a factor of two or so.
pub mod cost {
    /// One kernel value or derivative (or one component of a gradient).
    pub const KERNEL_VALUE: f64 = 2.5;
    /// Binning one point into the cell list.
    pub const BIN_POINT: f64 = 20.0;
    /// Finding one row's neighbours (about 20 of them).
    pub const SEARCH_ROW: f64 = 80.0;
    /// One kernel-sum entry.
    pub const PAIRWISE_ENTRY: f64 = 6.0;
    /// One reproducing entry per basis function.
    pub const REPRODUCING_ENTRY_TERM: f64 = 4.0;
    /// Copying one stored entry between matrices.
    pub const ROW_ENTRY: f64 = 2.0;
    /// One row of a linear solve (factorisation, condition estimate, backward error).
    pub const SOLVE_ROW: f64 = 100.0;
    /// A dense LU per n^3 (2/3 n^3 flops).
    pub const DENSE_LU_CUBE: f64 = 0.1;
}

thread_local! {
    /// A one-thread pool whose worker is this thread: loops run here inside it see a worker and
    /// never hand work to a pool. (It makes the thread a rayon worker for good, which is why the
    /// parallel path below installs into a pool of its own instead of using rayon's global one.)
    static SERIAL: Option<rayon::ThreadPool> =
        rayon::ThreadPoolBuilder::new().num_threads(1).use_current_thread().build().ok();
}

/// Makes the calling thread (the importing one, at import) the worker of its one-thread pool
/// now, rather than at its first serial call: the short checks that run outside [`run`] (a
/// particle set's, say) then stay on this thread, and nothing starts rayon's global pool,
/// whose threads a `fork()`ed child would not have.
pub fn serial_on_this_thread() {
    SERIAL.with(|_| {});
}

/// The pool of the parallel path: as many threads as rayon's default (`RAYON_NUM_THREADS`, else
/// the cores), fewer when the system cannot start them, none (the serial path) at worst; and
/// the process that started it.
static PARALLEL: LazyLock<(u32, Option<rayon::ThreadPool>)> = LazyLock::new(|| {
    let wanted = rayon::ThreadPoolBuilder::new().build();
    (std::process::id(), wanted.or_else(|_| rayon::ThreadPoolBuilder::new().num_threads(2).build()).ok())
});

/// The parallel pool, if this process started it. A child made by `fork()` inherits the pool
/// but not its threads (fork copies only the calling thread): work handed to it would wait
/// forever, so a forked child runs every call on its calling thread instead.
fn parallel_pool() -> Option<&'static rayon::ThreadPool> {
    let (owner, pool) = &*PARALLEL;
    pool.as_ref().filter(|_| *owner == std::process::id())
}

/// Hand the memory mimalloc keeps for reuse back to the system, on every thread that allocates:
/// blocks one thread frees that another allocated wait in their owner's heap until the owner
/// collects, and the workers of an idle pool never do. Memory the core freed is then free for
/// what allocates outside it (numpy, scipy, PETSc), which mimalloc's cache is not.
pub fn release_allocator_memory() {
    // SAFETY: mi_collect only frees memory no live allocation uses, on the calling thread's heap.
    let collect = || unsafe { libmimalloc_sys::mi_collect(true) };
    if let Some(pool) = parallel_pool() {
        pool.broadcast(|_| collect());
    }
    collect();
}

/// Run `f` with the GIL released: when its estimated serial work (`work_ns`) reaches
/// [`PARALLEL_MIN_WORK_NS`] on the parallel pool (the loops inside then split over its threads,
/// one hand-off for the call), else on this thread alone.
pub fn run<T: Send>(py: Python<'_>, work_ns: f64, f: impl FnOnce() -> T + Send) -> T {
    py.detach(|| {
        if work_ns >= PARALLEL_MIN_WORK_NS {
            if let Some(pool) = parallel_pool() {
                return pool.install(f);
            }
        }
        SERIAL.with(|serial| match serial {
            Some(pool) => pool.install(f),
            None => f(),
        })
    })
}

/// A copy of `values` (a numpy array's memory) that the core owns, or `OutOfMemory`
/// (MemoryError) naming `what` when it does not fit: never an abort.
pub fn copy_of<T: Copy>(values: &[T], what: &str) -> Result<Vec<T>, SphError> {
    let mut out = crate::memory::try_vec(values.len(), what)?;
    out.extend_from_slice(values);
    Ok(out)
}

/// A copy of numpy int64 `values` as `usize`, rejecting negative entries (naming `argument`).
pub fn indices_from_i64(values: &[i64], argument: &'static str) -> Result<Vec<usize>, SphError> {
    // the OR of all entries is negative iff one is (a vectorised pass); which one only on failure
    if values.iter().fold(0, |acc, &v| acc | v) < 0 {
        let p = values.iter().position(|&v| v < 0).unwrap();
        return Err(SphError::invalid(argument, format!("entry {p} is {}: must be >= 0", values[p])));
    }
    let mut out = crate::memory::try_vec(values.len(), argument)?;
    out.extend(values.iter().map(|&v| v as usize));
    Ok(out)
}

/// The core's index vector as a numpy int64 array: moved (no copy) where `usize` is 64 bits.
pub fn indices_to_numpy(py: Python<'_>, values: Vec<usize>) -> Bound<'_, PyArray1<i64>> {
    #[cfg(target_pointer_width = "64")]
    let as_i64: Vec<i64> = bytemuck::allocation::cast_vec(values);
    #[cfg(not(target_pointer_width = "64"))]
    let as_i64: Vec<i64> = values.into_iter().map(|v| v as i64).collect();
    as_i64.into_pyarray(py)
}

/// A pattern (canonical: ascending columns per row, each `< ncols`) from numpy CSR arrays.
pub fn pattern_from_numpy(
    ncols: usize,
    indptr: &PyReadonlyArray1<'_, i64>,
    indices: &PyReadonlyArray1<'_, i64>,
) -> PyResult<Pattern> {
    let indptr = indices_from_i64(indptr.as_slice()?, "indptr").map_err(to_py)?;
    let indices = indices_from_i64(indices.as_slice()?, "indices").map_err(to_py)?;
    Pattern::try_new(ncols, indptr, indices).map_err(to_py)
}

/// A matrix from numpy CSR arrays with `ncols` columns, sorted and summed when not canonical.
pub fn matrix_from_numpy(
    ncols: usize,
    indptr: &PyReadonlyArray1<'_, i64>,
    indices: &PyReadonlyArray1<'_, i64>,
    data: &PyReadonlyArray1<'_, f64>,
) -> PyResult<CsrMatrix> {
    let indptr = indices_from_i64(indptr.as_slice()?, "indptr").map_err(to_py)?;
    let indices = indices_from_i64(indices.as_slice()?, "indices").map_err(to_py)?;
    let data = copy_of(data.as_slice()?, "data").map_err(to_py)?;
    CsrMatrix::from_unsorted(ncols, indptr, indices, data).map_err(to_py)
}

/// A pattern as numpy `(indptr, indices)`: moved when no one else holds it, else copied.
pub type PatternArrays<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>);

pub fn pattern_to_numpy(py: Python<'_>, pattern: Arc<Pattern>) -> PatternArrays<'_> {
    let (indptr, indices) = Arc::try_unwrap(pattern).unwrap_or_else(|shared| (*shared).clone()).into_parts();
    (indices_to_numpy(py, indptr), indices_to_numpy(py, indices))
}

/// A matrix from numpy `(indptr, indices, data)`.
pub type MatrixIn<'py> = (PyReadonlyArray1<'py, i64>, PyReadonlyArray1<'py, i64>, PyReadonlyArray1<'py, f64>);

/// A matrix as numpy `(indptr, indices, data)`.
pub type MatrixArrays<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>);

pub fn matrix_to_numpy(py: Python<'_>, matrix: CsrMatrix) -> MatrixArrays<'_> {
    let (pattern, data) = matrix.into_parts();
    let (indptr, indices) = pattern_to_numpy(py, pattern);
    (indptr, indices, data.into_pyarray(py))
}

/// `f` inside the parallel pool when its work is large (as [`run`]), else inside this thread's
/// one-thread pool.
fn on_a_pool<T: Send>(work_ns: f64, f: impl FnOnce() -> T + Send) -> T {
    match parallel_pool() {
        Some(pool) if work_ns >= PARALLEL_MIN_WORK_NS => pool.install(f),
        _ => SERIAL.with(|serial| match serial {
            Some(pool) => pool.install(f),
            None => f(),
        }),
    }
}

/// How often a thread waiting on interruptible work checks for signals.
const SIGNAL_CHECK: std::time::Duration = std::time::Duration::from_millis(50);

/// Run `f` with the GIL released on a thread of its own (inside the parallel pool when the
/// work is large, as [`run`]) while this thread checks for signals every 50 ms. On Ctrl-C the
/// interrupt is raised, `f` stops at its next check, and the signal's exception
/// (KeyboardInterrupt) is returned once `f` has returned: nothing is left running.
pub fn run_interruptible<T: Send>(
    py: Python<'_>,
    work_ns: f64,
    f: impl FnOnce(&crate::interrupt::Interrupt) -> Result<T, SphError> + Send,
) -> PyResult<T> {
    let interrupt = crate::interrupt::Interrupt::new();
    // the task waits here until a thread takes it: the worker, or this thread when the system
    // cannot start one (out of threads, or of address space for a stack)
    let task = std::sync::Mutex::new(Some(f));
    let (result, signal) = py.detach(|| {
        std::thread::scope(|scope| {
            let (done, finished) = std::sync::mpsc::channel::<()>();
            let (interrupt, task) = (&interrupt, &task);
            let take = move || task.lock().unwrap_or_else(|e| e.into_inner()).take().expect("taken once");
            let spawned = std::thread::Builder::new().name("sphkit-worker".into()).spawn_scoped(scope, move || {
                let f = take();
                let result = on_a_pool(work_ns, || f(interrupt));
                let _ = done.send(());
                result
            });
            let worker = match spawned {
                Ok(worker) => worker,
                // no watcher then: the work runs here, to its end, without Ctrl-C
                Err(_) => return (Ok(on_a_pool(work_ns, || take()(interrupt))), None),
            };
            let mut signal = None;
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = finished.recv_timeout(SIGNAL_CHECK) {
                if signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        interrupt.raise();
                        signal = Some(e);
                    }
                }
            }
            (worker.join(), signal)
        })
    });
    let result = match result {
        Ok(result) => result,
        Err(panic) => std::panic::resume_unwind(panic),
    };
    match (result, signal) {
        (_, Some(signal)) => Err(signal),
        (result, None) => result.map_err(to_py),
    }
}

/// Below this estimated serial work a cancellable call runs as [`run`] does: a call that short
/// ends before Ctrl-C could matter, and the watcher thread would cost more than it saves.
const CANCELLABLE_MIN_WORK_NS: f64 = 5e6;

/// [`run_interruptible`] for calls whose work (`work_ns`, estimated) is long enough to be worth
/// cancelling, [`run`] with an interrupt nobody raises for the rest.
pub fn run_cancellable<T: Send>(
    py: Python<'_>,
    work_ns: f64,
    f: impl FnOnce(&crate::interrupt::Interrupt) -> Result<T, SphError> + Send,
) -> PyResult<T> {
    if work_ns < CANCELLABLE_MIN_WORK_NS {
        run(py, work_ns, || f(&crate::interrupt::NEVER)).map_err(to_py)
    } else {
        run_interruptible(py, work_ns, f)
    }
}

/// For work that cannot stop part-way (a faer factorisation): `f`, which owns its inputs, runs
/// on a thread of its own (inside the parallel pool when large, as [`run`]) while this thread,
/// the GIL released, checks for signals every 50 ms. On Ctrl-C the signal's exception
/// (KeyboardInterrupt) is returned at once and `f` is abandoned: it runs to its end in the
/// background, keeping its cores (and the parallel pool, which later calls then wait for)
/// busy until then, and its inputs and result are freed when it ends. Calls estimated below
/// [`CANCELLABLE_MIN_WORK_NS`] run as [`run`] does. Work that is not `parallel` (serial code,
/// such as the band LU) runs off the parallel pool whatever its size: it would only wait for
/// the pool's threads to wake (50-450 µs).
pub fn run_abandonable<T: Send + 'static>(
    py: Python<'_>,
    work_ns: f64,
    parallel: bool,
    f: impl FnOnce() -> Result<T, SphError> + Send + 'static,
) -> PyResult<T> {
    let pool_work = if parallel { work_ns } else { 0.0 };
    if work_ns < CANCELLABLE_MIN_WORK_NS {
        return run(py, pool_work, f).map_err(to_py);
    }
    let (done, finished) = std::sync::mpsc::channel();
    let spawned = std::thread::Builder::new().name("sphkit-worker".into()).spawn(move || {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| on_a_pool(pool_work, f)));
        // the receiver is gone when the caller was interrupted: the result is dropped here
        let _ = done.send(result);
    });
    if let Err(e) = spawned {
        // the system is out of threads or of memory for their stacks
        return Err(pyo3::exceptions::PyMemoryError::new_err(format!("could not start a worker thread: {e}")));
    }
    let outcome = py.detach(move || loop {
        match finished.recv_timeout(SIGNAL_CHECK) {
            Ok(result) => return Ok(result),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Python::attach(|py| py.check_signals())?,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                unreachable!("the worker sends its result, or its panic, before it ends")
            }
        }
    });
    match outcome {
        Ok(Ok(result)) => result.map_err(to_py),
        Ok(Err(panic)) => std::panic::resume_unwind(panic),
        Err(signal) => Err(signal),
    }
}

/// Stage timings as a Python dict `{stage: seconds}`.
pub fn seconds_dict<'py>(py: Python<'py>, times: &[(&'static str, f64)]) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let d = pyo3::types::PyDict::new(py);
    for &(k, v) in times {
        d.set_item(k, v)?;
    }
    Ok(d)
}
