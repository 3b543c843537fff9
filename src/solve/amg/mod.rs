//! Smoothed-aggregation algebraic multigrid (Vaněk, Mandel & Brezina 1996), as a preconditioner
//! for the Krylov solvers of [`super::iterative`]: one V-cycle per application.
//!
//! Setup, level by level until at most [`AmgOptions::max_coarse`] unknowns remain: aggregate
//! the strength graph (`aggregation.rs`), build the smoothed prolongator `P` (`prolongation.rs`),
//! and form the Galerkin operator `P^T A P` with the sparse products of
//! [`crate::sparse::product`]. The coarsest level is factorised directly. The smoother is
//! Gauss-Seidel over coloured blocks of rows (`smoother.rs`): forward before the coarse
//! correction and backward after, so the V-cycle is symmetric when `A` is. Defaults: pyamg's
//! (`smoothed_aggregation_solver`) prolongator weight 4/3 and one sweep before and after,
//! with the classical strength measure at theta = 0.25 (see `aggregation.rs` for why).
//!
//! Where a point smoother cannot work (rows whose diagonal is small against their other
//! entries: [`AmgSmoother`]), the finest level smooths with block ILU(0) instead
//! (`ilu_smoother.rs`); [`Amg::escalate`] switches a built hierarchy to it.
//!
//! Every stage is deterministic whatever the number of threads.

mod aggregation;
mod compact;
mod ilu_smoother;
mod prolongation;
mod smoother;

use compact::Compact;
use ilu_smoother::IluSmoother;
use smoother::{Colouring, Direction, Smoother};

use super::factorisation::Factors;
use super::iterative::{diagonal, inverted, Preconditioner};
use super::{ColumnOrdering, LuKernel, SolveMethod};
use crate::error::SphError;
use crate::interrupt::Interrupt;
use crate::sparse::product::{multiply, transpose};
use crate::sparse::{CsrMatrix, SquareView};

/// Knobs of the multigrid hierarchy.
#[derive(Clone, Debug, PartialEq)]
pub struct AmgOptions {
    /// Strength threshold `theta` in `[0, 1)`: `i - j` is strong when
    /// `|a_ij| >= theta max_(k != i) |a_ik|` (see `aggregation.rs`).
    pub strength: f64,
    /// Most levels, the finest included.
    pub max_levels: usize,
    /// Stop coarsening at this many unknowns (the coarsest level is factorised).
    pub max_coarse: usize,
    /// Gauss-Seidel sweeps before and after each coarse correction.
    pub sweeps: usize,
    /// `omega` of the prolongator smoothing `(I - omega / rho(D^-1 A) D^-1 A)`, in `(0, 2)`.
    pub prolongator_weight: f64,
    /// The finest level's smoother.
    pub smoother: AmgSmoother,
    /// V-cycles per application, each on the residual the previous ones left (a fixed linear
    /// map: GMRES's guarantees hold): a closer inverse of the matrix the hierarchy was built
    /// from, which a preconditioner matrix other than the solved one needs.
    pub cycles: usize,
}

/// The finest level's smoother (the coarser levels' is always Gauss-Seidel: the Galerkin
/// products average the rows that trouble a point smoother into well-behaved ones).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum AmgSmoother {
    /// Gauss-Seidel, switched to block ILU(0) by the Krylov solver when its convergence is
    /// slow ([`Amg::escalate`]).
    #[default]
    Auto,
    /// Gauss-Seidel over coloured blocks: one pass over the matrix per sweep.
    GaussSeidel,
    /// Block Gauss-Seidel with ILU(0) block solves: a factorisation of the diagonal blocks at
    /// setup (about `nnz^2 / (4 n)` operations), two triangular solves and a product per sweep.
    Ilu0,
}

impl AmgSmoother {
    /// Every name, as accepted by [`AmgSmoother::from_str`](std::str::FromStr).
    pub const NAMES: [&'static str; 3] = ["auto", "gauss_seidel", "ilu0"];

    /// The lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            AmgSmoother::Auto => "auto",
            AmgSmoother::GaussSeidel => "gauss_seidel",
            AmgSmoother::Ilu0 => "ilu0",
        }
    }
}

impl std::str::FromStr for AmgSmoother {
    type Err = SphError;
    fn from_str(s: &str) -> Result<Self, SphError> {
        match s {
            "auto" => Ok(AmgSmoother::Auto),
            "gauss_seidel" => Ok(AmgSmoother::GaussSeidel),
            "ilu0" => Ok(AmgSmoother::Ilu0),
            other => Err(SphError::invalid(
                "smoother",
                format!("unknown multigrid smoother {other:?}; choose one of {:?}", AmgSmoother::NAMES),
            )),
        }
    }
}

impl Default for AmgOptions {
    fn default() -> Self {
        AmgOptions {
            strength: 0.25,
            max_levels: 10,
            max_coarse: 500,
            sweeps: 1,
            prolongator_weight: 4.0 / 3.0,
            smoother: AmgSmoother::Auto,
            cycles: 1,
        }
    }
}

impl AmgOptions {
    /// Errors: `InvalidArgument` naming the knob out of range.
    pub fn check(&self) -> Result<(), SphError> {
        if !(0.0..1.0).contains(&self.strength) {
            return Err(SphError::invalid("strength", format!("must be in [0, 1), got {}", self.strength)));
        }
        if self.max_levels == 0 {
            return Err(SphError::invalid("max_levels", "must be at least 1"));
        }
        if self.max_coarse == 0 {
            return Err(SphError::invalid("max_coarse", "must be at least 1"));
        }
        if self.sweeps == 0 {
            return Err(SphError::invalid("sweeps", "must be at least 1"));
        }
        if self.cycles == 0 {
            return Err(SphError::invalid("cycles", "must be at least 1"));
        }
        if !(self.prolongator_weight > 0.0 && self.prolongator_weight < 2.0) {
            return Err(SphError::invalid(
                "prolongator_weight",
                format!("must be in (0, 2), got {}", self.prolongator_weight),
            ));
        }
        Ok(())
    }
}

/// A level above the coarsest: its operator, smoother (block ILU(0) in place of Gauss-Seidel
/// where set), prolongator `P` to the next level and restriction `R = P^T` (single precision:
/// `compact.rs`), and scratch vectors.
#[derive(Debug)]
struct Level {
    a: Compact,
    smoother: Smoother,
    ilu: Option<IluSmoother>,
    p: Compact,
    r: Compact,
    x: Vec<f64>,
    b: Vec<f64>,
    residual: Vec<f64>,
}

/// Below this smallest pivot over its row's largest entry a block ILU(0) is not used: its
/// triangular solves would amplify rounding more than the smoothing gains.
const ILU_PIVOT_MIN: f64 = 1e-8;

/// Largest coarsest level that is factorised; a larger one (coarsening stalled: the strength
/// graph fell apart) is treated with [`COARSEST_SWEEPS`] symmetric Gauss-Seidel sweeps.
const COARSEST_DIRECT_MAX: usize = 5000;

/// Sweeps each way on a coarsest level too large to factorise.
const COARSEST_SWEEPS: usize = 4;

/// How the coarsest level is solved.
#[derive(Debug)]
enum Coarsest {
    Direct(Factors),
    Smoothed(Smoother),
}

/// A smoothed-aggregation hierarchy for a matrix (which it does not keep).
#[derive(Debug)]
pub struct Amg {
    levels: Vec<Level>,
    /// The coarsest operator (for its sweeps when it is too large to factorise).
    last: Compact,
    coarsest: Coarsest,
    coarsest_b: Vec<f64>,
    coarsest_x: Vec<f64>,
    sweeps: usize,
    /// V-cycles per application, and their scratch (the residual left, the next correction).
    cycles: usize,
    cycle_residual: Vec<f64>,
    cycle_correction: Vec<f64>,
}

impl Amg {
    /// Builds the hierarchy for `a` (canonical CSR).
    ///
    /// Errors: `Singular` for a zero diagonal entry or a singular coarsest operator;
    /// `Interrupted`; `OutOfMemory`.
    pub fn new(a: &SquareView<'_>, options: &AmgOptions, interrupt: &Interrupt) -> Result<Amg, SphError> {
        options.check()?;
        // the current level's operator in double precision (None: `a` itself)
        let mut current: Option<CsrMatrix> = None;
        let mut levels = Vec::new();
        let mut near_null = vec![1.0; a.n()];
        loop {
            interrupt.check("the multigrid setup")?;
            let op = current.as_ref().map_or(a.csr(), |m| m.csr());
            let n = op.nrows();
            if n <= options.max_coarse || levels.len() + 1 >= options.max_levels {
                break;
            }
            let diag = diagonal(&SquareView::trusted(n, op.indptr, op.indices, op.data))?;
            let inv_diag = inverted(diag, "the multigrid smoother")?;
            // a level's steps each take up to about a second on a fine 3D level: check between them
            let stage = "the multigrid setup";
            let aggregates = aggregation::aggregate(op, options.strength);
            if aggregates.count == 0 || aggregates.count * 10 > n * 9 {
                break; // no coarsening left to gain
            }
            interrupt.check(stage)?;
            let (t, coarse_null) = prolongation::tentative(&aggregates, &near_null);
            let rho = prolongation::spectral_radius(op, &inv_diag);
            interrupt.check(stage)?;
            let weight = if rho > 0.0 { options.prolongator_weight / rho } else { 0.0 };
            let p = prolongation::smoothed(op, &inv_diag, &aggregates, &t, weight)?;
            interrupt.check(stage)?;
            let r = transpose(p.csr())?;
            let ap = multiply(op, p.csr(), interrupt)?;
            let next = multiply(r.csr(), ap.csr(), interrupt)?;
            let compact = Compact::new(op)?;
            let smoother = Smoother::new(&compact, inv_diag);
            let ilu = if levels.is_empty() && options.smoother == AmgSmoother::Ilu0 {
                Some(block_ilu(op, &compact)?)
            } else {
                None
            };
            levels.push(Level {
                smoother,
                ilu,
                a: compact,
                p: Compact::new(p.csr())?,
                r: Compact::new(r.csr())?,
                x: vec![0.0; n],
                b: vec![0.0; n],
                residual: vec![0.0; n],
            });
            current = Some(next);
            near_null = coarse_null;
        }
        let last = current.as_ref().map_or(*a, |m| {
            let c = m.csr();
            SquareView::trusted(c.nrows(), c.indptr, c.indices, c.data)
        });
        let coarsest = if last.n() <= COARSEST_DIRECT_MAX {
            let factors = Factors::new(&last, None, SolveMethod::Auto, LuKernel::Auto, &ColumnOrdering::Auto).map_err(
                |e| match e {
                    SphError::Singular { message } => SphError::Singular {
                        message: format!(
                            "the multigrid's coarsest operator ({} unknowns) is singular: {message}",
                            last.n()
                        ),
                    },
                    other => other,
                },
            )?;
            Coarsest::Direct(factors)
        } else {
            // coarsening stalled above what a factorisation should take: smooth there instead
            let inv_diag = inverted(diagonal(&last)?, "the multigrid smoother")?;
            Coarsest::Smoothed(Smoother::new(&Compact::new(last.csr())?, inv_diag))
        };
        let n = last.n();
        Ok(Amg {
            levels,
            last: Compact::new(last.csr())?,
            coarsest,
            coarsest_b: vec![0.0; n],
            coarsest_x: vec![0.0; n],
            sweeps: options.sweeps,
            cycles: options.cycles,
            cycle_residual: Vec::new(),
            cycle_correction: Vec::new(),
        })
    }

    /// Switches the finest level of the hierarchy built for `a` to block ILU(0) smoothing; false
    /// when it already smooths so, has no level to smooth (a factorised single level), or the
    /// factorisation meets a pivot too small to trust (the hierarchy is then unchanged).
    ///
    /// Errors: `OutOfMemory`.
    pub fn escalate(&mut self, a: &SquareView<'_>) -> Result<bool, SphError> {
        let Some(finest) = self.levels.first_mut() else { return Ok(false) };
        if finest.ilu.is_some() {
            return Ok(false);
        }
        match block_ilu(a.csr(), &finest.a) {
            Ok(ilu) => {
                finest.ilu = Some(ilu);
                Ok(true)
            }
            Err(SphError::Singular { .. }) => Ok(false),
            Err(other) => Err(other),
        }
    }

    /// The finest level's smoother: "gauss_seidel" or "ilu0".
    pub fn smoother(&self) -> AmgSmoother {
        match self.levels.first() {
            Some(Level { ilu: Some(_), .. }) => AmgSmoother::Ilu0,
            _ => AmgSmoother::GaussSeidel,
        }
    }

    /// Number of levels, the finest and the coarsest included.
    pub fn levels(&self) -> usize {
        self.levels.len() + 1
    }

    /// Sum of the entries of every level's operator over the finest's.
    pub fn operator_complexity(&self) -> f64 {
        let total: usize = self.levels.iter().map(|l| l.a.nnz()).sum::<usize>() + self.last.nnz();
        let finest = self.levels.first().map_or(&self.last, |l| &l.a).nnz();
        total as f64 / finest.max(1) as f64
    }

    /// Unknowns per level, finest first.
    pub fn level_sizes(&self) -> Vec<usize> {
        self.levels.iter().map(|l| l.x.len()).chain([self.coarsest_b.len()]).collect()
    }

    /// [`AmgOptions::cycles`] V-cycles on `A x = b` from `x = 0`: the later ones each correct
    /// `x` by a V-cycle on the residual `b - A x` (the finest operator's rounded copy).
    fn cycles(&mut self, b: &[f64], x: &mut [f64]) {
        self.vcycle(b, x);
        if self.cycles < 2 || self.levels.is_empty() {
            return; // one cycle asked for, or the one level was solved exactly
        }
        let n = b.len();
        let mut residual = std::mem::take(&mut self.cycle_residual);
        let mut correction = std::mem::take(&mut self.cycle_correction);
        residual.resize(n, 0.0);
        correction.resize(n, 0.0);
        for _ in 1..self.cycles {
            self.levels[0].a.product(x, &mut residual, false);
            residual.iter_mut().zip(b).for_each(|(r, b)| *r = b - *r);
            self.vcycle(&residual, &mut correction);
            x.iter_mut().zip(&correction).for_each(|(x, c)| *x += c);
        }
        self.cycle_residual = residual;
        self.cycle_correction = correction;
    }

    /// One V-cycle on `A x = b` from `x = 0`.
    fn vcycle(&mut self, b: &[f64], x: &mut [f64]) {
        let Amg { levels, last, coarsest, coarsest_b, coarsest_x, sweeps, .. } = self;
        let depth = levels.len();
        if depth == 0 {
            coarsest.solve(last, b, x);
            return;
        }
        levels[0].b.copy_from_slice(b);
        for l in 0..depth {
            let (level, below) = levels[l..].split_first_mut().expect("l < depth");
            level.x.iter_mut().for_each(|v| *v = 0.0);
            for _ in 0..*sweeps {
                level.smooth(Direction::Forward);
            }
            level.a.product(&level.x, &mut level.residual, false);
            level.residual.iter_mut().zip(&level.b).for_each(|(r, b)| *r = b - *r);
            let next_b = match below.first_mut() {
                Some(next) => &mut next.b,
                None => &mut *coarsest_b,
            };
            level.r.product(&level.residual, next_b, false);
        }
        coarsest.solve(last, coarsest_b, coarsest_x);
        for l in (0..depth).rev() {
            let (level, below) = levels[l..].split_first_mut().expect("l < depth");
            let correction: &[f64] = match below.first() {
                Some(next) => &next.x,
                None => coarsest_x,
            };
            level.p.product(correction, &mut level.x, true);
            for _ in 0..*sweeps {
                level.smooth(Direction::Backward);
            }
        }
        x.copy_from_slice(&levels[0].x);
    }
}

impl Level {
    /// One sweep of the level's smoother on `A x = b`.
    fn smooth(&mut self, direction: Direction) {
        match &self.ilu {
            Some(ilu) => ilu.sweep(&self.a, &self.b, &mut self.x, direction),
            None => self.smoother.sweep(&self.a, &self.b, &mut self.x, direction),
        }
    }
}

/// The block ILU(0) smoother of `op` (double precision; `compact`: its rounded copy, whose
/// rows the blocks follow). Errors: `Singular` for a zero pivot, or one below
/// [`ILU_PIVOT_MIN`] of its row; `OutOfMemory`.
fn block_ilu(op: crate::sparse::CsrRef<'_>, compact: &Compact) -> Result<IluSmoother, SphError> {
    let ilu = IluSmoother::new(op, Colouring::new(compact))?;
    let ratio = ilu.pivot_ratio();
    if ratio < ILU_PIVOT_MIN {
        return Err(SphError::Singular {
            message: format!("block ILU(0) met a pivot {ratio:.1e} of its row's largest entry"),
        });
    }
    Ok(ilu)
}

impl Coarsest {
    /// `x` with `a x = b` (exactly, or approximately by symmetric sweeps).
    fn solve(&mut self, a: &Compact, b: &[f64], x: &mut [f64]) {
        match self {
            Coarsest::Direct(factors) => {
                x.copy_from_slice(b);
                factors.solve_in_place(x, 1, false);
            }
            Coarsest::Smoothed(smoother) => {
                x.iter_mut().for_each(|v| *v = 0.0);
                for _ in 0..COARSEST_SWEEPS {
                    smoother.sweep(a, b, x, Direction::Forward);
                    smoother.sweep(a, b, x, Direction::Backward);
                }
            }
        }
    }
}

impl Preconditioner for Amg {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        self.cycles(r, z);
    }
    fn is_symmetric(&self) -> bool {
        // the block ILU(0) sweeps are not each other's transposes
        self.smoother() == AmgSmoother::GaussSeidel
    }
    fn escalate(&mut self, a: &SquareView<'_>) -> Result<bool, SphError> {
        Amg::escalate(self, a)
    }
    fn smoother(&self) -> Option<AmgSmoother> {
        Some(Amg::smoother(self))
    }
}
