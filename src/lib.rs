//! sphkit: the numerics of smoothed particle hydrodynamics in pure Rust.
//!
//! The stages of a meshless solve, each usable on its own:
//!
//! - [`particles`]: positions and volumes, checked once ([`Particles`]).
//! - [`kernels`]: kernel functions and their first three radial derivatives.
//! - [`geometry`]: particle generation on a domain (advancing front, thinning).
//! - [`neighbours`]: fixed-radius neighbour search (cell-linked list), a [`sparse::Pattern`].
//! - [`operators`]: particle operators assembled on that pattern ([`sparse::CsrMatrix`]).
//! - [`sparse`]: the one sparse vocabulary (pattern, owned matrix, square view) and the row
//!   operations that put boundary conditions into a system ([`sparse::stack_rows`]).
//! - [`boundary`]: ghost particles folded into an operator (boundary rows are row operations of
//!   [`sparse`]).
//! - [`solve`]: dense, band and sparse LU and Cholesky solves with condition estimates and
//!   typed errors.
//!
//! The [`sparse`] module's example chains them on a boundary value problem. The Python
//! bindings live in `python` behind the `python` cargo feature (maturin enables it), so
//! `cargo test` and `cargo bench` need no Python.

pub mod boundary;
pub mod error;
pub mod geometry;
pub mod interrupt;
pub mod kernels;
pub mod memory;
pub mod neighbours;
pub mod operators;
pub mod particles;
mod simd;
pub mod solve;
pub mod sparse;

#[cfg(feature = "python")]
mod python;

pub use error::SphError;
pub use kernels::{Kernel, KernelName, KernelSpec};
pub use particles::Particles;
