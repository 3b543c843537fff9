//! sphkit: the numerics of smoothed particle hydrodynamics in pure Rust.
//!
//! - [`kernels`]: kernel functions and their first three radial derivatives.
//! - [`neighbours`]: fixed-radius neighbour search (cell-linked list, CSR output).
//!
//! The Python bindings live in `python` behind the `python` cargo feature (maturin enables it),
//! so `cargo test` and `cargo bench` need no Python.

pub mod error;
pub mod kernels;
pub mod neighbours;

#[cfg(feature = "python")]
mod python;

pub use error::SphError;
pub use kernels::{Kernel, KernelName, KernelSpec};
