//! Python bindings: convert arrays, release the GIL, map errors. No numerics here.

mod boundary;
mod convert;
mod errors;
mod kernels;
mod neighbours;
mod operators;
mod particles;
mod solve;

use pyo3::prelude::*;

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

// Index arrays cross as numpy int64 views of the core's `usize` vectors.
const _: () = assert!(std::mem::size_of::<usize>() == 8, "the Python bindings need a 64-bit platform");

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<kernels::PyKernel>()?;
    m.add("KERNEL_NAMES", crate::kernels::KERNEL_NAMES.to_vec())?;
    m.add_class::<particles::PyParticles>()?;
    m.add_class::<neighbours::PyNeighbourSearch>()?;
    m.add_function(wrap_pyfunction!(neighbours::free_cached_memory, m)?)?;
    m.add_function(wrap_pyfunction!(operators::assemble_pairwise, m)?)?;
    m.add_function(wrap_pyfunction!(operators::assemble_reproducing, m)?)?;
    m.add_function(wrap_pyfunction!(operators::kernel_orders, m)?)?;
    m.add("MAX_DEGREE", crate::operators::reproducing::MAX_DEGREE)?;
    m.add_function(wrap_pyfunction!(boundary::stack_rows, m)?)?;
    m.add_function(wrap_pyfunction!(boundary::fold_ghosts, m)?)?;
    solve::register(m)?;
    Ok(())
}
