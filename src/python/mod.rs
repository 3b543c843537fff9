//! Python bindings: convert arrays, release the GIL, map errors. No numerics here.

mod boundary;
mod convert;
mod errors;
mod geometry;
mod iterative;
mod kernels;
mod neighbours;
mod operators;
mod particles;
mod solve;
mod sparse;

use pyo3::prelude::*;

/// The extension's allocator: it keeps freed memory for reuse a while, where glibc's malloc hands
/// every block of 128 kB or more back to the kernel and the next one pays its page faults again
/// (the stages of a small 1D solve, each with arrays of that size, paid them at every call).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

// Index arrays cross as numpy int64 views of the core's `usize` vectors.
const _: () = assert!(std::mem::size_of::<usize>() == 8, "the Python bindings need a 64-bit platform");

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // mimalloc runs with its defaults. Its large-OS-pages option (2 MB pages for big blocks) is
    // off: measured at 1e6 points in 3D, a repeated neighbour search takes 0.33 s either way,
    // while with it the first touch of fresh large blocks sometimes stalled in the kernel
    // (stacking the 3D 70^3 system's 25 M entries: 2.7-3.3 s in 4 of 7 runs with it, 0.65-0.9 s
    // in 7 of 7 without).
    convert::serial_on_this_thread();
    // faer splits its parallel factorisations into as many tasks as its parallelism says, and
    // the split decides the rounding: a fixed count (not rayon's thread count, faer's default)
    // makes the sparse and dense LU the same bits on any number of threads.
    faer::set_global_parallelism(faer::Par::rayon(crate::solve::FAER_TASKS));
    m.add_class::<kernels::PyKernel>()?;
    m.add("KERNEL_NAMES", crate::kernels::KERNEL_NAMES.to_vec())?;
    m.add_class::<particles::PyParticles>()?;
    m.add_class::<neighbours::PyNeighbourSearch>()?;
    m.add_class::<sparse::PyPattern>()?;
    m.add_function(wrap_pyfunction!(neighbours::free_cached_memory, m)?)?;
    m.add_class::<operators::PyAssembly>()?;
    m.add_function(wrap_pyfunction!(operators::kernel_orders, m)?)?;
    m.add_function(wrap_pyfunction!(operators::weighted_gram, m)?)?;
    m.add_function(wrap_pyfunction!(operators::diagonal_shares, m)?)?;
    m.add("MAX_DEGREE", crate::operators::reproducing::MAX_DEGREE)?;
    m.add_function(wrap_pyfunction!(boundary::stack_rows, m)?)?;
    m.add_function(wrap_pyfunction!(boundary::fold_ghosts, m)?)?;
    m.add_function(wrap_pyfunction!(geometry::advancing_front, m)?)?;
    m.add_class::<geometry::PyFrontOptions>()?;
    m.add_function(wrap_pyfunction!(geometry::thin, m)?)?;
    m.add_function(wrap_pyfunction!(geometry::polygon_distance, m)?)?;
    solve::register(m)?;
    iterative::register(m)?;
    Ok(())
}
