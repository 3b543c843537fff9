//! The one place where core errors become Python exceptions. sphkit's own classes are defined
//! in Python (`sphkit/errors.py`, so that `InsufficientNeighboursError` can be both a
//! `SphkitError` and a `ValueError`, with a `particle` attribute) and imported once.

use pyo3::exceptions::{PyKeyboardInterrupt, PyMemoryError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;

use crate::error::SphError;

static SINGULAR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static INSUFFICIENT: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static CONVERGENCE: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// The Python exception for a core error.
pub fn to_py(e: SphError) -> PyErr {
    let message = e.to_string();
    Python::attach(|py| {
        let class = |cell: &PyOnceLock<Py<PyType>>, name: &str| cell.import(py, "sphkit.errors", name).cloned();
        match e {
            SphError::InvalidArgument { .. } => PyValueError::new_err(message),
            SphError::OutOfMemory { .. } => PyMemoryError::new_err(message),
            SphError::Singular { .. } => match class(&SINGULAR, "SingularSystemError") {
                Ok(ty) => PyErr::from_type(ty, (message,)),
                Err(import) => import,
            },
            SphError::InsufficientNeighbours { particle, .. } => {
                match class(&INSUFFICIENT, "InsufficientNeighboursError") {
                    Ok(ty) => PyErr::from_type(ty, (message, particle)),
                    Err(import) => import,
                }
            }
            SphError::NotConverged { iterations, relative_residual, .. } => {
                match class(&CONVERGENCE, "ConvergenceError") {
                    Ok(ty) => PyErr::from_type(ty, (message, iterations, relative_residual)),
                    Err(import) => import,
                }
            }
            SphError::Interrupted { .. } => PyKeyboardInterrupt::new_err(message),
        }
    })
}
