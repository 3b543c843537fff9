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
//! sqrt(V_j W_ij) P_k(y_j), is solved by Householder QR of B, which squares no condition number.

use rayon::prelude::*;

use super::monomials::Basis;
use super::{check_assembly, first_error, qr, Neighbourhood, Particles};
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
    check_assembly(targets, sources, neighbours, kernel, h, false)?;
    let dim = targets.dim;
    if options.degree > 12 {
        return Err(SphError::invalid("degree", format!("must be <= 12, got {}", options.degree)));
    }
    if out.len() != neighbours.indices.len() {
        return Err(SphError::invalid("out", "must hold one value per neighbour pair"));
    }
    let basis = Basis::new(dim, options.degree);
    let m = basis.len();
    let scale = kernel.support() * h;
    let rhs: Vec<f64> = basis.exponents.iter().map(|alpha| functional.on_monomial(alpha, scale)).collect();
    let w = kernel.evaluator(h, 0);
    let widest = (0..targets.len()).map(|i| neighbours.row(i).len()).max().unwrap_or(0);

    let errors: Vec<SphError> = split_rows_mut(out, neighbours.indptr, 1)
        .into_par_iter()
        .enumerate()
        .map_init(
            || Scratch::new(widest, m, dim, options.degree),
            |s, (i, row)| row_weights(i, targets, sources, neighbours.row(i), &w, scale, &basis, &rhs, options, s, row),
        )
        .filter_map(Result::err)
        .collect();
    match first_error(errors.into_iter()) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Per-thread work space, sized once for the widest row.
struct Scratch {
    b: Vec<f64>,
    sqrt_w: Vec<f64>,
    y: Vec<f64>,
    powers: Vec<f64>,
    p: Vec<f64>,
    c: Vec<f64>,
}

impl Scratch {
    fn new(rows: usize, m: usize, dim: usize, degree: usize) -> Scratch {
        Scratch {
            b: vec![0.0; rows * m],
            sqrt_w: vec![0.0; rows],
            y: vec![0.0; rows * dim],
            powers: vec![0.0; dim * (degree + 1)],
            p: vec![0.0; rows * m],
            c: vec![0.0; m],
        }
    }
}

fn row_weights(
    i: usize,
    targets: &Particles,
    sources: &Particles,
    cols: &[usize],
    w: &RadialEvaluator,
    scale: f64,
    basis: &Basis,
    rhs: &[f64],
    options: &ReproducingOptions,
    s: &mut Scratch,
    out: &mut [f64],
) -> Result<(), SphError> {
    let n = cols.len();
    let m = basis.len();
    let dim = targets.dim;
    let insufficient = |message: String| SphError::InsufficientNeighbours { particle: i, message };
    if n < m {
        return Err(insufficient(format!(
            "has {n} neighbours, but reproducing degree {} in {dim}D needs at least {m}: increase h or lower the degree",
            basis.degree
        )));
    }
    let xi = targets.point(i);
    for (e, &j) in cols.iter().enumerate() {
        let xj = sources.point(j);
        let y = &mut s.y[e * dim..(e + 1) * dim];
        let mut r2 = 0.0;
        for a in 0..dim {
            let d = xj[a] - xi[a];
            r2 += d * d;
            y[a] = d / scale;
        }
        s.sqrt_w[e] = (sources.volumes[j] * w.at(r2.sqrt())).max(0.0).sqrt();
    }
    // P (row-major n x m, kept for the weights) and B = diag(sqrt w) P (column-major, for QR)
    let b = &mut s.b[..n * m];
    for e in 0..n {
        let p = &mut s.p[e * m..(e + 1) * m];
        basis.eval(&s.y[e * dim..(e + 1) * dim], &mut s.powers, p);
        for k in 0..m {
            b[k * n + e] = s.sqrt_w[e] * p[k];
        }
    }
    if !qr::factorise(b, n, m, options.rank_tolerance) {
        return Err(insufficient(format!(
            "its {n} neighbours do not determine a degree-{} correction in {dim}D (moment matrix rank deficient: too \
             few distinct neighbours, or h far larger than their spread): change h or lower the degree",
            basis.degree
        )));
    }
    s.c.copy_from_slice(rhs);
    qr::solve_normal(b, n, m, &mut s.c);
    for (e, o) in out.iter_mut().enumerate() {
        let poly: f64 = s.p[e * m..(e + 1) * m].iter().zip(&s.c).map(|(p, c)| p * c).sum();
        *o = s.sqrt_w[e] * s.sqrt_w[e] * poly;
    }
    if out.iter().any(|v| !v.is_finite()) {
        return Err(insufficient("the correction produced non-finite weights: increase h".into()));
    }
    Ok(())
}
