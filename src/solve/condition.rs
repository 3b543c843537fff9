//! Hager's 1-norm estimate of `||A^-1||_1`, refined by Higham (1988), as in LAPACK's
//! `xLACN2`: a few solves with `A` and `A^T` on a factorisation instead of forming `A^-1`.
//!
//! Every value it returns is `||A^-1 v||_1 / ||v||_1` for some vector `v`, so it is a lower bound
//! on `||A^-1||_1` (up to rounding in the solves). In practice it is exact or within a factor of
//! about 3 (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., section 15.3).
//! The 1-norm condition number is then `kappa_1(A) ~ ||A||_1 * estimate`.
//!
//! Cost: at most 5 pairs of solves plus one extra solve, O(nnz(L + U)) each.

/// Something that applies `A^-1` and `A^-T` in place, e.g. a factorisation of `A`.
pub trait InverseOperator {
    /// The order of `A`.
    fn dim(&self) -> usize;
    /// `x <- A^-1 x`.
    fn solve_in_place(&self, x: &mut [f64]);
    /// `x <- A^-T x`.
    fn solve_transpose_in_place(&self, x: &mut [f64]);
}

/// Maximum number of Hager iterations (LAPACK's ITMAX).
pub const MAX_ITERATIONS: usize = 5;

fn norm_1(x: &[f64]) -> f64 {
    x.iter().map(|v| v.abs()).sum()
}

fn sign(v: f64) -> f64 {
    if v >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

fn argmax_abs(z: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in z.iter().enumerate() {
        if v.abs() > z[best].abs() {
            best = i;
        }
    }
    best
}

/// Estimates `||A^-1||_1`. Returns `f64::INFINITY` when a solve produces inf or NaN (a zero
/// pivot), so callers can treat a non-finite estimate as "singular".
pub fn estimate_inverse_norm_1(op: &impl InverseOperator) -> f64 {
    let n = op.dim();
    if n == 0 {
        return 0.0;
    }
    let mut x = vec![1.0 / n as f64; n];
    op.solve_in_place(&mut x);
    let mut est = norm_1(&x);
    if !est.is_finite() {
        return f64::INFINITY;
    }
    if n == 1 {
        return est;
    }
    let mut xi: Vec<f64> = x.iter().map(|&v| sign(v)).collect();
    let mut z = xi.clone();
    op.solve_transpose_in_place(&mut z);
    let mut j = argmax_abs(&z);
    for _ in 1..MAX_ITERATIONS {
        x.iter_mut().for_each(|v| *v = 0.0);
        x[j] = 1.0;
        op.solve_in_place(&mut x);
        let est_old = est;
        let est_new = norm_1(&x);
        if !est_new.is_finite() {
            return f64::INFINITY;
        }
        est = est.max(est_new);
        let same_signs = x.iter().zip(&xi).all(|(&v, &s)| sign(v) == s);
        if same_signs || est_new <= est_old {
            break;
        }
        xi.iter_mut().zip(&x).for_each(|(s, &v)| *s = sign(v));
        z.copy_from_slice(&xi);
        op.solve_transpose_in_place(&mut z);
        let j_last = j;
        j = argmax_abs(&z);
        if z[j_last].abs() == z[j].abs() {
            break;
        }
    }
    // Higham's extra test vector guards against the counterexamples to Hager's method.
    let denom = (n - 1) as f64;
    for (i, v) in x.iter_mut().enumerate() {
        let magnitude = 1.0 + i as f64 / denom;
        *v = if i % 2 == 0 { magnitude } else { -magnitude };
    }
    op.solve_in_place(&mut x);
    let alt = 2.0 * norm_1(&x) / (3.0 * n as f64);
    if !alt.is_finite() {
        return f64::INFINITY;
    }
    est.max(alt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::DenseSolveCore;
    use faer::Mat;

    struct DenseInverse {
        inv: Mat<f64>,
    }

    impl InverseOperator for DenseInverse {
        fn dim(&self) -> usize {
            self.inv.nrows()
        }
        fn solve_in_place(&self, x: &mut [f64]) {
            let y: Vec<f64> = (0..x.len()).map(|i| (0..x.len()).map(|j| self.inv[(i, j)] * x[j]).sum()).collect();
            x.copy_from_slice(&y);
        }
        fn solve_transpose_in_place(&self, x: &mut [f64]) {
            let y: Vec<f64> = (0..x.len()).map(|i| (0..x.len()).map(|j| self.inv[(j, i)] * x[j]).sum()).collect();
            x.copy_from_slice(&y);
        }
    }

    fn exact_norm_1(m: &Mat<f64>) -> f64 {
        (0..m.ncols()).map(|j| (0..m.nrows()).map(|i| m[(i, j)].abs()).sum::<f64>()).fold(0.0, f64::max)
    }

    #[test]
    fn estimate_is_a_tight_lower_bound_on_random_matrices() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for n in [1usize, 2, 3, 5, 10, 30] {
            for _ in 0..20 {
                let a = Mat::<f64>::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
                let inv = a.partial_piv_lu().inverse();
                let exact = exact_norm_1(&inv);
                let est = estimate_inverse_norm_1(&DenseInverse { inv });
                assert!(est <= exact * (1.0 + 1e-10), "n={n}: est {est} > exact {exact}");
                assert!(est >= exact / 10.0, "n={n}: est {est} << exact {exact}");
            }
        }
    }

    #[test]
    fn diagonal_is_exact() {
        let inv = Mat::<f64>::from_fn(4, 4, |i, j| if i == j { 1.0 / (i + 1) as f64 } else { 0.0 });
        assert_eq!(estimate_inverse_norm_1(&DenseInverse { inv }), 1.0);
    }
}
