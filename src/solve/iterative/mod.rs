//! Preconditioned Krylov solvers for the large sparse systems a direct factorisation cannot
//! reach: GMRES with restarts and BiCGStab for the non-symmetric particle operators, conjugate
//! gradients for symmetric positive definite ones; Jacobi, ILU(0) and smoothed-aggregation
//! multigrid ([`super::amg`]) as preconditioners.
//!
//! Everything runs on the current rayon pool and is deterministic: products sum each row in
//! stored order and reductions add fixed chunks in order ([`vector`]), so one thread and many
//! give the same bits. Every solve confirms convergence on the true residual `b - A x`; one that
//! does not reach `rtol` within `maxiter` is [`SphError::NotConverged`], never a silent answer.
//!
//! ```
//! use sphkit::solve::iterative::{solve_iterative, IterativeOptions, KrylovMethod, PreconditionerKind};
//! use sphkit::sparse::SquareView;
//! use sphkit::interrupt::NEVER;
//! // the 1D Laplacian with Dirichlet ends, n = 50
//! let n: usize = 50;
//! let mut indptr = vec![0];
//! let (mut indices, mut data) = (vec![], vec![]);
//! for i in 0..n {
//!     for (j, v) in [(i.wrapping_sub(1), -1.0), (i, 2.0), (i + 1, -1.0)] {
//!         if j < n {
//!             indices.push(j);
//!             data.push(v);
//!         }
//!     }
//!     indptr.push(indices.len());
//! }
//! let a = SquareView::try_new(n, &indptr, &indices, &data).unwrap();
//! let options = IterativeOptions { method: KrylovMethod::Cg, preconditioner: PreconditionerKind::Amg, ..Default::default() };
//! let report = solve_iterative(&a, &vec![1.0; n], &options, &NEVER).unwrap();
//! assert!(report.converged && report.relative_residual <= 1e-10);
//! ```

mod bicgstab;
mod cg;
mod gmres;
mod ilu0;
mod jacobi;
mod operator;
#[cfg(test)]
mod tests;
pub mod vector;
mod workspace;

use std::time::Instant;

pub use ilu0::Ilu0;
pub use jacobi::Jacobi;
pub(crate) use jacobi::{diagonal, inverted};
pub(crate) use operator::csr_product;
pub use operator::{Identity, LinearOperator, Preconditioner};
pub use workspace::Workspace;

use super::amg::{Amg, AmgOptions, AmgSmoother};
use crate::error::SphError;
use crate::interrupt::Interrupt;
use crate::memory::try_vec;
use crate::sparse::SquareView;

/// The Krylov method.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum KrylovMethod {
    /// Restarted GMRES (any non-singular matrix; memory grows with `restart`).
    #[default]
    Gmres,
    /// BiCGStab (non-symmetric; constant memory; may stagnate where GMRES does not).
    Bicgstab,
    /// Conjugate gradients (symmetric positive definite matrix and preconditioner).
    Cg,
}

impl KrylovMethod {
    /// Every name, as accepted by [`KrylovMethod::from_str`](std::str::FromStr).
    pub const NAMES: [&'static str; 3] = ["gmres", "bicgstab", "cg"];

    /// The lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            KrylovMethod::Gmres => "gmres",
            KrylovMethod::Bicgstab => "bicgstab",
            KrylovMethod::Cg => "cg",
        }
    }
}

impl std::str::FromStr for KrylovMethod {
    type Err = SphError;
    fn from_str(s: &str) -> Result<Self, SphError> {
        match s {
            "gmres" => Ok(KrylovMethod::Gmres),
            "bicgstab" => Ok(KrylovMethod::Bicgstab),
            "cg" => Ok(KrylovMethod::Cg),
            other => Err(SphError::invalid(
                "method",
                format!("unknown Krylov method {other:?}; choose one of {:?}", KrylovMethod::NAMES),
            )),
        }
    }
}

/// The preconditioner.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum PreconditionerKind {
    /// None (`M = I`).
    None,
    /// `M = diag(A)`.
    Jacobi,
    /// Incomplete LU without fill.
    Ilu0,
    /// One V-cycle of smoothed-aggregation multigrid.
    #[default]
    Amg,
}

impl PreconditionerKind {
    /// Every name, as accepted by [`PreconditionerKind::from_str`](std::str::FromStr).
    pub const NAMES: [&'static str; 4] = ["none", "jacobi", "ilu0", "amg"];

    /// The lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            PreconditionerKind::None => "none",
            PreconditionerKind::Jacobi => "jacobi",
            PreconditionerKind::Ilu0 => "ilu0",
            PreconditionerKind::Amg => "amg",
        }
    }
}

impl std::str::FromStr for PreconditionerKind {
    type Err = SphError;
    fn from_str(s: &str) -> Result<Self, SphError> {
        match s {
            "none" => Ok(PreconditionerKind::None),
            "jacobi" => Ok(PreconditionerKind::Jacobi),
            "ilu0" => Ok(PreconditionerKind::Ilu0),
            "amg" => Ok(PreconditionerKind::Amg),
            other => Err(SphError::invalid(
                "preconditioner",
                format!("unknown preconditioner {other:?}; choose one of {:?}", PreconditionerKind::NAMES),
            )),
        }
    }
}

/// Knobs of [`solve_iterative`].
#[derive(Clone, Debug, PartialEq)]
pub struct IterativeOptions {
    /// The Krylov method.
    pub method: KrylovMethod,
    /// The preconditioner.
    pub preconditioner: PreconditionerKind,
    /// Stop when `||b - A x||_2 <= rtol ||b||_2`.
    pub rtol: f64,
    /// Most iterations (matrix-vector products with the preconditioned operator).
    pub maxiter: usize,
    /// GMRES restart length (basis vectors kept: `restart + 1` vectors of `n`).
    pub restart: usize,
    /// The multigrid hierarchy's knobs.
    pub amg: AmgOptions,
    /// GMRES only: stop, not converged, as soon as the residual's recent rate of decrease
    /// projects past `maxiter` ([`PROJECTION_FROM`] iterations on), instead of running out
    /// `maxiter` first; for a caller with a cheaper fallback (`auto`'s sparse LU).
    pub give_up_early: bool,
}

/// Under [`AmgSmoother::Auto`], the multigrid's Gauss-Seidel smoothing is kept while the
/// residual's rate projects convergence within this many iterations ([`PROJECTION_FROM`] on);
/// past it the finest level switches to block ILU(0) and the solve goes on from its iterate.
pub const ESCALATE_BEYOND: usize = 150;

/// With `give_up_early`, the first iteration at which GMRES projects its total, and the
/// window of iterations whose residual reduction the projection extrapolates: GMRES's
/// residual falls irregularly over its first few iterations and then at a steady rate.
pub const PROJECTION_FROM: usize = 20;
/// See [`PROJECTION_FROM`].
pub const PROJECTION_WINDOW: usize = 10;

impl Default for IterativeOptions {
    fn default() -> Self {
        IterativeOptions {
            method: KrylovMethod::Gmres,
            preconditioner: PreconditionerKind::Amg,
            rtol: 1e-10,
            maxiter: 1000,
            restart: 40,
            amg: AmgOptions::default(),
            give_up_early: false,
        }
    }
}

/// The outcome of [`solve_iterative`].
#[derive(Clone, Debug, PartialEq)]
pub struct IterativeReport {
    /// `x`.
    pub solution: Vec<f64>,
    /// Iterations taken.
    pub iterations: usize,
    /// `||r_k||_2 / ||b||_2` after each iteration, starting with the initial guess's (the
    /// method's own estimate: GMRES's least-squares residual, the recurred residual of
    /// BiCGStab and CG).
    pub residual_history: Vec<f64>,
    /// The true `||b - A x||_2 / ||b||_2` of the returned `x`.
    pub relative_residual: f64,
    /// The normwise backward error `||b - A x||_inf / (||A||_inf ||x||_inf + ||b||_inf)`, as
    /// the direct solves report it.
    pub backward_error: f64,
    /// Always true in a returned report (an unconverged solve is an error).
    pub converged: bool,
    /// The method and preconditioner used.
    pub method: KrylovMethod,
    /// The preconditioner used.
    pub preconditioner: PreconditionerKind,
    /// Multigrid levels (0 without multigrid) and the operator complexity (sum of the levels'
    /// entries over the finest level's; 1 without multigrid).
    pub levels: usize,
    /// The multigrid's finest smoother at the end (None without multigrid), and the iterations
    /// after which it switched to block ILU(0) (None: it did not).
    pub smoother: Option<AmgSmoother>,
    /// See `smoother`.
    pub escalated_after: Option<usize>,
    /// See `levels`.
    pub operator_complexity: f64,
    /// Seconds: building the preconditioner.
    pub setup_seconds: f64,
    /// Seconds: the iterations.
    pub solve_seconds: f64,
}

/// When to stop.
#[derive(Clone, Copy)]
pub(crate) struct Stop<'a> {
    rtol: f64,
    maxiter: usize,
    norm_b: f64,
    interrupt: &'a Interrupt,
    give_up_early: bool,
}

impl Stop<'_> {
    fn target(&self) -> f64 {
        self.rtol * self.norm_b
    }
}

/// Iterations, restarts and the residual history of a running solve.
pub(crate) struct Progress {
    iterations: usize,
    restarts: usize,
    history: Vec<f64>,
    scale: f64,
    converged: bool,
    /// Iterations at the previous [`Progress::done`], to catch a cycle that makes none.
    checked_at: Option<usize>,
    /// The total iterations projected when the solve gave up early (`give_up_early`).
    projected: Option<f64>,
}

impl Progress {
    fn start(norm_b: f64) -> Progress {
        let scale = if norm_b > 0.0 { 1.0 / norm_b } else { 1.0 };
        Progress {
            iterations: 0,
            restarts: 0,
            history: Vec::new(),
            scale,
            converged: false,
            checked_at: None,
            projected: None,
        }
    }

    /// With `give_up_early`, whether the residual's rate over the last [`PROJECTION_WINDOW`]
    /// iterations projects the solve past `maxiter` (a stalled residual projects forever);
    /// records the projection.
    fn hopeless(&mut self, stop: &Stop<'_>) -> bool {
        let k = self.iterations;
        if !stop.give_up_early || k < PROJECTION_FROM || !k.is_multiple_of(PROJECTION_WINDOW) {
            return false;
        }
        let (now, before) = (self.history[k], self.history[k - PROJECTION_WINDOW]);
        let rate = (now / before).ln() / PROJECTION_WINDOW as f64;
        let projected = if rate < 0.0 { k as f64 + (stop.rtol / now).ln() / rate } else { f64::INFINITY };
        if projected > stop.maxiter as f64 {
            self.projected = Some(projected);
        }
        self.projected.is_some()
    }

    /// Appends a later run's iterations (from the iterate this one ended at).
    fn extend(&mut self, later: Progress) {
        self.iterations += later.iterations;
        self.restarts += later.restarts;
        self.history.extend_from_slice(later.history.get(1..).unwrap_or(&[]));
        self.converged = later.converged;
        self.projected = later.projected;
        self.checked_at = None;
    }

    fn record(&mut self, residual_norm: f64) {
        self.history.push(residual_norm * self.scale);
    }

    /// Whether to stop, given the true residual norm: converged, out of iterations, or (an
    /// error) a restart cycle that made no iteration.
    fn done(&mut self, true_residual: f64, stop: &Stop<'_>) -> Result<bool, SphError> {
        if true_residual <= stop.target() {
            self.converged = true;
            return Ok(true);
        }
        if self.iterations >= stop.maxiter || self.projected.is_some() {
            return Ok(true);
        }
        if self.checked_at == Some(self.iterations) {
            return Err(self.breakdown("the Krylov method", "a restart made no progress"));
        }
        self.checked_at = Some(self.iterations);
        Ok(false)
    }

    fn breakdown(&self, method: &str, why: &str) -> SphError {
        let last = self.history.last().copied().unwrap_or(f64::NAN);
        SphError::NotConverged {
            iterations: self.iterations,
            relative_residual: last,
            message: format!(
                "{method} broke down after {} iterations ({why}; relative residual {last:.3e}); \
                 try solver=\"gmres\", preconditioner=\"amg\", or a direct solver",
                self.iterations
            ),
        }
    }
}

/// A preconditioner built once for `A`, and the Krylov method to run with it: solve as many
/// right-hand sides as needed (a time loop with a fixed matrix builds it once).
pub struct IterativeSolver<'a> {
    a: SquareView<'a>,
    /// `A`'s entries times `2^-a_exponent` when its largest entry is far from 1 (None: `A`'s
    /// own entries, `a_exponent` 0): the methods and the preconditioner see this matrix.
    scaled: Option<Vec<f64>>,
    a_exponent: i32,
    /// The matrix the preconditioner was built from when it is not `A` (its entries scaled as
    /// `A`'s are, when they are far from 1): the block ILU(0) escalation factorises it too.
    built_from: Option<(SquareView<'a>, Option<Vec<f64>>)>,
    preconditioner: Box<dyn Preconditioner + 'a>,
    options: IterativeOptions,
    levels: usize,
    operator_complexity: f64,
    setup_seconds: f64,
    /// `||A||_inf` (row sums of absolute values), for the backward error.
    norm_inf: f64,
    space: Workspace,
}

impl std::fmt::Debug for IterativeSolver<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IterativeSolver")
            .field("n", &self.a.n())
            .field("options", &self.options)
            .field("levels", &self.levels)
            .finish_non_exhaustive()
    }
}

impl<'a> IterativeSolver<'a> {
    /// Checks the options and builds the preconditioner for `a`.
    ///
    /// Errors: `InvalidArgument` for options out of range, a non-canonical `a` for ILU(0) or
    /// multigrid, or CG with a non-symmetric preconditioner; `Singular` when the
    /// preconditioner cannot be built (a zero diagonal or pivot); `Interrupted`; `OutOfMemory`.
    pub fn new(a: &SquareView<'a>, options: &IterativeOptions, interrupt: &Interrupt) -> Result<Self, SphError> {
        Self::with_preconditioner_matrix(a, None, options, interrupt)
    }

    /// Checks the options and builds the preconditioner from `p` (the preconditioner matrix;
    /// None: `a` itself) to solve systems with `a`: PETSc's Amat/Pmat split. A low-order
    /// operator on the same particles can precondition a high-order one whose own multigrid
    /// hierarchy fails (docs/solve.md, "Low-order surrogate").
    ///
    /// Errors: those of [`IterativeSolver::new`], for `p` in place of `a` where they concern
    /// the preconditioner, and `InvalidArgument` naming `preconditioner_matrix` when `p` is not
    /// of `a`'s order.
    pub fn with_preconditioner_matrix(
        a: &SquareView<'a>,
        p: Option<&SquareView<'a>>,
        options: &IterativeOptions,
        interrupt: &Interrupt,
    ) -> Result<Self, SphError> {
        check_options(options)?;
        if let Some(p) = p {
            if p.n() != a.n() {
                return Err(SphError::invalid(
                    "preconditioner_matrix",
                    format!("must have the order of the matrix ({}), got {}", a.n(), p.n()),
                ));
            }
        }
        let t0 = Instant::now();
        let (scaled, a_exponent) = scaled_entries(a)?;
        let built_from = match p {
            Some(p) => Some((*p, scaled_entries(p)?.0)),
            None => None,
        };
        let view = matrix(a, &scaled);
        let source = built_from.as_ref().map_or(view, |(p, data)| matrix(p, data));
        let (preconditioner, levels, operator_complexity) = build_preconditioner(&source, options, interrupt)?;
        let norm_inf = row_sum_norm(&view);
        if options.method == KrylovMethod::Cg && !preconditioner.is_symmetric() {
            return Err(SphError::invalid(
                "preconditioner",
                format!("{} is not symmetric, which CG needs; use solver=\"gmres\"", options.preconditioner.as_str()),
            ));
        }
        Ok(IterativeSolver {
            a: *a,
            scaled,
            a_exponent,
            built_from,
            preconditioner,
            options: options.clone(),
            levels,
            operator_complexity,
            setup_seconds: t0.elapsed().as_secs_f64(),
            norm_inf,
            space: Workspace::default(),
        })
    }

    /// Solves `A x = b` from `x = 0`.
    ///
    /// Errors: `InvalidArgument` for a wrong `rhs` length or non-finite entries, or a
    /// solution with entries beyond the float64 range; `NotConverged` when `rtol` is not reached within `maxiter` iterations or the method
    /// breaks down; `Interrupted`; `OutOfMemory`.
    pub fn solve(&mut self, rhs: &[f64], interrupt: &Interrupt) -> Result<IterativeReport, SphError> {
        let options = self.options.clone();
        let n = self.a.n();
        // The methods solve A' x' = b' with b' = b 2^-e (largest entry about 1) and A' = A
        // 2^-a_exponent, so no norm or product of theirs overflows or underflows; x = x'
        // 2^(e - a_exponent). Scaling by powers of two is exact: on inputs that need none the
        // iterates are those of the unscaled system, bit for bit, times a power of two.
        let mut solution = super::factorisation::check_rhs(n, rhs, 1)?;
        let mut b = self.space.take(n)?;
        b.copy_from_slice(rhs);
        let b_exponent = exponent_of_largest(&b);
        scale_by_power_of_two(&mut b, -b_exponent);
        let rhs = &b[..];
        let t0 = Instant::now();
        solution.iter_mut().for_each(|v| *v = 0.0);
        let norm_b = vector::norm(rhs);
        let stop = Stop {
            rtol: options.rtol,
            maxiter: options.maxiter,
            norm_b,
            interrupt,
            give_up_early: options.give_up_early,
        };
        // Under the automatic smoother the first pass gives up as soon as its rate projects past
        // ESCALATE_BEYOND; the multigrid then smooths with block ILU(0) and the solve goes on
        // (not under CG, which needs the symmetric V-cycle of Gauss-Seidel).
        let escalating = options.preconditioner == PreconditionerKind::Amg
            && options.amg.smoother == AmgSmoother::Auto
            && options.method != KrylovMethod::Cg;
        let first = if escalating {
            Stop { maxiter: options.maxiter.min(ESCALATE_BEYOND), give_up_early: true, ..stop }
        } else {
            stop
        };
        let mut progress = self.iterate(rhs, &mut solution, &first)?;
        let mut escalated_after = None;
        if escalating && !progress.converged {
            let source = match &self.built_from {
                Some((p, data)) => matrix(p, data),
                None => matrix(&self.a, &self.scaled),
            };
            if self.preconditioner.escalate(&source)? {
                escalated_after = Some(progress.iterations);
            }
            let remaining = options.maxiter - progress.iterations;
            if remaining > 0 && (escalated_after.is_some() || !options.give_up_early) {
                let later = self.iterate(rhs, &mut solution, &Stop { maxiter: remaining, ..stop })?;
                progress.extend(later);
            }
        }
        let (a, options, space) = (matrix(&self.a, &self.scaled), &self.options, &mut self.space);
        // both measures are the same for the scaled system as for the caller's
        let mut residual = space.take(n)?;
        a.apply(&solution, &mut residual);
        vector::residual_from_product(rhs, &mut residual);
        let relative_residual = vector::norm(&residual) * progress.scale;
        let inf = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let backward_error = inf(&residual) / (self.norm_inf * inf(&solution) + inf(rhs)).max(f64::MIN_POSITIVE);
        space.give(residual);
        space.give(b);
        scale_by_power_of_two(&mut solution, b_exponent - self.a_exponent);
        if progress.converged && solution.iter().any(|v| !v.is_finite()) {
            return Err(SphError::invalid(
                "rhs",
                "the solution has entries beyond the float64 range (about 1.8e308): rescale the matrix or the right-hand side",
            ));
        }
        if !progress.converged {
            let projection = match progress.projected {
                Some(total) => format!(" (its rate then projected {total:.0} iterations in all)"),
                None => String::new(),
            };
            let escalation = match escalated_after {
                Some(k) => format!(", the multigrid smoothing with block ILU(0) from iteration {k}"),
                None => String::new(),
            };
            return Err(SphError::NotConverged {
                iterations: progress.iterations,
                relative_residual,
                message: format!(
                    "{} with preconditioner {} did not converge: relative residual {relative_residual:.3e} \
                     after {} iterations{projection}{escalation}, above rtol = {:.1e}; raise maxiter, loosen rtol, \
                     {}or solve directly (solver=\"sparse_lu\")",
                    options.method.as_str(),
                    options.preconditioner.as_str(),
                    progress.iterations,
                    options.rtol,
                    if options.preconditioner.as_str() == "amg" { "" } else { "use preconditioner=\"amg\", " }
                ),
            });
        }
        Ok(IterativeReport {
            solution,
            iterations: progress.iterations,
            residual_history: progress.history,
            relative_residual,
            backward_error,
            converged: true,
            method: options.method,
            preconditioner: options.preconditioner,
            levels: self.levels,
            smoother: self.preconditioner.smoother(),
            escalated_after,
            operator_complexity: self.operator_complexity,
            setup_seconds: self.setup_seconds,
            solve_seconds: t0.elapsed().as_secs_f64(),
        })
    }
}

impl IterativeSolver<'_> {
    /// The Krylov method from the guess in `x` until `stop`.
    fn iterate(&mut self, rhs: &[f64], x: &mut [f64], stop: &Stop<'_>) -> Result<Progress, SphError> {
        let a = &matrix(&self.a, &self.scaled);
        let (m, space) = (self.preconditioner.as_mut(), &mut self.space);
        match self.options.method {
            KrylovMethod::Gmres => gmres::gmres(a, m, rhs, x, self.options.restart, stop, space),
            KrylovMethod::Bicgstab => bicgstab::bicgstab(a, m, rhs, x, stop, space),
            KrylovMethod::Cg => cg::cg(a, m, rhs, x, stop, space),
        }
    }
}

/// A matrix whose largest entry lies within `2^UNSCALED_EXPONENT` of 1 either way is solved as
/// given; others on a copy scaled to a largest entry in `[1, 2)`. The multigrid keeps its
/// levels' matrices in single precision (normal range 1.2e-38 to 3.4e38): entries of 1e50
/// round to infinity there (the V-cycle then returns NaN) and entries of 1e-100 to zero (it
/// stops reducing the error). Within `2^32` of 1, entries down to `2^-90` of the largest stay
/// normal in single precision.
const UNSCALED_EXPONENT: i32 = 32;

/// `a`'s entries times `2^-e` and `e`, the exponent of its largest entry, when that is beyond
/// [`UNSCALED_EXPONENT`]; else `(None, 0)`.
fn scaled_entries(a: &SquareView<'_>) -> Result<(Option<Vec<f64>>, i32), SphError> {
    use rayon::prelude::*;
    let e = exponent_of_largest(a.data());
    if e.abs() <= UNSCALED_EXPONENT {
        return Ok((None, 0));
    }
    let mut data = try_vec::<f64>(a.nnz(), "the scaled matrix")?;
    // the capacity is reserved: the parallel extend writes into it without growing
    data.par_extend(a.data().par_iter().copied());
    scale_by_power_of_two(&mut data, -e);
    Ok((Some(data), e))
}

/// The matrix the methods see: `a`, or its pattern with the `scaled` entries.
fn matrix<'s>(a: &SquareView<'s>, scaled: &'s Option<Vec<f64>>) -> SquareView<'s> {
    match scaled {
        Some(data) => SquareView::trusted(a.n(), a.indptr(), a.indices(), data),
        None => *a,
    }
}

/// `floor(log2(max |v_i|))` (0 when every entry is zero): `v 2^-e` has its largest entry in
/// `[1, 2)`.
fn exponent_of_largest(v: &[f64]) -> i32 {
    let largest = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if largest > 0.0 {
        largest.log2().floor() as i32
    } else {
        0
    }
}

/// `v *= 2^e`, exact unless an entry leaves the normal range: in steps whose factors are normal
/// powers of two.
fn scale_by_power_of_two(v: &mut [f64], mut e: i32) {
    while e != 0 {
        let step = e.clamp(-1000, 1000);
        let factor = f64::from_bits(((step + 1023) as u64) << 52);
        vector::scale(factor, v);
        e -= step;
    }
}

/// The preconditioner `options` ask for, built from `source`, with the multigrid's levels and
/// operator complexity (0 and 1 without multigrid).
type Built<'a> = (Box<dyn Preconditioner + 'a>, usize, f64);

fn build_preconditioner<'a>(
    source: &SquareView<'_>,
    options: &IterativeOptions,
    interrupt: &Interrupt,
) -> Result<Built<'a>, SphError> {
    Ok(match options.preconditioner {
        PreconditionerKind::None => (Box::new(Identity), 0, 1.0),
        PreconditionerKind::Jacobi => (Box::new(Jacobi::new(source)?), 0, 1.0),
        PreconditionerKind::Ilu0 => (Box::new(Ilu0::new(&canonical_or_error(source, "ilu0")?)?), 0, 1.0),
        PreconditionerKind::Amg => {
            let amg = Amg::new(&canonical_or_error(source, "amg")?, &options.amg, interrupt)?;
            let (levels, complexity) = (amg.levels(), amg.operator_complexity());
            (Box::new(amg), levels, complexity)
        }
    })
}

/// Solves `A x = b` iteratively from `x = 0`: [`IterativeSolver::new`] then
/// [`IterativeSolver::solve`] (their errors).
pub fn solve_iterative(
    a: &SquareView<'_>,
    rhs: &[f64],
    options: &IterativeOptions,
    interrupt: &Interrupt,
) -> Result<IterativeReport, SphError> {
    IterativeSolver::new(a, options, interrupt)?.solve(rhs, interrupt)
}

/// `max_i sum_j |a_ij|` (repeated entries count separately: an upper bound then).
fn row_sum_norm(a: &SquareView<'_>) -> f64 {
    use rayon::prelude::*;
    let (indptr, data) = (a.indptr(), a.data());
    (0..a.n())
        .into_par_iter()
        .with_min_len(vector::CHUNK)
        .map(|i| data[indptr[i]..indptr[i + 1]].iter().map(|v| v.abs()).sum::<f64>())
        .reduce(|| 0.0, f64::max)
}

fn check_options(options: &IterativeOptions) -> Result<(), SphError> {
    if !(options.rtol > 0.0 && options.rtol < 1.0) {
        return Err(SphError::invalid("rtol", format!("must be in (0, 1), got {}", options.rtol)));
    }
    if options.maxiter == 0 {
        return Err(SphError::invalid("maxiter", "must be at least 1"));
    }
    if options.restart == 0 {
        return Err(SphError::invalid("restart", "must be at least 1"));
    }
    options.amg.check()
}

/// `a` itself when canonical (ascending columns, no repeats), which ILU(0) and multigrid need.
fn canonical_or_error<'a>(a: &SquareView<'a>, what: &str) -> Result<SquareView<'a>, SphError> {
    if a.is_canonical() {
        Ok(*a)
    } else {
        Err(SphError::invalid(
            "matrix",
            format!(
                "preconditioner {what:?} needs canonical CSR (ascending columns, no repeated entries); \
                 call sum_duplicates() and sort_indices() on the scipy matrix first"
            ),
        ))
    }
}
