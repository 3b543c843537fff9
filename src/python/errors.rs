//! The one place where core errors become Python exceptions.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyMemoryError, PyValueError};
use pyo3::prelude::*;

use crate::error::SphError;

create_exception!(sphkit, SphkitError, PyException, "Base class of sphkit's own exceptions.");
create_exception!(
    sphkit,
    SingularSystemError,
    SphkitError,
    "A linear system is structurally or numerically singular: the message says what to change."
);
create_exception!(
    sphkit,
    InsufficientNeighboursError,
    PyValueError,
    "A particle has too few neighbours for the requested correction: increase h or lower the degree."
);

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SphkitError", py.get_type::<SphkitError>())?;
    m.add("SingularSystemError", py.get_type::<SingularSystemError>())?;
    m.add("InsufficientNeighboursError", py.get_type::<InsufficientNeighboursError>())?;
    Ok(())
}

pub fn to_py(e: SphError) -> PyErr {
    let message = e.to_string();
    match e {
        SphError::InvalidArgument { .. } => PyValueError::new_err(message),
        SphError::OutOfMemory { .. } => PyMemoryError::new_err(message),
        SphError::Singular { .. } => SingularSystemError::new_err(message),
        SphError::InsufficientNeighbours { .. } => InsufficientNeighboursError::new_err(message),
    }
}
