//! The crate's one error type. Bindings map each variant to a Python exception in one place.

use std::fmt;

#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SphError {
    /// A bad argument: names the argument and says what was wrong (Python: ValueError).
    InvalidArgument { argument: &'static str, message: String },
    /// A request too large to allocate (Python: MemoryError).
    OutOfMemory { what: String },
    /// A linear system without a usable solution (Python: sphkit.SingularSystemError).
    Singular { message: String },
    /// Too few neighbours for a requested correction (Python: sphkit.InsufficientNeighboursError).
    InsufficientNeighbours { particle: usize, message: String },
    /// An iterative solve that did not reach its tolerance (Python: sphkit.ConvergenceError).
    NotConverged { iterations: usize, relative_residual: f64, message: String },
    /// Stopped by an [`crate::interrupt::Interrupt`] (Python: KeyboardInterrupt).
    Interrupted { what: String },
}

impl SphError {
    pub fn invalid(argument: &'static str, message: impl Into<String>) -> SphError {
        SphError::InvalidArgument { argument, message: message.into() }
    }
}

impl fmt::Display for SphError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SphError::InvalidArgument { argument, message } => write!(f, "{argument}: {message}"),
            SphError::OutOfMemory { what } => write!(f, "not enough memory for {what}"),
            SphError::Singular { message } => write!(f, "{message}"),
            SphError::InsufficientNeighbours { particle, message } => {
                write!(f, "particle {particle}: {message}")
            }
            SphError::NotConverged { message, .. } => write!(f, "{message}"),
            SphError::Interrupted { what } => write!(f, "{what} was interrupted"),
        }
    }
}

impl std::error::Error for SphError {}
