//! One sparse vocabulary for the whole crate, in compressed sparse row (CSR) form:
//!
//! - [`Pattern`]: which entries a matrix stores, canonical (strictly ascending columns per
//!   row). The neighbour search produces one.
//! - [`CsrMatrix`]: an owned matrix on a shared [`Pattern`]; the operator assembly produces
//!   one on the neighbour pattern without copying it, and [`stack_rows`] builds systems from
//!   rows of several.
//! - [`SquareView`]: a borrowed, validated square matrix, what the solvers take
//!   ([`CsrMatrix::as_square`] makes one without copying).
//!
//! Indices are `usize` everywhere in the core; only the Python bindings speak int64.
//!
//! The whole chain, neighbour search to solve, with no conversion in between: u'' = e^x on
//! (0, pi), u(0) = u(pi) = 0, corrected Laplacian of degree 5, Dirichlet rows at both ends.
//!
//! ```
//! use std::sync::Arc;
//! use sphkit::kernels::{Kernel, KernelName, KernelSpec};
//! use sphkit::neighbours::{NeighbourOptions, NeighbourSearch};
//! use sphkit::operators::{Assembly, Functional, ReproducingOptions};
//! use sphkit::solve::{solve, SolveOptions};
//! use sphkit::sparse::RowSource;
//! use sphkit::Particles;
//!
//! let n = 101;
//! let dx = std::f64::consts::PI / (n - 1) as f64;
//! let x: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
//! let volumes = vec![dx; n];
//! let particles = Particles::new(&x, 1).unwrap().with_volumes(&volumes).unwrap();
//! let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 1).unwrap();
//! let h = 3.0 * dx;
//! let search = NeighbourSearch::new(&particles, kernel.support() * h, &NeighbourOptions::default()).unwrap();
//! let pattern = Arc::new(search.pattern().unwrap());
//! let options = ReproducingOptions { degree: 5, ..Default::default() };
//! let lap = Functional::laplacian(1, 1.0, 0.0);
//! let assembly = Assembly::new(&particles, &particles, &pattern, &kernel, h).unwrap();
//! let l = assembly.reproducing(lap, &options).unwrap();
//! let a = l.with_rows(&[0, n - 1], RowSource::Identity).unwrap();
//! let mut b: Vec<f64> = x.iter().map(|x| x.exp()).collect();
//! b[0] = 0.0;
//! b[n - 1] = 0.0;
//! let report = solve(&a.as_square().unwrap(), &b, 1, &SolveOptions::default()).unwrap();
//! let e_pi = std::f64::consts::PI.exp();
//! let exact = |x: f64| x.exp() - 1.0 - (e_pi - 1.0) * x / std::f64::consts::PI;
//! let error = report.solution.iter().zip(&x).map(|(u, &x)| (u - exact(x)).abs()).fold(0.0, f64::max);
//! assert!(error < 1e-5, "{error}"); // fourth order: about 3e-6 at n = 101
//! ```

mod matrix;
mod pattern;
pub mod product;
mod rows;
mod square;

pub use matrix::{split_rows_mut, CsrMatrix};
pub use pattern::Pattern;
pub use product::CsrRef;
pub use rows::{stack_rows, RowBlock, RowSource};
pub use square::SquareView;
