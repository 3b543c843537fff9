//! Linear solves `A x = b` for the sparse systems the particle operators produce: faer's sparse
//! LU and Cholesky, a band LU for 1D operators, dense LU for small systems, a 1-norm condition
//! estimate and typed errors.
//!
//! - The input is a [`SquareView`] (borrowed and validated; [`crate::sparse::CsrMatrix::as_square`]
//!   makes one from an assembled matrix).
//! - [`solve`]: factorise, solve, check, report ([`SolveReport`]).
//! - [`Factorisation`]: keep a factorisation to solve many right-hand sides, or refactorise new
//!   values on the same pattern reusing the symbolic analysis.
//! - [`condition`]: Hager/Higham estimate of `||A^-1||_1`.
//!
//! A solve fails with [`SphError::Singular`] when the matrix is structurally singular, when a
//! pivot is zero, when the solution is not finite, or when the condition estimate exceeds
//! [`SolveOptions::max_condition`] (default [`SINGULAR_CONDITION`], `1/eps`): the answer would
//! carry no correct digits. That threshold is the solve layer's alone; callers that want to
//! warn earlier use [`CONDITION_WARNING`].
//!
//! ```
//! use sphkit::solve::{solve, SolveMethod, SolveOptions};
//! use sphkit::sparse::SquareView;
//! let indptr = [0, 2, 5, 7];
//! let indices = [0, 1, 0, 1, 2, 1, 2];
//! let data = [2.0, -1.0, -1.0, 2.0, -1.0, -1.0, 2.0];
//! let a = SquareView::try_new(3, &indptr, &indices, &data).unwrap();
//! let report = solve(&a, &[1.0, 0.0, 1.0], 1, &SolveOptions::default()).unwrap();
//! assert_eq!(report.method, SolveMethod::DenseLu); // n <= DENSE_MAX_N
//! assert!(report.backward_error < 1e-15);
//! assert!((report.condition - 8.0).abs() < 1e-12); // ||A||_1 ||A^-1||_1 = 4 * 2
//! ```

pub mod amg;
mod auto;
mod band;
pub mod condition;
pub(crate) mod csc;
mod dense;
mod factorisation;
pub mod iterative;
pub mod nested_dissection;
mod ordering;
mod sparse;
mod workspace;

use std::time::Instant;

pub use auto::{choose_method, AutoChoice, ITERATIVE_MIN_N};
pub use band::BandLu;
pub use dense::DenseLu;
use factorisation::Factors;
pub use factorisation::{predict_sparse_lu, Factorisation, SYMMETRY_TOLERANCE};
pub use nested_dissection::nested_dissection;
pub use ordering::{check_permutation, is_banded, ColumnOrdering};
pub use sparse::{LuKernel, LuPrediction, SparseCholesky, SparseLu};

use crate::error::SphError;
use crate::sparse::SquareView;

/// Largest order solved densely by [`SolveMethod::Auto`]. Measured with `sphkit.solve` on a
/// 2-core AMD EPYC (median of 7, including the condition estimate) on a
/// width-11 band matrix and the 2D 5-point Laplacian: dense and sparse LU tie near n = 60-100
/// (n = 50: dense 0.13 ms vs sparse 0.16 ms; n = 100: 0.41 vs 0.24 ms on the band, 0.28 vs
/// 0.27 ms in 2D; n = 200: 1.2 vs 0.39 ms). Particle operators have more entries per row than
/// these, which favours dense, but 64 keeps the `3 n^2` dense memory trivial either way.
pub const DENSE_MAX_N: usize = 64;

/// Condition estimates above this make a solve [`SphError::Singular`] (the default of
/// [`SolveOptions::max_condition`]): `1 / f64::EPSILON`, about 4.5e15, where the answer
/// carries no correct digits.
pub const SINGULAR_CONDITION: f64 = 1.0 / f64::EPSILON;

/// Condition estimates above this deserve a warning: about `1e12 * 1e-16 = 1e-4` of relative
/// error may come from rounding alone.
pub const CONDITION_WARNING: f64 = 1e12;

/// How to factorise.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SolveMethod {
    /// Dense LU for `n <= DENSE_MAX_N`, band LU for a narrow band (see
    /// [`SolveMethod::resolve`]), sparse LU otherwise.
    #[default]
    Auto,
    /// faer's sparse LU with partial pivoting (column ordering: [`SolveOptions::ordering`]).
    SparseLu,
    /// Band LU with partial pivoting ([`BandLu`]): 1D operators on sorted particles.
    BandLu,
    /// faer's dense LU with partial pivoting.
    DenseLu,
    /// faer's sparse Cholesky (AMD ordering); the matrix must be symmetric positive definite.
    Cholesky,
}

impl SolveMethod {
    /// Every method name, as accepted by [`SolveMethod::from_str`](std::str::FromStr).
    pub const NAMES: [&'static str; 5] = ["auto", "sparse_lu", "band_lu", "dense_lu", "cholesky"];

    /// The lower-case name (`"auto"`, `"sparse_lu"`, `"band_lu"`, `"dense_lu"`, `"cholesky"`).
    pub fn as_str(self) -> &'static str {
        match self {
            SolveMethod::Auto => "auto",
            SolveMethod::SparseLu => "sparse_lu",
            SolveMethod::BandLu => "band_lu",
            SolveMethod::DenseLu => "dense_lu",
            SolveMethod::Cholesky => "cholesky",
        }
    }

    /// The concrete method `Auto` stands for on a matrix of order `n` with bandwidths `(kl,
    /// ku)` and at most `max_col` entries per column: dense LU up to [`DENSE_MAX_N`], band LU
    /// when the band is the matrix's real shape (its storage within a few times the entries),
    /// sparse LU otherwise. Other methods are returned unchanged.
    pub fn resolve(self, n: usize, (kl, ku): (usize, usize), max_col: usize) -> SolveMethod {
        match self {
            SolveMethod::Auto if n <= DENSE_MAX_N => SolveMethod::DenseLu,
            SolveMethod::Auto if band::suits_band(kl, ku, max_col) => SolveMethod::BandLu,
            SolveMethod::Auto => SolveMethod::SparseLu,
            other => other,
        }
    }
}

impl std::str::FromStr for SolveMethod {
    type Err = SphError;
    fn from_str(s: &str) -> Result<Self, SphError> {
        match s {
            "auto" => Ok(SolveMethod::Auto),
            "sparse_lu" => Ok(SolveMethod::SparseLu),
            "band_lu" => Ok(SolveMethod::BandLu),
            "dense_lu" => Ok(SolveMethod::DenseLu),
            "cholesky" => Ok(SolveMethod::Cholesky),
            other => Err(SphError::invalid(
                "method",
                format!("unknown solve method {other:?}; choose one of {:?}", SolveMethod::NAMES),
            )),
        }
    }
}

/// Knobs of [`solve`].
#[derive(Clone, Debug, PartialEq)]
pub struct SolveOptions {
    /// The factorisation.
    pub method: SolveMethod,
    /// faer's sparse LU kernel (simplicial / supernodal / its own choice).
    pub lu_kernel: LuKernel,
    /// The sparse LU's column ordering.
    pub ordering: ColumnOrdering,
    /// Estimate the condition number (a few extra solves). Without it only non-finite
    /// solutions and zero pivots are reported as singular.
    pub estimate_condition: bool,
    /// Condition estimates above this are reported as [`SphError::Singular`].
    pub max_condition: f64,
    /// Scale each row (and its right-hand side) by the inverse of its largest entry before
    /// factorising: the solution is the same, and the condition estimate and backward error are
    /// those of the scaled system. Systems mixing boundary rows (entries ~1) with operator rows
    /// (~1/dx^2) otherwise have condition numbers that grow with the domain's scale. A row with no
    /// non-zero entry is then [`SphError::Singular`], naming the row.
    pub equilibrate: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            method: SolveMethod::Auto,
            lu_kernel: LuKernel::Auto,
            ordering: ColumnOrdering::Auto,
            estimate_condition: true,
            max_condition: SINGULAR_CONDITION,
            equilibrate: false,
        }
    }
}

/// Wall-clock seconds per stage of [`solve`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveTimings {
    /// CSR to CSC conversion, ordering, symbolic analysis and numeric factorisation.
    pub factorisation: f64,
    /// The triangular solves for every right-hand side.
    pub solve: f64,
    /// The condition estimate (0 when not requested).
    pub condition: f64,
    /// The backward error.
    pub backward_error: f64,
}

/// The outcome of [`solve`].
#[derive(Clone, Debug, PartialEq)]
pub struct SolveReport {
    /// `x`, column after column (`n * nrhs` values).
    pub solution: Vec<f64>,
    /// Number of right-hand sides.
    pub nrhs: usize,
    /// The normwise backward error `||b - A x||_inf / (||A||_inf ||x||_inf + ||b||_inf)`,
    /// worst over the columns: about `eps` for a stable solve whatever the conditioning.
    /// (The forward error is bounded by about `condition * backward_error`.)
    pub backward_error: f64,
    /// Estimate of `kappa_1(A) = ||A||_1 ||A^-1||_1` (Hager/Higham, a lower bound);
    /// NaN when not requested.
    pub condition: f64,
    /// The method used (never `Auto`).
    pub method: SolveMethod,
    /// The sparse LU's column ordering (`Auto` resolved); `None` for other methods.
    pub ordering: Option<ColumnOrdering>,
    /// Time per stage.
    pub times: SolveTimings,
}

/// `||A||_1` and `||A||_inf`, computed from the matrix a factorisation assembled (repeated
/// entries summed).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Norms {
    pub one: f64,
    pub inf: f64,
}

/// The advice every singular-system error ends with.
pub const SINGULAR_ADVICE: &str = "check the boundary conditions (a pure Neumann problem needs a \
     constraint, e.g. fix one value or add a mean-zero condition) and that every particle has neighbours";

pub(crate) fn singular(what: String) -> SphError {
    SphError::Singular { message: format!("the system is singular: {what}; {SINGULAR_ADVICE}") }
}

/// The tasks faer's parallel factorisations and solves split into, whatever the thread count
/// (their rounding follows the split): up to this many cores work on a sparse or dense LU.
pub const FAER_TASKS: usize = 4;

/// Solves `A X = B` for `nrhs` right-hand sides stored column after column in `rhs`.
///
/// Errors: `InvalidArgument` for a wrong `rhs` length or non-finite `rhs` entries, and for
/// Cholesky on a non-symmetric or indefinite matrix; `Singular` as described in the module
/// docs; `OutOfMemory` when the factors do not fit.
pub fn solve(
    matrix: &SquareView<'_>,
    rhs: &[f64],
    nrhs: usize,
    options: &SolveOptions,
) -> Result<SolveReport, SphError> {
    let n = matrix.n();
    let mut solution = factorisation::check_rhs(n, rhs, nrhs)?;
    if options.max_condition.is_nan() || options.max_condition <= 0.0 {
        return Err(SphError::invalid("max_condition", format!("must be > 0, got {}", options.max_condition)));
    }
    let t0 = Instant::now();
    let scale = if options.equilibrate { Some(row_scales(matrix)?) } else { None };
    let scale = scale.as_deref();
    let factors = Factors::new(matrix, scale, options.method, options.lu_kernel, &options.ordering)?;
    let t1 = Instant::now();
    if let Some(s) = scale {
        solution.iter_mut().enumerate().for_each(|(p, v)| *v *= s[p % n]);
    }
    factors.solve_in_place(&mut solution, nrhs, false);
    let t2 = Instant::now();
    let condition = if options.estimate_condition { factors.condition_estimate() } else { f64::NAN };
    let t3 = Instant::now();
    if let Some(p) = solution.iter().position(|v| !v.is_finite()) {
        return Err(singular(format!("the solution has a non-finite entry ({}) at row {}", solution[p], p % n)));
    }
    if options.estimate_condition && (condition.is_nan() || condition > options.max_condition) {
        return Err(singular(format!(
            "the 1-norm condition number is about {condition:.3e}, above the limit {:.3e}, \
             so the solution would have no correct digits",
            options.max_condition
        )));
    }
    let backward_error = factorisation::backward_error(matrix, scale, factors.norms().inf, &solution, rhs, nrhs);
    let t4 = Instant::now();
    Ok(SolveReport {
        solution,
        nrhs,
        backward_error,
        condition,
        method: factors.method(),
        ordering: factors.ordering().cloned(),
        times: SolveTimings {
            factorisation: (t1 - t0).as_secs_f64(),
            solve: (t2 - t1).as_secs_f64(),
            condition: (t3 - t2).as_secs_f64(),
            backward_error: (t4 - t3).as_secs_f64(),
        },
    })
}

/// The inverse of each row's largest entry: the row equilibration of `matrix`.
pub(crate) fn row_scales(matrix: &SquareView<'_>) -> Result<Vec<f64>, SphError> {
    let (indptr, data) = (matrix.indptr(), matrix.data());
    let mut scale = crate::memory::try_vec(matrix.n(), "row scales")?;
    for i in 0..matrix.n() {
        let max = data[indptr[i]..indptr[i + 1]].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if max == 0.0 {
            return Err(singular(format!(
                "row {i} is zero (no coupling within the kernel's reach, or every coefficient cancels)"
            )));
        }
        scale.push(1.0 / max);
    }
    Ok(scale)
}

#[cfg(test)]
mod tests;
