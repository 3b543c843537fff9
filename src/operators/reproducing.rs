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
//! Laplacian is of order p - 1. The moment system M c = L[P] with M = B^T B, B_jk =
//! sqrt(V_j W_ij) P_k(y_j), is solved for degree <= 3 by LDL^T of M in fixed-size arrays
//! ([`super::moments`]); higher degrees, and rows whose pivots cancel, by Householder QR of B,
//! whose rank test needs no squared condition number.

use rayon::prelude::*;

use super::monomials::Basis;
use super::{check_assembly, first_error, moments, qr, Neighbourhood, Particles};
use crate::error::SphError;
use crate::kernels::{Kernel, RadialEvaluator};
use crate::sparse::{split_rows_mut, CsrMatrix};

/// A linear differential functional at a point:
/// sum_a second[a] d^2u/dx_a^2 + sum_a first[a] du/dx_a + value * u.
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

/// Assemble the rows of `functional` at every target (neighbours must include enough
/// sources: at least the number of monomials, in general position).
pub fn assemble(
    targets: &Particles,
    sources: &Particles,
    neighbours: &Neighbourhood,
    kernel: &Kernel,
    h: f64,
    functional: &Functional,
    options: &ReproducingOptions,
) -> Result<CsrMatrix, SphError> {
    let mut matrix = CsrMatrix::with_pattern(sources.len(), neighbours.indptr.to_vec(), neighbours.indices.to_vec());
    fill(targets, sources, neighbours, kernel, h, functional, options, &mut matrix.data)?;
    Ok(matrix)
}

/// The values of [`assemble`]'s matrix, written into `out` in the order of `neighbours.indices`
/// (for callers that keep the pattern themselves, as the Python bindings do).
pub fn fill(
    targets: &Particles,
    sources: &Particles,
    neighbours: &Neighbourhood,
    kernel: &Kernel,
    h: f64,
    functional: &Functional,
    options: &ReproducingOptions,
    out: &mut [f64],
) -> Result<(), SphError> {
    fill_with(targets, sources, neighbours, kernel, h, functional, options, true, out)
}

/// [`fill`], with the LDL^T fast path turned off when `fast` is false (for comparisons).
fn fill_with(
    targets: &Particles,
    sources: &Particles,
    neighbours: &Neighbourhood,
    kernel: &Kernel,
    h: f64,
    functional: &Functional,
    options: &ReproducingOptions,
    fast: bool,
    out: &mut [f64],
) -> Result<(), SphError> {
    check_assembly(targets, sources, neighbours, kernel, h, false)?;
    let dim = targets.dim;
    if options.degree > 12 {
        return Err(SphError::invalid("degree", format!("must be <= 12, got {}", options.degree)));
    }
    if out.len() != neighbours.indices.len() {
        return Err(SphError::invalid("out", "must hold one value per neighbour pair"));
    }
    let basis = Basis::new(dim, options.degree);
    let scale = kernel.support() * h;
    let rhs: Vec<f64> = basis.exponents.iter().map(|alpha| functional.on_monomial(alpha, scale)).collect();
    let rows = Rows { targets, sources, neighbours, kernel: kernel.evaluator(h, 0), scale, basis, rhs, options, fast };
    match dim {
        1 => rows.fill::<1>(out),
        2 => rows.fill::<2>(out),
        _ => rows.fill::<3>(out),
    }
}

/// Rows per parallel task: enough to make scheduling free, few enough to balance two threads.
const BLOCK: usize = 512;

/// Everything the rows share.
struct Rows<'a> {
    targets: &'a Particles<'a>,
    sources: &'a Particles<'a>,
    neighbours: &'a Neighbourhood<'a>,
    kernel: RadialEvaluator<'a>,
    scale: f64,
    basis: Basis,
    rhs: Vec<f64>,
    options: &'a ReproducingOptions,
    fast: bool,
}

impl Rows<'_> {
    fn fill<const D: usize>(&self, out: &mut [f64]) -> Result<(), SphError> {
        let indptr = self.neighbours.indptr;
        let n = self.targets.len();
        let widest = (0..n).map(|i| indptr[i + 1] - indptr[i]).max().unwrap_or(0);
        let small = moments::small_solver(D, self.basis.degree).filter(|_| self.fast);
        // One value slice per block of rows; each row depends on its inputs alone, so the
        // result does not depend on the thread count, and the first error is the lowest row's.
        let bounds: Vec<usize> = (0..n).step_by(BLOCK).chain([n]).map(|i| indptr[i]).collect();
        let errors: Vec<SphError> = split_rows_mut(out, &bounds, 1)
            .into_par_iter()
            .enumerate()
            .map_init(
                || Scratch::new(widest, D),
                |s, (b, block)| {
                    let first = b * BLOCK;
                    for i in first..(first + BLOCK).min(n) {
                        let row = &mut block[indptr[i] - bounds[b]..indptr[i + 1] - bounds[b]];
                        self.row::<D>(i, small, s, row)?;
                    }
                    Ok(())
                },
            )
            .filter_map(Result::err)
            .collect();
        match first_error(errors.into_iter()) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    fn row<const D: usize>(
        &self,
        i: usize,
        small: Option<moments::SmallSolve>,
        s: &mut Scratch,
        out: &mut [f64],
    ) -> Result<(), SphError> {
        let cols = self.neighbours.row(i);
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
        let (y, w) = (&mut s.y[..n * D], &mut s.w[..n]);
        let inv_scale = 1.0 / self.scale;
        for ((&j, ye), we) in cols.iter().zip(y.chunks_exact_mut(D)).zip(w.iter_mut()) {
            let xj = &self.sources.points[j * D..(j + 1) * D];
            let mut r2 = 0.0;
            for a in 0..D {
                let d = xj[a] - xi[a];
                r2 += d * d;
                ye[a] = d * inv_scale;
            }
            // sqrt(fl(d^2)) = |d| exactly in binary floating point: 1D needs no square root
            *we = if D == 1 { (xj[0] - xi[0]).abs() } else { r2.sqrt() };
        }
        self.kernel.values_in_place(w);
        for (we, &j) in w.iter_mut().zip(cols) {
            *we = (self.sources.volumes[j] * *we).max(0.0);
        }
        let solved = small.is_some_and(|solve| solve(y, w, &self.rhs, out));
        if !solved && !qr_row::<D>(&self.basis, y, w, &self.rhs, self.options.rank_tolerance, &mut s.qr, out) {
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
    qr: QrScratch,
}

impl Scratch {
    fn new(rows: usize, dim: usize) -> Scratch {
        Scratch { y: vec![0.0; rows * dim], w: vec![0.0; rows], qr: QrScratch::default() }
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

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::*;
    use crate::kernels::{KernelName, KernelSpec};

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

    fn both_paths(
        points: &[f64],
        volumes: &[f64],
        dim: usize,
        indptr: &[usize],
        indices: &[usize],
        kernel: &Kernel,
        h: f64,
        functional: &Functional,
        degree: usize,
    ) -> (Vec<f64>, Vec<f64>) {
        let p = Particles::new(points, volumes, dim).unwrap();
        let nbr = Neighbourhood::new(indptr, indices, p.len()).unwrap();
        let options = ReproducingOptions { degree, ..Default::default() };
        let mut fast = vec![0.0; indices.len()];
        let mut qr = vec![0.0; indices.len()];
        fill_with(&p, &p, &nbr, kernel, h, functional, &options, true, &mut fast).unwrap();
        fill_with(&p, &p, &nbr, kernel, h, functional, &options, false, &mut qr).unwrap();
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
                    let functional = Functional { second: [1.0, -0.5, 2.0], first: [0.3, 1.0, -2.0], value: 0.7 };
                    let (fast, qr) =
                        both_paths(&points, &volumes, dim, &indptr, &indices, &kernel, h, &functional, degree);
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
        let p = Particles::new(&points, &volumes, 1).unwrap();
        let targets = Particles::points_only(&points[..1], 1).unwrap();
        let nbr = Neighbourhood::new(&indptr, &indices, 4).unwrap();
        let lap = Functional::laplacian(1, 1.0, 0.0);
        let options = ReproducingOptions::default();
        let y: Vec<f64> = points.iter().map(|x| x / kernel.support() / h).collect();
        let w: Vec<f64> = points.iter().map(|&x| kernel.eval(x.abs(), h, 0)).collect();
        let mut scratch = vec![0.0; 4];
        let rhs: Vec<f64> = [0.0, 0.0, 2.0, 0.0].to_vec();
        assert!(!moments::small_solver(1, 3).unwrap()(&y, &w, &rhs, &mut scratch), "the fast path must decline");
        let mut auto = vec![0.0; 4];
        let mut qr = vec![0.0; 4];
        fill_with(&targets, &p, &nbr, &kernel, h, &lap, &options, true, &mut auto).unwrap();
        fill_with(&targets, &p, &nbr, &kernel, h, &lap, &options, false, &mut qr).unwrap();
        assert_eq!(auto, qr);
        // and the QR weights (about 1/delta in size) still reproduce 1'' = x'' = 0, x^2'' = 2, x^3'' = 0
        let size: f64 = auto.iter().map(|a| a.abs()).sum();
        for (k, want) in [(0, 0.0), (1, 0.0), (2, 2.0), (3, 0.0)] {
            let got: f64 = auto.iter().zip(&points).map(|(a, x)| a * x.powi(k)).sum();
            assert!((got - want).abs() < 1e-10 * size, "moment {k}: {got} (weights {auto:?})");
        }
    }
}
