//! The 1D moment system of one polynomial-reproducing row for degrees 4 to 12, in the
//! Chebyshev basis, solved by Cholesky in fixed-size arrays: the fast path of
//! [`super::reproducing`] for the high-order 1D operators.
//!
//! The weights do not depend on the basis of the polynomial space (they are the minimum-norm
//! solution of the reproduction conditions), so any basis may carry the computation. The
//! monomials' moment matrix is far too ill-conditioned at these degrees; the Chebyshev
//! polynomials T_k(z), with z the offsets mapped onto [-1, 1] from the row's own span (so a
//! one-sided row at a wall is as well served as an interior one), are nearly orthogonal under
//! the kernel's weights, and their products are sums, T_k T_l = (T_(k+l) + T_|k-l|) / 2, so the
//! moment matrix M_kl = sum_j w_j T_k(z_j) T_l(z_j) comes from the 2p + 1 moments
//! mu_m = sum_j w_j T_m(z_j): 2p + 1 sums per neighbour instead of the QR path's O(p^2).
//!
//! Rows where a Cholesky pivot falls below [`MIN_PIVOT`] of its diagonal go back to the QR
//! path, which decides.

// Small dense factorisations read clearest with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::moments::SmallSolve;

/// Smallest accepted Cholesky pivot relative to its diagonal entry: below it the pivot keeps
/// fewer than about 8 of its digits, and the row goes to QR.
pub(crate) const MIN_PIVOT: f64 = 1e-8;

/// Most basis functions (degree 12).
const MAX: usize = 13;

/// The fast path for 1D and `degree`, if there is one (4 to 12).
pub(crate) fn solver(degree: usize) -> Option<SmallSolve> {
    Some(match degree {
        4 => solve::<5>,
        5 => solve::<6>,
        6 => solve::<7>,
        7 => solve::<8>,
        8 => solve::<9>,
        9 => solve::<10>,
        10 => solve::<11>,
        11 => solve::<12>,
        12 => solve::<13>,
        _ => return None,
    })
}

/// `coefficients::<M>()[k][i]`: the coefficient of z^i in T_k, for k, i < M (exact integers).
#[cfg(test)]
const fn coefficients<const M: usize>() -> [[f64; M]; M] {
    let mut c = [[0.0; M]; M];
    c[0][0] = 1.0;
    if M > 1 {
        c[1][1] = 1.0;
    }
    let mut k = 2;
    while k < M {
        // T_k = 2 y T_(k-1) - T_(k-2)
        let mut i = 0;
        while i < M {
            let shifted = if i > 0 { 2.0 * c[k - 1][i - 1] } else { 0.0 };
            c[k][i] = shifted - c[k - 2][i];
            i += 1;
        }
        k += 1;
    }
    c
}

/// T_0(z) .. T_(len-1)(z) into `out`.
#[cfg(test)]
fn chebyshev(z: f64, out: &mut [f64]) {
    out[0] = 1.0;
    if out.len() > 1 {
        out[1] = z;
    }
    for k in 2..out.len() {
        out[k] = 2.0 * z * out[k - 1] - out[k - 2];
    }
}

/// T_k(z), T_k'(z) and T_k''(z) for k < M.
fn chebyshev_derivatives<const M: usize>(z: f64) -> [[f64; M]; 3] {
    let mut t = [[0.0; M]; 3];
    t[0][0] = 1.0;
    if M > 1 {
        (t[0][1], t[1][1]) = (z, 1.0);
    }
    for k in 2..M {
        // T_k = 2 z T_(k-1) - T_(k-2), differentiated once and twice
        t[0][k] = 2.0 * z * t[0][k - 1] - t[0][k - 2];
        t[1][k] = 2.0 * t[0][k - 1] + 2.0 * z * t[1][k - 1] - t[1][k - 2];
        t[2][k] = 4.0 * t[1][k - 1] + 2.0 * z * t[2][k - 1] - t[2][k - 2];
    }
    t
}

/// `x` with `G G^T x = b` (`b` in `x` on entry; `G` lower triangular, its diagonal held
/// inverted: divisions are slow, and each factor serves two solves).
#[inline(always)]
fn cholesky_solve<const M: usize>(g: &[[f64; M]; M], x: &mut [f64; M]) {
    for k in 0..M {
        let s: f64 = (0..k).map(|i| g[k][i] * x[i]).sum();
        x[k] = (x[k] - s) * g[k][k];
    }
    for k in (0..M).rev() {
        let s: f64 = (k + 1..M).map(|i| g[i][k] * x[i]).sum();
        x[k] = (x[k] - s) * g[k][k];
    }
}

/// One row with `M` basis functions (degree M - 1), the [`SmallSolve`] contract: `y` the
/// scaled offsets, `rhs` holds L[y^i](0) for the monomials (in 1D only the first three can be
/// non-zero: L's value, first and twice its second-derivative coefficient); `scratch` keeps
/// each neighbour's T_0..T_(M-1). (Neighbour by neighbour measured faster than column by
/// column of the T_m: rows are short, about 20 neighbours.)
fn solve<const M: usize>(y: &[f64], w: &[f64], rhs: &[f64], out: &mut [f64], scratch: &mut Vec<f64>) -> bool {
    // z = s (y - centre) maps the row's span onto [-1, 1]
    let (lo, hi) = y.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if hi <= lo {
        return false;
    }
    let (centre, s) = (0.5 * (lo + hi), 2.0 / (hi - lo));
    if scratch.len() < y.len() * M {
        scratch.resize(y.len() * M, 0.0);
    }
    let values = &mut scratch[..y.len() * M];
    // moments mu_m, m = 0..2M-2, keeping each neighbour's first M values. The recurrence is a
    // chain of dependent multiply-subtracts: LANES neighbours at a time keep as many chains in
    // flight (one neighbour at a time waits on each step's latency).
    const LANES: usize = 4;
    let mut mu = [0.0; 2 * MAX - 1];
    for ((ys, ws), vs) in y.chunks(LANES).zip(w.chunks(LANES)).zip(values.chunks_mut(LANES * M)) {
        let (mut z, mut wl) = ([0.0; LANES], [0.0; LANES]);
        for l in 0..ys.len() {
            (z[l], wl[l]) = (s * (ys[l] - centre), ws[l]);
        }
        let (mut prev, mut last) = ([1.0; LANES], z);
        mu[0] += wl.iter().sum::<f64>();
        mu[1] += (0..LANES).map(|l| wl[l] * z[l]).sum::<f64>();
        let keep = |m: usize, t: &[f64; LANES], vs: &mut [f64]| {
            if m < M {
                for l in 0..vs.len() / M {
                    vs[l * M + m] = t[l];
                }
            }
        };
        keep(0, &prev, vs);
        keep(1, &last, vs);
        for (m, mu_m) in mu.iter_mut().enumerate().take(2 * M - 1).skip(2) {
            let next: [f64; LANES] = std::array::from_fn(|l| 2.0 * z[l] * last[l] - prev[l]);
            *mu_m += (0..LANES).map(|l| wl[l] * next[l]).sum::<f64>();
            keep(m, &next, vs);
            (prev, last) = (last, next);
        }
    }
    // M_kl = (mu_(k+l) + mu_|k-l|) / 2; Cholesky M = G G^T in place (lower triangle; the
    // diagonal holds 1 / G_kk)
    let mut g = [[0.0; M]; M];
    for k in 0..M {
        for l in 0..=k {
            g[k][l] = 0.5 * (mu[k + l] + mu[k - l]);
        }
    }
    for k in 0..M {
        let diag = g[k][k];
        let mut d = diag;
        for i in 0..k {
            d -= g[k][i] * g[k][i];
        }
        if d.is_nan() || d <= MIN_PIVOT * diag {
            return false;
        }
        let inv = 1.0 / d.sqrt();
        g[k][k] = inv;
        for l in k + 1..M {
            let mut s = g[l][k];
            for i in 0..k {
                s -= g[l][i] * g[k][i];
            }
            g[l][k] = s * inv;
        }
    }
    // the right-hand side in this basis: L[T_k(s (y - centre))] at y = 0
    let d = chebyshev_derivatives::<M>(-s * centre);
    let (value, first, second) = (rhs[0], rhs[1], 0.5 * rhs[2]);
    let mut a = [0.0; M];
    for k in 0..M {
        a[k] = value * d[0][k] + first * s * d[1][k] + second * s * s * d[2][k];
    }
    let mut r = a;
    cholesky_solve::<M>(&g, &mut a);
    for ((o, &wj), tj) in out.iter_mut().zip(w).zip(values.chunks_exact(M)) {
        *o = wj * dot::<M>(tj, &a);
    }
    // One step of refinement on what the weights are for: the residual of the reproduction
    // conditions, L[T_k] - sum_j out_j T_k(z_j), computed from the weights themselves (the
    // moments' rounding does not enter it), is solved for a correction of the weights. The
    // refined weights reproduce the polynomials to about 1e-16 of their size, where QR's
    // reach 1e-14 (the test `chebyshev_path_equals_qr_in_1d_at_high_degrees` measures both).
    for (&o, tj) in out.iter().zip(values.chunks_exact(M)) {
        for (rk, &tk) in r.iter_mut().zip(tj) {
            *rk -= o * tk;
        }
    }
    cholesky_solve::<M>(&g, &mut r);
    for ((o, &wj), tj) in out.iter_mut().zip(w).zip(values.chunks_exact(M)) {
        *o += wj * dot::<M>(tj, &r);
    }
    true
}

#[inline(always)]
fn dot<const M: usize>(t: &[f64], c: &[f64; M]) -> f64 {
    t[..M].iter().zip(c).map(|(a, b)| a * b).sum()
}

#[cfg(test)]
mod tests {
    #[test]
    fn coefficients_are_the_chebyshev_polynomials() {
        let c = super::coefficients::<5>();
        assert_eq!(c[2], [-1.0, 0.0, 2.0, 0.0, 0.0]);
        assert_eq!(c[3], [0.0, -3.0, 0.0, 4.0, 0.0]);
        assert_eq!(c[4], [1.0, 0.0, -8.0, 0.0, 8.0]);
        let mut t = [0.0; 5];
        super::chebyshev(0.3, &mut t);
        let d = super::chebyshev_derivatives::<5>(0.3);
        for k in 0..5 {
            let at = |z: f64, order: i32| -> f64 {
                (order as usize..5)
                    .map(|i| {
                        let falling: f64 = (0..order).map(|m| (i as i32 - m) as f64).product();
                        c[k][i] * falling * z.powi(i as i32 - order)
                    })
                    .sum()
            };
            assert!((at(0.3, 0) - t[k]).abs() < 1e-15, "T_{k}");
            for order in 0..3 {
                assert!((at(0.3, order) - d[order as usize][k]).abs() < 1e-13, "T_{k} derivative {order}");
            }
        }
    }
}
