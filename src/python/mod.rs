//! Python bindings: convert arrays, release the GIL, map errors. No numerics here.

mod errors;
mod kernels;
mod neighbours;
mod operators;
mod solve;

use pyo3::prelude::*;

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<kernels::PyKernel>()?;
    m.add_class::<neighbours::PyNeighbourSearch>()?;
    m.add_function(wrap_pyfunction!(neighbours::free_cached_memory, m)?)?;
    m.add("KERNEL_NAMES", crate::kernels::KERNEL_NAMES.to_vec())?;
    m.add_function(wrap_pyfunction!(operators::assemble_pairwise, m)?)?;
    m.add_function(wrap_pyfunction!(operators::assemble_reproducing, m)?)?;
    solve::register(m)?;
    errors::register(m)?;
    Ok(())
}
