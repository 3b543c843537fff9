//! Polynomial-reproducing (consistent) operator weights.
//!
//! For target x_i with neighbours x_j, y_j = (x_j - x_i) / H (H the support radius), find
//! weights of the form w_j = V_j W_ij sum_l c_l P_l(y_j) (P_l the monomials of degree <= p)
//! such that
//!
//! ```text
//! sum_j w_j P_k(y_j) = L[P_k](0)      for every monomial P_k,
//! ```
//!
//! with L the requested linear functional (e.g. a Laplacian). These are the minimum-norm
//! weights in the metric 1/(V_j W_ij): generalised moving least squares, the common core of
//! the finite particle method, MSPH and RKPM corrections. The operator is then exact for all
//! polynomials of degree <= p on any particle layout, boundary rows included, so the
//! Laplacian is of order p - 1. The moment system M c = L\[P\] with M = B^T B, B_jk =
//! sqrt(V_j W_ij) P_k(y_j), is solved for degree <= 3 by LDL^T of M in fixed-size arrays
//! (`moments.rs`), in 1D for degrees 4 to 12 by Cholesky in a Chebyshev basis (`chebyshev.rs`);
//! other degrees, and rows whose pivots cancel, by Householder QR of B,
//! whose rank test needs no squared condition number.

use rayon::prelude::*;

use super::assembly::{Assembly, PerDimension};
use super::monomials::Basis;
use super::{first_error, moments, qr, WHAT};
use crate::error::SphError;
use crate::interrupt::{Interrupt, NEVER};
use crate::kernels::RadialEvaluator;
use crate::particles::Particles;
use crate::sparse::{split_rows_mut, Pattern};

/// The highest polynomial degree the correction reproduces.
pub const MAX_DEGREE: usize = 12;

/// The number of monomials of degree <= `degree` in `dim` variables: the size of each row's
/// moment system.
pub fn basis_size(dim: usize, degree: usize) -> usize {
    Basis::size(dim, degree.min(MAX_DEGREE))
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

impl From<Functional> for RowFunctionals<'_> {
    fn from(f: Functional) -> Self {
        RowFunctionals::Same(f)
    }
}

impl<'a> From<&'a [Functional]> for RowFunctionals<'a> {
    fn from(fs: &'a [Functional]) -> Self {
        RowFunctionals::PerRow(fs)
    }
}

/// What [`Assembly::reproducing`] and [`Assembly::reproducing_rows`] take besides the
/// functionals.
#[derive(Clone, Copy, Debug)]
pub struct ReproducingOptions<'i> {
    /// Highest polynomial degree reproduced exactly (3 for a second-order Laplacian).
    pub degree: usize,
    /// Relative size below which a pivot of the moment QR counts as zero.
    pub rank_tolerance: f64,
    /// Checked before every row: once raised, the assembly ends with `Interrupted`.
    pub interrupt: &'i Interrupt,
}

impl Default for ReproducingOptions<'_> {
    fn default() -> Self {
        ReproducingOptions { degree: 3, rank_tolerance: 1e-12, interrupt: &NEVER }
    }
}

/// The values of the rows `rows` (all when `None`) of the assembly's pattern, written in order
/// into `out`, with the fast paths of `moments` and `chebyshev` where they apply (`fast`; QR
/// for every row without, for comparisons).
pub(super) fn fill(
    assembly: &Assembly<'_>,
    rows: Option<&[usize]>,
    functionals: RowFunctionals<'_>,
    options: &ReproducingOptions<'_>,
    fast: bool,
    out: &mut [f64],
) -> Result<(), SphError> {
    let (targets, sources, pattern, kernel, h) =
        (assembly.targets(), assembly.sources(), &**assembly.pattern(), assembly.kernel(), assembly.h());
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
    debug_assert!(rows.is_none_or(|rows| rows.iter().all(|&r| r < pattern.nrows())), "rows checked by select_rows");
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
    let interrupt = options.interrupt;
    let rows = Rows { targets, sources, pattern, rows, kernel: evaluator, scale, basis, rhs, options, fast, interrupt };
    assembly.dispatch(Fill { rows: &rows, out })
}

/// [`Rows::fill`] in the assembly's dimension.
struct Fill<'r> {
    rows: &'r Rows<'r>,
    out: &'r mut [f64],
}

impl PerDimension for Fill<'_> {
    type Output = Result<(), SphError>;

    fn run<const D: usize>(self) -> Self::Output {
        self.rows.fill::<D>(self.out)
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
    options: &'a ReproducingOptions<'a>,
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
    qr: qr::Qr,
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
    if !s.qr.factorise(b, n, m, rank_tolerance) {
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

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use std::sync::Arc;

    use super::*;
    use crate::kernels::{Kernel, KernelName, KernelSpec};
    use crate::operators::pairwise::PairwiseForm;
    use crate::operators::AssemblyOptions;

    /// A jittered lattice in the unit box (walls included), with the neighbour CSR by brute force.
    fn layout(dim: usize, side: usize, jitter: f64, radius: f64, seed: u64) -> (Vec<f64>, Vec<usize>, Vec<usize>) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let dx = 1.0 / (side - 1) as f64;
        let n = side.pow(dim as u32);
        let points: Vec<f64> = (0..n * dim)
            .map(|k| {
                let lattice = ((k / dim) / side.pow((k % dim) as u32) % side) as f64 * dx;
                (lattice + jitter * dx * rng.random_range(-0.5..0.5)).clamp(0.0, 1.0)
            })
            .collect();
        let (mut indptr, mut indices) = (vec![0], Vec::new());
        for i in 0..n {
            let xi = &points[i * dim..(i + 1) * dim];
            indices.extend((0..n).filter(|&j| {
                let r2: f64 = (0..dim).map(|a| (points[j * dim + a] - xi[a]).powi(2)).sum();
                r2 <= radius * radius
            }));
            indptr.push(indices.len());
        }
        (points, indptr, indices)
    }

    /// Particles with volumes and their neighbour pattern from a [`layout`].
    fn on_layout<'a>(
        points: &'a [f64],
        volumes: &'a [f64],
        dim: usize,
        indptr: &[usize],
        indices: &[usize],
    ) -> (Particles<'a>, Arc<Pattern>) {
        let p = Particles::new(points, dim).unwrap().with_volumes(volumes).unwrap();
        let pattern = Pattern::try_new(p.len(), indptr.to_vec(), indices.to_vec()).unwrap();
        (p, Arc::new(pattern))
    }

    /// The rows of `functional` at every target, by the fast paths and by QR alone.
    fn both_paths(assembly: &Assembly<'_>, functional: Functional, degree: usize) -> (Vec<f64>, Vec<f64>) {
        let options = ReproducingOptions { degree, ..Default::default() };
        let nnz = assembly.pattern().nnz();
        let (mut fast, mut qr) = (vec![0.0; nnz], vec![0.0; nnz]);
        fill(assembly, None, functional.into(), &options, true, &mut fast).unwrap();
        fill(assembly, None, functional.into(), &options, false, &mut qr).unwrap();
        (fast, qr)
    }

    #[test]
    fn fast_path_equals_qr_on_random_layouts() {
        let mut worst: f64 = 0.0;
        for (dim, side) in [(1, 60), (2, 11), (3, 6)] {
            for degree in 1..=3 {
                for (seed, name) in
                    [KernelName::WendlandC4, KernelName::CubicBSpline, KernelName::Gaussian].into_iter().enumerate()
                {
                    let kernel = Kernel::new(&KernelSpec::new(name), dim).unwrap();
                    let dx = 1.0 / (side - 1) as f64;
                    let h = (1.2 + 0.4 * degree as f64) * dx * 2.0 / kernel.support();
                    let (points, indptr, indices) = layout(dim, side, 0.8, kernel.support() * h, seed as u64);
                    let n = points.len() / dim;
                    let mut rng = rand::rngs::StdRng::seed_from_u64(99 + seed as u64);
                    let volumes: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..1.5) * dx.powi(dim as i32)).collect();
                    // degree 1 cannot carry second derivatives: its functional has none
                    let second = if degree >= 2 { [1.0, -0.5, 2.0] } else { [0.0; 3] };
                    let functional = Functional { second, first: [0.3, 1.0, -2.0], value: 0.7 };
                    let (p, pattern) = on_layout(&points, &volumes, dim, &indptr, &indices);
                    let assembly = Assembly::new(&p, &p, &pattern, &kernel, h).unwrap();
                    let (fast, qr) = both_paths(&assembly, functional, degree);
                    // the fast path was taken: its rounding differs from QR's in most rows
                    let differ = fast.iter().zip(&qr).filter(|(a, b)| a != b).count();
                    assert!(
                        differ > indices.len() / 2,
                        "{dim}D degree {degree} {name:?}: {differ} of {}",
                        indices.len()
                    );
                    for i in 0..n {
                        let span = indptr[i]..indptr[i + 1];
                        let size = qr[span.clone()].iter().fold(0.0f64, |a, v| a.max(v.abs()));
                        let diff = span.map(|e| (fast[e] - qr[e]).abs()).fold(0.0, f64::max);
                        worst = worst.max(diff / size);
                        assert!(diff <= 1e-12 * size, "{dim}D degree {degree} {name:?} row {i}: {diff:e} of {size:e}");
                    }
                }
            }
        }
        eprintln!("fast path against QR: worst relative difference {worst:e}");
    }

    /// The largest error of the reproduction conditions of row i, sum_j w_j y_j^k = L[y^k](0)
    /// in units of the row's weights: how exactly the weights do what they are for.
    fn reproduction_error(
        points: &[f64],
        row: &[usize],
        weights: &[f64],
        i: usize,
        functional: &Functional,
        degree: usize,
    ) -> f64 {
        let scale: f64 = weights.iter().zip(row).map(|(w, &j)| (w * (points[j] - points[i])).abs()).sum::<f64>()
            + weights.iter().map(|w| w.abs()).sum::<f64>();
        (0..=degree)
            .map(|k| {
                let got: f64 = weights.iter().zip(row).map(|(w, &j)| w * (points[j] - points[i]).powi(k as i32)).sum();
                let want = match k {
                    0 => functional.value,
                    1 => functional.first[0],
                    2 => 2.0 * functional.second[0],
                    _ => 0.0,
                };
                (got - want).abs() / scale
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn chebyshev_path_equals_qr_in_1d_at_high_degrees() {
        let (mut worst, mut worst_reproduction) = (0.0f64, 0.0f64);
        for degree in 4..=9 {
            for (seed, jitter) in [(1u64, 0.0), (2, 0.6)] {
                let side = 80;
                let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 1).unwrap();
                let dx = 1.0 / (side - 1) as f64;
                let h = 0.65 * (degree + 1) as f64 * dx; // the sweep's reach, 1.25 (degree + 1) dx
                let (points, indptr, indices) = layout(1, side, jitter, kernel.support() * h, seed);
                let volumes = vec![dx; side];
                let functional = Functional { second: [1.0, 0.0, 0.0], first: [0.4, 0.0, 0.0], value: -0.3 };
                let (p, pattern) = on_layout(&points, &volumes, 1, &indptr, &indices);
                let assembly = Assembly::new(&p, &p, &pattern, &kernel, h).unwrap();
                let (fast, qr) = both_paths(&assembly, functional, degree);
                let differ = (0..side).filter(|&i| (indptr[i]..indptr[i + 1]).any(|e| fast[e] != qr[e])).count();
                assert!(differ > side / 2, "degree {degree}: the fast path was taken in {differ} of {side} rows");
                for i in 0..side {
                    let span = indptr[i]..indptr[i + 1];
                    let size = qr[span.clone()].iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    let diff = span.clone().map(|e| (fast[e] - qr[e]).abs()).fold(0.0, f64::max);
                    worst = worst.max(diff / size);
                    // both solve for the same weights: they agree to the rounding of the
                    // monomial QR path, which squares its basis' condition number
                    assert!(diff <= 1e-8 * size, "degree {degree} row {i}: {diff:e} of {size:e}");
                    // and the fast path's weights (refined once on their own residual) reproduce
                    // the polynomials at least as exactly as QR's
                    let row = &indices[span.clone()];
                    let e_fast = reproduction_error(&points, row, &fast[span.clone()], i, &functional, degree);
                    let e_qr = reproduction_error(&points, row, &qr[span], i, &functional, degree);
                    worst_reproduction = worst_reproduction.max(e_fast);
                    assert!(e_fast <= e_qr.max(1e-15), "degree {degree} row {i}: {e_fast:e} against QR's {e_qr:e}");
                }
            }
        }
        eprintln!("Chebyshev path against QR: worst relative difference {worst:e}, worst reproduction error {worst_reproduction:e}");
    }

    /// The largest error of the reproduction conditions of a row in `dim` dimensions:
    /// sum_j w_j P(x_j - x_i) - L[P](0) over every monomial P of degree <= `degree`, in units
    /// of sum_j |w_j P(x_j - x_i)|.
    fn reproduction_error_nd(
        points: &[f64],
        dim: usize,
        row: &[usize],
        weights: &[f64],
        i: usize,
        functional: &Functional,
        degree: usize,
    ) -> f64 {
        let basis = Basis::new(dim, degree);
        let mut powers = vec![0.0; dim * (degree + 1)];
        let mut p = vec![0.0; basis.len()];
        let (mut got, mut scale) = (vec![0.0; basis.len()], vec![0.0; basis.len()]);
        for (w, &j) in weights.iter().zip(row) {
            let d: Vec<f64> = (0..dim).map(|a| points[j * dim + a] - points[i * dim + a]).collect();
            basis.eval(&d, &mut powers, &mut p);
            for k in 0..basis.len() {
                got[k] += w * p[k];
                scale[k] += (w * p[k]).abs();
            }
        }
        basis
            .exponents
            .iter()
            .enumerate()
            .map(|(k, alpha)| (got[k] - functional.on_monomial(alpha, 1.0)).abs() / scale[k])
            .fold(0.0, f64::max)
    }

    #[test]
    fn graded_path_equals_qr_in_2d_and_3d_at_high_degrees() {
        let (mut worst, mut worst_reproduction) = (0.0f64, 0.0f64);
        // h at the degree's reach in the pipeline, 1.25 (degree + 1) / 2 dx, and wider
        for (dim, side, degree, h_dx) in [
            (2, 22, 4, 2.5),
            (2, 22, 5, 2.5),
            (2, 26, 7, 3.5),
            (2, 26, 7, 5.0),
            (3, 16, 4, 2.5),
            (3, 16, 5, 2.5),
            (3, 18, 6, 3.0),
        ] {
            for (seed, jitter) in [(1u64, 0.0), (2, 0.3)] {
                let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), dim).unwrap();
                let dx = 1.0 / (side - 1) as f64;
                let h = h_dx * dx;
                let reach = kernel.support() * h;
                let (points, indptr, indices) = layout(dim, side, jitter, reach, seed);
                let n = points.len() / dim;
                let volumes = vec![dx.powi(dim as i32); n];
                // rows a full support from the walls: a wall row may need a wider h than the pattern's
                let inner: Vec<usize> =
                    (0..n).filter(|&i| (0..dim).all(|a| (reach..1.0 - reach).contains(&points[i * dim + a]))).collect();
                assert!(inner.len() >= 8, "{dim}D side {side}: {} inner rows", inner.len());
                let functional = Functional { second: [1.0, -0.5, 2.0], first: [0.3, 1.0, -2.0], value: 0.7 };
                let (p, pattern) = on_layout(&points, &volumes, dim, &indptr, &indices);
                let assembly = Assembly::new(&p, &p, &pattern, &kernel, h).unwrap();
                let options = ReproducingOptions { degree, ..Default::default() };
                let nnz: usize = inner.iter().map(|&i| indptr[i + 1] - indptr[i]).sum();
                let (mut fast, mut qr) = (vec![0.0; nnz], vec![0.0; nnz]);
                fill(&assembly, Some(&inner), functional.into(), &options, true, &mut fast).unwrap();
                fill(&assembly, Some(&inner), functional.into(), &options, false, &mut qr).unwrap();
                let mut start = 0;
                let mut differ = 0;
                for &i in &inner {
                    let span = start..start + indptr[i + 1] - indptr[i];
                    start = span.end;
                    differ += usize::from(fast[span.clone()] != qr[span.clone()]);
                    let size = qr[span.clone()].iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    let diff = span.clone().map(|e| (fast[e] - qr[e]).abs()).fold(0.0, f64::max);
                    worst = worst.max(diff / size);
                    // both solve for the same weights: they agree to the rounding of the QR
                    // path, which squares its basis' condition number
                    let at = format!("{dim}D degree {degree} h {h_dx} dx jitter {jitter} row {i}");
                    assert!(diff <= 1e-10 * size, "{at}: {diff:e} of {size:e}");
                    // and the graded path's weights reproduce the polynomials to the rounding
                    // of the check's own sums, n eps of their absolute terms
                    let row = &indices[indptr[i]..indptr[i + 1]];
                    let e_fast = reproduction_error_nd(&points, dim, row, &fast[span], i, &functional, degree);
                    worst_reproduction = worst_reproduction.max(e_fast);
                    let bound = row.len() as f64 * f64::EPSILON;
                    assert!(e_fast <= bound, "{at}: reproduction error {e_fast:e} above {bound:e}");
                }
                assert!(
                    differ > inner.len() / 2,
                    "{dim}D degree {degree}: the fast path was taken in {differ} of {} rows",
                    inner.len()
                );
            }
        }
        eprintln!("graded path against QR: worst relative difference {worst:e}, worst reproduction error {worst_reproduction:e}");
    }

    #[test]
    fn a_cancelling_pivot_falls_back_to_qr() {
        // 1D cubic from three distinct offsets and a near-duplicate: the cubic's pivot cancels
        // to about 8 delta^2 of its diagonal (too few digits for LDL^T) while QR's R_33 / R_00,
        // about delta / 2, is far above its rank tolerance
        let delta = 1e-4;
        let points = [0.0, -0.5, 0.5, 0.5 + delta];
        let volumes = [1.0; 4];
        let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 1).unwrap();
        let h = 0.5; // support 1: every point is a neighbour of particle 0
        let (indptr, indices) = ([0, 4], [0, 1, 2, 3]);
        let lap = Functional::laplacian(1, 1.0, 0.0);
        let p = Particles::new(&points, 1).unwrap().with_volumes(&volumes).unwrap();
        let targets = Particles::new(&points[..1], 1).unwrap();
        let pattern = Arc::new(Pattern::try_new(4, indptr.to_vec(), indices.to_vec()).unwrap());
        let y: Vec<f64> = points.iter().map(|x| x / kernel.support() / h).collect();
        let w: Vec<f64> = points.iter().map(|&x| kernel.eval(x.abs(), h, 0)).collect();
        let mut scratch = vec![0.0; 4];
        let rhs: Vec<f64> = [0.0, 0.0, 2.0, 0.0].to_vec();
        assert!(
            !moments::small_solver(1, 3).unwrap()(&y, &w, &rhs, &mut scratch, &mut Vec::new()),
            "the fast path must decline"
        );
        let assembly = Assembly::new(&targets, &p, &pattern, &kernel, h).unwrap();
        let (auto, qr) = both_paths(&assembly, lap, 3);
        assert_eq!(auto, qr);
        // and the QR weights (about 1/delta in size) still reproduce 1'' = x'' = 0, x^2'' = 2, x^3'' = 0
        let size: f64 = auto.iter().map(|a| a.abs()).sum();
        for (k, want) in [(0, 0.0), (1, 0.0), (2, 2.0), (3, 0.0)] {
            let got: f64 = auto.iter().zip(&points).map(|(a, x)| a * x.powi(k)).sum();
            assert!((got - want).abs() < 1e-10 * size, "moment {k}: {got} (weights {auto:?})");
        }
    }

    #[test]
    fn per_target_h_reproduces_polynomials_and_matches_a_uniform_h() {
        // 2D jittered lattice; the pattern reaches 2.4 dx * support, each row uses its own h in 2..2.4 dx
        let (side, dx) = (12, 1.0 / 11.0);
        let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 2).unwrap();
        let (points, indptr, indices) = layout(2, side, 0.3, 2.4 * dx * kernel.support(), 5);
        let n = side * side;
        let volumes = vec![dx * dx; n];
        let p = Particles::new(&points, 2).unwrap().with_volumes(&volumes).unwrap();
        let pattern = Arc::new(Pattern::try_new(n, indptr, indices).unwrap());
        let lap = Functional::laplacian(2, 1.0, 0.0);
        let options = ReproducingOptions { degree: 3, ..Default::default() };
        let hs: Vec<f64> = (0..n).map(|i| dx * (2.0 + 0.4 * (i % 7) as f64 / 6.0)).collect();
        let on =
            |h: Smoothing<'_>| Assembly::new(&p, &p, &pattern, &kernel, h).and_then(|a| a.reproducing(lap, &options));
        let varying = on(Smoothing::PerTarget(&hs)).unwrap();
        // lap (x^2 y + x^3) = 2 y + 6 x, exact for degree 3
        let u: Vec<f64> = (0..n).map(|i| points[2 * i].powi(2) * points[2 * i + 1] + points[2 * i].powi(3)).collect();
        for i in 0..n {
            let (x, y) = (points[2 * i], points[2 * i + 1]);
            let (cols, vals) = varying.row(i);
            let got: f64 = cols.iter().zip(vals).map(|(&j, v)| v * u[j]).sum();
            assert!((got - (2.0 * y + 6.0 * x)).abs() < 1e-8, "row {i}: {got}");
        }
        let same = vec![2.0 * dx; n];
        let per = on(Smoothing::PerTarget(&same)).unwrap();
        let uniform = on(Smoothing::Uniform(2.0 * dx)).unwrap();
        for (a, b) in per.data().iter().zip(uniform.data()) {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0 / (dx * dx)), "{a} vs {b}");
        }
        let short = vec![dx; 3];
        assert!(on(Smoothing::PerTarget(&short)).is_err());
    }

    #[test]
    fn a_raised_interrupt_ends_every_assembly_and_an_unraised_one_changes_nothing() {
        let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 2).unwrap();
        let (dx, h) = (1.0 / 11.0, 1.6 / 11.0);
        let (points, indptr, indices) = layout(2, 12, 0.3, kernel.support() * h, 3);
        let volumes = vec![dx * dx; 144];
        let (p, pattern) = on_layout(&points, &volumes, 2, &indptr, &indices);
        let assembly = Assembly::new(&p, &p, &pattern, &kernel, h).unwrap();
        let lap = Functional::laplacian(2, 1.0, 0.0);
        let (raised, unraised) = (Interrupt::new(), Interrupt::new());
        raised.raise();
        let interrupted = |e: SphError| matches!(e, SphError::Interrupted { .. });
        let corrected = |i| ReproducingOptions { interrupt: i, ..Default::default() };
        let plain = assembly.reproducing(lap, &ReproducingOptions::default()).unwrap();
        assert!(interrupted(assembly.reproducing(lap, &corrected(&raised)).unwrap_err()));
        assert_eq!(assembly.reproducing(lap, &corrected(&unraised)).unwrap().data(), plain.data());
        // the chosen rows are those rows of the whole operator, on a pattern of their own
        let rows = [3, 50, 7];
        assert!(interrupted(assembly.reproducing_rows(&rows, lap, &corrected(&raised)).unwrap_err()));
        let some = assembly.reproducing_rows(&rows, lap, &corrected(&unraised)).unwrap();
        for (k, &r) in rows.iter().enumerate() {
            assert_eq!(some.row(k), plain.row(r));
        }
        let (on_raised, on_unraised) =
            (AssemblyOptions { interrupt: &raised }, AssemblyOptions { interrupt: &unraised });
        for form in
            [PairwiseForm::Interpolation { shepard: true }, PairwiseForm::Gradient, PairwiseForm::DirectLaplacian]
        {
            assert!(interrupted(assembly.pairwise(form, &on_raised).unwrap_err()));
            let a = assembly.pairwise(form, &on_unraised).unwrap();
            let b = assembly.pairwise(form, &AssemblyOptions::default()).unwrap();
            assert!(a.iter().zip(&b).all(|(a, b)| a.data() == b.data()));
        }
        assert!(interrupted(assembly.bonet_lok_gradient(&on_raised).unwrap_err()));
        let a = assembly.bonet_lok_gradient(&on_unraised).unwrap();
        let b = assembly.bonet_lok_gradient(&AssemblyOptions::default()).unwrap();
        assert!(a.iter().zip(&b).all(|(a, b)| a.data() == b.data()));
    }
}
