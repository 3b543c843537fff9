//! sphkit: the numerics of smoothed particle hydrodynamics in pure Rust.
//!
//! - [`kernels`]: kernel functions and their first three radial derivatives.
//! - [`neighbours`]: fixed-radius neighbour search (cell-linked list, CSR output).
//! - [`operators`]: particle operators assembled as sparse matrices ([`sparse::CsrMatrix`]).
//! - [`solve`]: sparse and dense linear solves with condition estimates and typed errors.
//!
//! The Python bindings live in `python` behind the `python` cargo feature (maturin enables it),
//! so `cargo test` and `cargo bench` need no Python.

pub mod error;
pub mod kernels;
pub mod neighbours;
pub mod operators;
mod simd;
pub mod solve;
pub mod sparse;

#[cfg(feature = "python")]
mod python;

pub use error::SphError;
pub use kernels::{Kernel, KernelName, KernelSpec};
