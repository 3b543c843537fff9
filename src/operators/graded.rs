//! The moment system of one polynomial-reproducing row in 2D and 3D at degrees 4 to 12,
//! solved by LDL^T: the fast path of [`super::reproducing`] for the high-order operators in
//! the plane and in space.
//!
//! As in [`super::moments`], M_kl = sum_j w_j y_j^(alpha_k + alpha_l) is gathered from the
//! K = C(2p + d, d) moments S_b = sum_j w_j y_j^b, |b| <= 2p: in 3D at degree 5, 286 sums per
//! neighbour where the QR path spends some 2 m^2 = 6,272 flops per neighbour on B. The sizes
//! are known only at run time, so the index tables are built once per dimension and degree and
//! the work space is the caller's. Each sum runs over eight neighbours at a time, one lane
//! each, which the compiler vectorises; the lanes are added in a fixed order, so the result is
//! the same on any CPU and thread count.
//!
//! Accuracy is that of the QR path, which also solves through R^T R = M (see
//! [`super::moments`]). The monomials in offsets scaled by the support keep every pivot
//! d_k / M_kk near 1e-2 on interior rows at these degrees, lattice or jittered. A row whose
//! pivot falls below [`MIN_PIVOT`] of its diagonal goes to QR, which decides; the solution is
//! refined once on its own residual.

use std::sync::OnceLock;

use super::moments::{SmallSolve, MIN_PIVOT};
use super::monomials::Basis;
use super::reproducing::MAX_DEGREE;
use crate::simd;

/// The lowest degree of this path (below it the fixed-size tables of `moments` serve).
const LOWEST: usize = 4;

/// Neighbours summed at once, one lane each.
const LANES: usize = 8;

type Lanes = [f64; LANES];

/// The fast path for `dim` (2 or 3) and `degree`, if there is one (4 to [`MAX_DEGREE`]).
pub(crate) fn solver(dim: usize, degree: usize) -> Option<SmallSolve> {
    if !(LOWEST..=MAX_DEGREE).contains(&degree) {
        return None;
    }
    match dim {
        2 => Some(solve::<2>),
        3 => Some(solve::<3>),
        _ => None,
    }
}

/// The index tables of one dimension and degree.
struct Tables {
    /// Basis monomials (the first `m` moment exponents: both lists are in graded order).
    m: usize,
    /// For each moment exponent after the first: (index of the exponent with one power of
    /// `axis` fewer, axis), so each monomial costs one product.
    parents: Vec<(usize, usize)>,
    /// `pairs[k * m + l]`: the index among the moment exponents of alpha_k + alpha_l.
    pairs: Vec<usize>,
}

impl Tables {
    fn new(dim: usize, degree: usize) -> Tables {
        let basis = Basis::new(dim, degree);
        let moments = Basis::new(dim, 2 * degree);
        let top = 2 * degree + 1;
        // every exponent is below 2p + 1 in each axis: a dense index of the moment exponents
        let key = |e: [usize; 3]| (e[0] * top + e[1]) * top + e[2];
        let mut index = vec![usize::MAX; top * top * top];
        for (i, &e) in moments.exponents.iter().enumerate() {
            index[key(e)] = i;
        }
        let parents = moments
            .exponents
            .iter()
            .map(|&e| match e.iter().position(|&p| p > 0) {
                None => (0, 0),
                Some(axis) => {
                    let mut parent = e;
                    parent[axis] -= 1;
                    (index[key(parent)], axis)
                }
            })
            .collect();
        let m = basis.len();
        let pairs = (0..m * m)
            .map(|kl| {
                let (a, b) = (basis.exponents[kl / m], basis.exponents[kl % m]);
                index[key([a[0] + b[0], a[1] + b[1], a[2] + b[2]])]
            })
            .collect();
        Tables { m, parents, pairs }
    }

    /// The moment exponents' count K.
    fn moments(&self) -> usize {
        self.parents.len()
    }
}

/// The tables of `D` dimensions for a basis of `m` monomials, if some degree in this path's
/// range has that many.
fn tables<const D: usize>(m: usize) -> Option<&'static Tables> {
    static BUILT: [[OnceLock<Tables>; MAX_DEGREE + 1]; 2] = [const { [const { OnceLock::new() }; MAX_DEGREE + 1] }; 2];
    let degree = (LOWEST..=MAX_DEGREE).find(|&p| Basis::size(D, p) == m)?;
    Some(BUILT[D - 2][degree].get_or_init(|| Tables::new(D, degree)))
}

/// [`LANES`] neighbours' scaled offsets, one lane each (zero past the row's end).
#[inline(always)]
fn offsets<const D: usize>(y: &[f64], start: usize, count: usize) -> [Lanes; D] {
    let mut out = [[0.0; LANES]; D];
    for l in 0..count {
        for (a, axis) in out.iter_mut().enumerate() {
            axis[l] = y[(start + l) * D + a];
        }
    }
    out
}

#[inline(always)]
fn times(a: Lanes, b: Lanes) -> Lanes {
    std::array::from_fn(|l| a[l] * b[l])
}

#[inline(always)]
fn plus(a: Lanes, b: Lanes) -> Lanes {
    std::array::from_fn(|l| a[l] + b[l])
}

/// The K moments S_b = sum_j w_j y_j^b into `s`, with `sums` and `q` (K lanes each) as scratch.
#[inline(always)]
fn gather<const D: usize>(t: &Tables, y: &[f64], w: &[f64], s: &mut [f64], sums: &mut [Lanes], q: &mut [Lanes]) {
    sums.fill([0.0; LANES]);
    let n = w.len();
    for start in (0..n).step_by(LANES) {
        let count = LANES.min(n - start);
        let ya = offsets::<D>(y, start, count);
        let mut first = [0.0; LANES];
        first[..count].copy_from_slice(&w[start..start + count]);
        q[0] = first;
        sums[0] = plus(sums[0], first);
        for (i, &(parent, axis)) in t.parents.iter().enumerate().skip(1) {
            let v = times(q[parent], ya[axis]);
            q[i] = v;
            sums[i] = plus(sums[i], v);
        }
    }
    for (out, lanes) in s.iter_mut().zip(&*sums) {
        *out = total(*lanes);
    }
}

/// The sum of the lanes, in a fixed tree order.
#[inline(always)]
fn total(mut v: Lanes) -> f64 {
    let mut width = LANES;
    while width > 1 {
        width /= 2;
        for l in 0..width {
            v[l] += v[l + width];
        }
    }
    v[0]
}

/// sum_l a_l b_l in interleaved partial sums (so it vectorises), added in a fixed order.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (a4, a_rest) = a.as_chunks::<LANES>();
    let (b4, b_rest) = b[..a.len()].as_chunks::<LANES>();
    let mut acc = [0.0; LANES];
    for (x, z) in a4.iter().zip(b4) {
        acc = plus(acc, times(*x, *z));
    }
    let tail: f64 = a_rest.iter().zip(b_rest).map(|(x, z)| x * z).sum();
    total(acc) + tail
}

/// LDL^T of the symmetric `m x m` row-major `a` in place (L in the strict lower triangle, its
/// unit diagonal implied; D in `d`), with `scaled` as scratch. False when a pivot is below
/// [`MIN_PIVOT`] of its diagonal entry.
#[inline(always)]
fn factorise(a: &mut [f64], m: usize, d: &mut [f64], scaled: &mut [f64]) -> bool {
    for k in 0..m {
        let (row_k, below) = a[k * m..].split_at_mut(m);
        for ((s, l), dl) in scaled[..k].iter_mut().zip(&row_k[..k]).zip(&d[..k]) {
            *s = l * dl;
        }
        let diagonal = row_k[k];
        let dk = diagonal - dot(&row_k[..k], &scaled[..k]);
        // a NaN diagonal makes dk NaN too
        if dk.is_nan() || dk <= MIN_PIVOT * diagonal {
            return false;
        }
        d[k] = dk;
        for row_i in below.chunks_exact_mut(m) {
            row_i[k] = (row_i[k] - dot(&row_i[..k], &scaled[..k])) / dk;
        }
    }
    true
}

/// Solve L D L^T c = c in place with the factors of [`factorise`].
fn substitute(a: &[f64], m: usize, d: &[f64], c: &mut [f64]) {
    for i in 0..m {
        let row = &a[i * m..i * m + i];
        c[i] -= dot(row, &c[..i]);
    }
    for (ci, di) in c.iter_mut().zip(d) {
        *ci /= di;
    }
    for i in (0..m).rev() {
        let mut v = c[i];
        for l in i + 1..m {
            v -= a[l * m + i] * c[l];
        }
        c[i] = v;
    }
}

fn solve<const D: usize>(y: &[f64], w: &[f64], rhs: &[f64], out: &mut [f64], scratch: &mut Vec<f64>) -> bool {
    let Some(t) = tables::<D>(rhs.len()) else {
        return false;
    };
    let (m, k) = (t.m, t.moments());
    // moments (K), M (m^2), D, scaled row, c, residual (m each), sums and monomials (K lanes each)
    let need = k + m * m + 4 * m + 2 * k * LANES;
    if scratch.len() < need {
        scratch.resize(need, 0.0);
    }
    let (s, rest) = scratch.split_at_mut(k);
    let (a, rest) = rest.split_at_mut(m * m);
    let (d, rest) = rest.split_at_mut(m);
    let (scaled, rest) = rest.split_at_mut(m);
    let (c, rest) = rest.split_at_mut(m);
    let (residual, rest) = rest.split_at_mut(m);
    let (sums, q) = bytemuck::cast_slice_mut::<f64, Lanes>(&mut rest[..2 * k * LANES]).split_at_mut(k);
    simd::with_best(|| gather::<D>(t, y, w, s, sums, q));
    for (e, &p) in a.iter_mut().zip(&t.pairs) {
        *e = s[p];
    }
    if !simd::with_best(|| factorise(a, m, d, scaled)) {
        return false;
    }
    c.copy_from_slice(rhs);
    substitute(a, m, d, c);
    // one refinement on the residual of the moment system as gathered
    for (i, r) in residual.iter_mut().enumerate() {
        let mc: f64 = t.pairs[i * m..(i + 1) * m].iter().zip(&*c).map(|(&p, cl)| s[p] * cl).sum();
        *r = rhs[i] - mc;
    }
    substitute(a, m, d, residual);
    for (ci, ri) in c.iter_mut().zip(&*residual) {
        *ci += ri;
    }
    simd::with_best(|| weights::<D>(t, c, y, w, &mut q[..m], out));
    true
}

/// out_j = w_j sum_k c_k P_k(y_j), [`LANES`] neighbours at a time.
#[inline(always)]
fn weights<const D: usize>(t: &Tables, c: &[f64], y: &[f64], w: &[f64], q: &mut [Lanes], out: &mut [f64]) {
    let n = w.len();
    for start in (0..n).step_by(LANES) {
        let count = LANES.min(n - start);
        let ya = offsets::<D>(y, start, count);
        q[0] = [1.0; LANES];
        let mut acc = [c[0]; LANES];
        for (i, &(parent, axis)) in t.parents[..t.m].iter().enumerate().skip(1) {
            let v = times(q[parent], ya[axis]);
            q[i] = v;
            acc = plus(acc, times([c[i]; LANES], v));
        }
        for l in 0..count {
            out[start + l] = w[start + l] * acc[l];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_index_the_products_of_the_basis() {
        for (dim, degree) in [(2, 4), (2, 7), (3, 5), (3, 12)] {
            let t = Tables::new(dim, degree);
            let basis = Basis::new(dim, degree);
            let moments = Basis::new(dim, 2 * degree);
            assert_eq!(t.m, basis.len());
            assert_eq!(t.moments(), moments.len());
            assert_eq!(basis.exponents[..], moments.exponents[..t.m], "{dim}D: the basis is the moments' prefix");
            for (i, &(parent, axis)) in t.parents.iter().enumerate().skip(1) {
                let mut e = moments.exponents[parent];
                e[axis] += 1;
                assert_eq!(e, moments.exponents[i]);
                assert!(parent < i);
            }
            for k in 0..t.m {
                for l in 0..t.m {
                    let (a, b, s) = (basis.exponents[k], basis.exponents[l], moments.exponents[t.pairs[k * t.m + l]]);
                    assert_eq!(s, [a[0] + b[0], a[1] + b[1], a[2] + b[2]]);
                }
            }
        }
        assert!(solver(2, 3).is_none() && solver(1, 5).is_none() && solver(3, MAX_DEGREE + 1).is_none());
        assert!((LOWEST..=MAX_DEGREE).all(|p| solver(2, p).is_some() && solver(3, p).is_some()));
    }

    #[test]
    fn a_collinear_row_is_handed_back() {
        // 2D points on the x axis: every y-monomial's pivot is zero
        let n = 40;
        let y: Vec<f64> = (0..n).flat_map(|j| [j as f64 / n as f64 - 0.5, 0.0]).collect();
        let w = vec![1.0; n];
        let m = Basis::new(2, 4).len();
        let mut out = vec![0.0; n];
        assert!(!solver(2, 4).unwrap()(&y, &w, &vec![0.0; m], &mut out, &mut Vec::new()));
    }
}
