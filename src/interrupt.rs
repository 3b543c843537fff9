//! [`Interrupt`]: a flag another thread raises to stop a long computation at its next check.
//!
//! The core knows nothing of signals. A caller that does (the Python binding, watching for
//! Ctrl-C while the work runs on another thread) raises the flag; iterative solves check it
//! between iterations and end with [`SphError::Interrupted`].

use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::SphError;

/// A stop request, shared between the computation and whoever may cancel it.
#[derive(Debug, Default)]
pub struct Interrupt {
    raised: AtomicBool,
}

impl Interrupt {
    /// A flag not (yet) raised.
    pub const fn new() -> Interrupt {
        Interrupt { raised: AtomicBool::new(false) }
    }

    /// Ask the computation to stop at its next check.
    pub fn raise(&self) {
        self.raised.store(true, Ordering::Relaxed);
    }

    /// Whether [`Interrupt::raise`] was called.
    pub fn is_raised(&self) -> bool {
        self.raised.load(Ordering::Relaxed)
    }

    /// `Err(Interrupted)` once raised, naming what was stopped.
    pub fn check(&self, what: &str) -> Result<(), SphError> {
        if self.is_raised() {
            Err(SphError::Interrupted { what: what.to_string() })
        } else {
            Ok(())
        }
    }
}

/// A flag nobody raises, for callers that never cancel.
pub static NEVER: Interrupt = Interrupt::new();
