use std::sync::Arc;

use rayon::prelude::*;

use super::super::monomials::Basis;
use super::super::{first_error, moments, qr, WHAT};
use super::check_assembly;
use crate::error::SphError;
use crate::interrupt::{Interrupt, NEVER};
use crate::kernels::{Kernel, RadialEvaluator};
use crate::memory::try_zeros;
use crate::particles::Particles;
use crate::sparse::{split_rows_mut, CsrMatrix, Pattern};

/// The highest polynomial degree the correction reproduces.
pub const MAX_DEGREE: usize = 12;

/// The number of monomials of degree <= `degree` in `dim` variables: the size of each row's
/// moment system.
pub fn basis_size(dim: usize, degree: usize) -> usize {
    Basis::new(dim, degree.min(MAX_DEGREE)).len()
}

/// The radial kernel derivatives the correction evaluates: the kernel values only.
pub const KERNEL_ORDERS: &[usize] = &[0];

/// A linear differential functional at a point:
/// `sum_a second[a] d^2u/dx_a^2 + sum_a first[a] du/dx_a + value * u`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Functional {
    pub second: [f64; 3],
    pub first: [f64; 3],
    pub value: f64,
}

impl Functional {
    /// a lap u + c u in `dim` dimensions (in 1D, a u'' + c u).
    pub fn laplacian(dim: usize, a: f64, c: f64) -> Functional {
        let mut second = [0.0; 3];
        second[..dim].iter_mut().for_each(|s| *s = a);
        Functional { second, first: [0.0; 3], value: c }
    }
    /// The derivative along `direction` (a Neumann row with the outward normal).
    pub fn directional(direction: [f64; 3]) -> Functional {
        Functional { second: [0.0; 3], first: direction, value: 0.0 }
    }
    /// The highest derivative taken (0, 1 or 2): the lowest degree that can reproduce it.
    pub fn order(&self) -> usize {
        if self.second.iter().any(|&s| s != 0.0) {
            2
        } else if self.first.iter().any(|&f| f != 0.0) {
            1
        } else {
            0
        }
    }
    fn is_finite(&self) -> bool {
        self.second.iter().chain(&self.first).chain([&self.value]).all(|v| v.is_finite())
    }
    /// L[P](0) for the monomial y^alpha in scaled variables y = x / scale.
    fn on_monomial(&self, alpha: &[usize; 3], scale: f64) -> f64 {
        let total: usize = alpha.iter().sum();
        let axis = alpha.iter().position(|&e| e > 0);
        match (total, axis) {
            (0, _) => self.value,
            (1, Some(a)) => self.first[a] / scale,
            (2, Some(a)) if alpha[a] == 2 => 2.0 * self.second[a] / (scale * scale),
            _ => 0.0,
        }
    }
}

/// The smoothing length of each row's kernel.
#[derive(Clone, Copy, Debug)]
pub enum Smoothing<'a> {
    /// One h for every row.
    Uniform(f64),
    /// One h per target: target i's row weighs its neighbours by W(x_j - x_i, h_i), for
    /// particles whose spacing varies (the pattern must reach `support * h_i` in row i).
    PerTarget(&'a [f64]),
}

impl From<f64> for Smoothing<'_> {
    fn from(h: f64) -> Self {
        Smoothing::Uniform(h)
    }
}

impl Smoothing<'_> {
    /// The largest h.
    pub fn largest(&self) -> f64 {
        match self {
            Smoothing::Uniform(h) => *h,
            Smoothing::PerTarget(hs) => hs.iter().copied().fold(0.0, f64::max),
        }
    }
}

/// The functional of each assembled row.
#[derive(Clone, Copy, Debug)]
pub enum RowFunctionals<'a> {
    /// One functional for every row.
    Same(Functional),
    /// One per row (for example Neumann rows along each boundary particle's own normal).
    PerRow(&'a [Functional]),
}

#[derive(Clone, Copy, Debug)]
pub struct ReproducingOptions {
    /// Highest polynomial degree reproduced exactly (3 for a second-order Laplacian).
    pub degree: usize,
    /// Relative size below which a pivot of the moment QR counts as zero.
    pub rank_tolerance: f64,
}

impl Default for ReproducingOptions {
    fn default() -> Self {
        ReproducingOptions { degree: 3, rank_tolerance: 1e-12 }
    }
}

/// The rows of `functional` at every target, on `pattern` (the neighbours of each target among
/// the sources: at least as many as monomials, in general position), sharing it.
///
/// Errors: `InvalidArgument` for inconsistent inputs or a degree outside
/// `functional.order()..=MAX_DEGREE`; `InsufficientNeighbours` naming the lowest target whose
/// neighbours cannot carry the correction; `OutOfMemory`.
pub fn assemble<'s>(
    targets: &Particles,
    sources: &Particles,
    pattern: &Arc<Pattern>,
    kernel: &Kernel,
    h: impl Into<Smoothing<'s>>,
    functional: &Functional,
    options: &ReproducingOptions,
) -> Result<CsrMatrix, SphError> {
    let same = RowFunctionals::Same(*functional);
    assemble_interruptible(targets, sources, pattern, None, kernel, h.into(), same, options, &NEVER)
}

/// The rows at the targets `rows` only (row `k` of the result belongs to target `rows[k]`,
/// with the neighbours of `pattern`'s row `rows[k]`), each with its functional.
///
/// Errors as [`assemble`]; also `InvalidArgument` for a row out of range or a `PerRow` list
/// of the wrong length. A particle named in an error is a target index (`rows[k]`).
#[allow(clippy::too_many_arguments)]
pub fn assemble_rows<'s>(
    targets: &Particles,
    sources: &Particles,
    pattern: &Pattern,
    rows: &[usize],
    kernel: &Kernel,
    h: impl Into<Smoothing<'s>>,
    functionals: RowFunctionals<'_>,
    options: &ReproducingOptions,
) -> Result<CsrMatrix, SphError> {
    let selected = Arc::new(pattern.select_rows(rows)?);
    let mut values = try_zeros(selected.nnz(), "operator values")?;
    let h = h.into();
    fill_with(targets, sources, pattern, Some(rows), kernel, h, functionals, options, true, &NEVER, &mut values)?;
    CsrMatrix::new(selected, values)
}

/// [`assemble`] (`rows` None: every target, on `pattern` itself) or [`assemble_rows`] (the
/// targets `rows`, on their rows of `pattern`), with one functional or one per row, ending
/// early with `Interrupted` once `interrupt` is raised (checked before every row).
///
/// Errors as [`assemble_rows`]; `Interrupted`.
#[allow(clippy::too_many_arguments)]
pub fn assemble_interruptible(
    targets: &Particles,
    sources: &Particles,
    pattern: &Arc<Pattern>,
    rows: Option<&[usize]>,
    kernel: &Kernel,
    h: Smoothing<'_>,
    functionals: RowFunctionals<'_>,
    options: &ReproducingOptions,
    interrupt: &Interrupt,
) -> Result<CsrMatrix, SphError> {
    let selected = match rows {
        Some(rows) => Arc::new(pattern.select_rows(rows)?),
        None => pattern.clone(),
    };
    let mut values = try_zeros(selected.nnz(), "operator values")?;
    fill_with(targets, sources, pattern, rows, kernel, h, functionals, options, true, interrupt, &mut values)?;
    CsrMatrix::new(selected, values)
}

/// The values of the rows `rows` (all when `None`) of `pattern`, written in order into `out`;
/// the LDL^T fast path is turned off when `fast` is false (for comparisons).
#[allow(clippy::too_many_arguments)]
fn fill_with(
    targets: &Particles,
    sources: &Particles,
    pattern: &Pattern,
    rows: Option<&[usize]>,
    kernel: &Kernel,
    h: Smoothing<'_>,
    functionals: RowFunctionals<'_>,
    options: &ReproducingOptions,
    fast: bool,
    interrupt: &Interrupt,
    out: &mut [f64],
) -> Result<(), SphError> {
    if let Smoothing::PerTarget(hs) = h {
        if hs.len() != targets.len() {
            return Err(SphError::invalid("h", format!("has {} values for {} targets", hs.len(), targets.len())));
        }
        if let Some(i) = hs.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(SphError::invalid("h", format!("must be finite and > 0, got {} at target {i}", hs[i])));
        }
    }
    check_assembly(targets, sources, pattern, kernel, h.largest(), false)?;
    let dim = targets.dim();
    let n_rows = rows.map_or(pattern.nrows(), <[usize]>::len);
    let order = match functionals {
        RowFunctionals::Same(f) => {
            if !f.is_finite() {
                return Err(SphError::invalid("functional", "every coefficient must be finite"));
            }
            f.order()
        }
        RowFunctionals::PerRow(fs) => {
            if fs.len() != n_rows {
                return Err(SphError::invalid("functionals", format!("has {} entries for {n_rows} rows", fs.len())));
            }
            if let Some(k) = fs.iter().position(|f| !f.is_finite()) {
                return Err(SphError::invalid("functionals", format!("row {k}: every coefficient must be finite")));
            }
            fs.iter().map(Functional::order).max().unwrap_or(0)
        }
    };
    if !(order..=MAX_DEGREE).contains(&options.degree) {
        return Err(SphError::invalid(
            "degree",
            format!(
                "must be in {order}..={MAX_DEGREE} for a functional with derivatives of order {order}, got {}",
                options.degree
            ),
        ));
    }
    if let Some(&r) = rows.and_then(|rows| rows.iter().find(|&&r| r >= pattern.nrows())) {
        return Err(SphError::invalid("rows", format!("row {r} is out of range for {} targets", pattern.nrows())));
    }
    let basis = Basis::new(dim, options.degree);
    let (scale, evaluator) = match h {
        Smoothing::Uniform(h) => (kernel.support() * h, kernel.evaluator(h, 0)),
        // each row's distances are in units of its own h: a constant factor per row, which the
        // correction's weights do not depend on, turns W(r, h_i) into W(r / h_i, 1)
        Smoothing::PerTarget(_) => (kernel.support(), kernel.evaluator(1.0, 0)),
    };
    let rhs_of =
        |f: &Functional| -> Vec<f64> { basis.exponents.iter().map(|alpha| f.on_monomial(alpha, scale)).collect() };
    let rhs = match (h, functionals) {
        (Smoothing::PerTarget(hs), f) => Rhs::Scaled(hs, f),
        (_, RowFunctionals::Same(f)) => Rhs::Same(rhs_of(&f)),
        (_, RowFunctionals::PerRow(fs)) => Rhs::PerRow(fs.iter().flat_map(rhs_of).collect()),
    };
    let assembly =
        Rows { targets, sources, pattern, rows, kernel: evaluator, scale, basis, rhs, options, fast, interrupt };
    match dim {
        1 => assembly.fill::<1>(out),
        2 => assembly.fill::<2>(out),
        _ => assembly.fill::<3>(out),
    }
}

/// L[P_k](0) for every monomial: one list for all rows, one after another per row, or computed
/// for each row at its own h (in units of which its distances are then measured).
enum Rhs<'a> {
    Same(Vec<f64>),
    PerRow(Vec<f64>),
    Scaled(&'a [f64], RowFunctionals<'a>),
}

/// Rows per parallel task: enough to make scheduling free, few enough to balance two threads.
const BLOCK: usize = 128;

/// Everything the rows share.
struct Rows<'a> {
    targets: &'a Particles<'a>,
    sources: &'a Particles<'a>,
    pattern: &'a Pattern,
    /// The target of each output row (output row k is target k when `None`).
    rows: Option<&'a [usize]>,
    kernel: RadialEvaluator<'a>,
    scale: f64,
    basis: Basis,
    rhs: Rhs<'a>,
    options: &'a ReproducingOptions,
    fast: bool,
    /// Checked before every row: a raised one ends the assembly with `Interrupted`.
    interrupt: &'a Interrupt,
}

impl Rows<'_> {
    fn target(&self, k: usize) -> usize {
        self.rows.map_or(k, |rows| rows[k])
    }

    /// Row k's right-hand side (written into `scratch` when computed per row), and the
    /// factor that turns its distances into the kernel's argument (1 but for per-target h).
    fn rhs<'s>(&'s self, k: usize, scratch: &'s mut Vec<f64>) -> (&'s [f64], f64) {
        let m = self.basis.len();
        match &self.rhs {
            Rhs::Same(r) => (r, 1.0),
            Rhs::PerRow(r) => (&r[k * m..(k + 1) * m], 1.0),
            Rhs::Scaled(hs, functionals) => {
                let h = hs[self.target(k)];
                let f = match functionals {
                    RowFunctionals::Same(f) => f,
                    RowFunctionals::PerRow(fs) => &fs[k],
                };
                scratch.clear();
                scratch.extend(self.basis.exponents.iter().map(|alpha| f.on_monomial(alpha, self.scale * h)));
                (scratch, 1.0 / h)
            }
        }
    }

    fn fill<const D: usize>(&self, out: &mut [f64]) -> Result<(), SphError> {
        let n = self.rows.map_or(self.pattern.nrows(), <[usize]>::len);
        // Output row k's values start at `start[k]`.
        let mut start = Vec::with_capacity(n + 1);
        start.push(0);
        let mut total = 0;
        let mut widest = 0;
        for k in 0..n {
            let len = self.pattern.span(self.target(k)).len();
            widest = widest.max(len);
            total += len;
            start.push(total);
        }
        debug_assert_eq!(total, out.len());
        let small = moments::small_solver(D, self.basis.degree).filter(|_| self.fast);
        // One value slice per block of rows; each row depends on its inputs alone, so the
        // result does not depend on the thread count, and the first error is the lowest row's.
        let bounds: Vec<usize> = (0..n).step_by(BLOCK).chain([n]).map(|k| start[k]).collect();
        let errors: Vec<SphError> = split_rows_mut(out, &bounds, 1)
            .into_par_iter()
            .enumerate()
            .map_init(
                || Scratch::new(widest, D),
                |s, (b, block)| {
                    let first = b * BLOCK;
                    for k in first..(first + BLOCK).min(n) {
                        self.interrupt.check(WHAT)?;
                        let row = &mut block[start[k] - bounds[b]..start[k + 1] - bounds[b]];
                        self.row::<D>(k, small, s, row)?;
                    }
                    Ok(())
                },
            )
            .filter_map(Result::err)
            .collect();
        // the rows an interrupt skipped may hide a lower row's error: Interrupted comes first
        self.interrupt.check(WHAT)?;
        match first_error(errors.into_iter()) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// The scaled offsets `y` of a row's neighbours and their distances (times `unit`) in `w`,
    /// folded to minimum images when `WRAP`.
    #[inline(always)]
    fn offsets<const D: usize, const WRAP: bool>(
        &self,
        xi: &[f64],
        cols: &[usize],
        unit: f64,
        inv_scale: f64,
        y: &mut [f64],
        w: &mut [f64],
    ) {
        let fold = |a: usize, d: f64| if WRAP { self.sources.image(a, d) } else { d };
        for ((&j, ye), we) in cols.iter().zip(y.chunks_exact_mut(D)).zip(w.iter_mut()) {
            let xj = self.sources.point(j);
            let mut r2 = 0.0;
            for a in 0..D {
                let d = fold(a, xj[a] - xi[a]);
                r2 += d * d;
                ye[a] = d * inv_scale;
            }
            // sqrt(fl(d^2)) = |d| exactly in binary floating point: 1D needs no square root
            *we = unit * if D == 1 { fold(0, xj[0] - xi[0]).abs() } else { r2.sqrt() };
        }
    }

    fn row<const D: usize>(
        &self,
        k: usize,
        small: Option<moments::SmallSolve>,
        s: &mut Scratch,
        out: &mut [f64],
    ) -> Result<(), SphError> {
        let i = self.target(k);
        let cols = self.pattern.row(i);
        let n = cols.len();
        let m = self.basis.len();
        let insufficient = |message: String| SphError::InsufficientNeighbours { particle: i, message };
        if n < m {
            return Err(insufficient(format!(
                "has {n} neighbours, but reproducing degree {} in {D}D needs at least {m}: increase h or lower the degree",
                self.basis.degree
            )));
        }
        let xi = self.targets.point(i);
        let (rhs, unit) = self.rhs(k, &mut s.rhs);
        let (y, w) = (&mut s.y[..n * D], &mut s.w[..n]);
        let inv_scale = unit / self.scale;
        // the open space's loop has no minimum-image folds (they cost it 5-12%)
        if self.sources.is_open() {
            self.offsets::<D, false>(xi, cols, unit, inv_scale, y, w);
        } else {
            self.offsets::<D, true>(xi, cols, unit, inv_scale, y, w);
        }
        self.kernel.values_in_place(w);
        for (we, &j) in w.iter_mut().zip(cols) {
            *we = (self.sources.volume(j) * *we).max(0.0);
        }
        let solved = small.is_some_and(|solve| solve(y, w, rhs, out, &mut s.fast));
        if !solved && !qr_row::<D>(&self.basis, y, w, rhs, self.options.rank_tolerance, &mut s.qr, out) {
            return Err(insufficient(format!(
                "its {n} neighbours do not determine a degree-{} correction in {D}D (moment matrix rank deficient: too \
                 few distinct neighbours, or h far larger than their spread): change h or lower the degree",
                self.basis.degree
            )));
        }
        if out.iter().any(|v| !v.is_finite()) {
            return Err(insufficient("the correction produced non-finite weights: increase h".into()));
        }
        Ok(())
    }
}

/// Per-thread work space, sized once for the widest row.
struct Scratch {
    y: Vec<f64>,
    w: Vec<f64>,
    /// The fast paths' own (the Chebyshev values of a row's neighbours).
    fast: Vec<f64>,
    /// A row's right-hand side when computed per row.
    rhs: Vec<f64>,
    qr: QrScratch,
}

impl Scratch {
    fn new(rows: usize, dim: usize) -> Scratch {
        Scratch {
            y: vec![0.0; rows * dim],
            w: vec![0.0; rows],
            fast: Vec::new(),
            rhs: Vec::new(),
            qr: QrScratch::default(),
        }
    }
}

/// The QR path's buffers, grown on first use (most rows of degree <= 3 never need them).
#[derive(Default)]
struct QrScratch {
    sqrt_w: Vec<f64>,
    b: Vec<f64>,
    p: Vec<f64>,
    powers: Vec<f64>,
    c: Vec<f64>,
}

/// The general path: Householder QR of B = diag(sqrt w) P, then R^T R c = rhs. False when B
/// is rank deficient.
fn qr_row<const D: usize>(
    basis: &Basis,
    y: &[f64],
    w: &[f64],
    rhs: &[f64],
    rank_tolerance: f64,
    s: &mut QrScratch,
    out: &mut [f64],
) -> bool {
    let n = w.len();
    let m = basis.len();
    s.sqrt_w.resize(n.max(s.sqrt_w.len()), 0.0);
    s.b.resize((n * m).max(s.b.len()), 0.0);
    s.p.resize((n * m).max(s.p.len()), 0.0);
    s.powers.resize(D * (basis.degree + 1), 0.0);
    s.c.resize(m, 0.0);
    for (sq, &we) in s.sqrt_w.iter_mut().zip(w) {
        *sq = we.sqrt();
    }
    // P (row-major n x m, kept for the weights) and B (column-major, for QR)
    let b = &mut s.b[..n * m];
    for e in 0..n {
        let p = &mut s.p[e * m..(e + 1) * m];
        basis.eval(&y[e * D..(e + 1) * D], &mut s.powers, p);
        for k in 0..m {
            b[k * n + e] = s.sqrt_w[e] * p[k];
        }
    }
    if !qr::factorise(b, n, m, rank_tolerance) {
        return false;
    }
    s.c.copy_from_slice(rhs);
    qr::solve_normal(b, n, m, &mut s.c);
    for (e, o) in out.iter_mut().enumerate() {
        let poly: f64 = s.p[e * m..(e + 1) * m].iter().zip(&s.c).map(|(p, c)| p * c).sum();
        *o = w[e] * poly;
    }
    true
}
