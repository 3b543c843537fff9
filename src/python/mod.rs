//! Python bindings: convert arrays, release the GIL, map errors. No numerics here.

mod errors;
mod kernels;
mod solve;

use pyo3::prelude::*;

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<kernels::PyKernel>()?;
    m.add("KERNEL_NAMES", crate::kernels::KERNEL_NAMES.to_vec())?;
    solve::register(m)?;
    errors::register(m)?;
    Ok(())
}
