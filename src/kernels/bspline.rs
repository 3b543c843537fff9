//! Spline kernels written as sums of truncated powers, f(q) = sum_i c_i (a_i - q)_+^N.
//!
//! - cubic B-spline (M4), support 2: f = [(2-q)^3_+ - 4 (1-q)^3_+] / 6, which is
//!   2/3 - q^2 + q^3/2 on [0, 1) and (2-q)^3/6 on [1, 2). C^2, continuous at the edge.
//! - quintic spline (M6), support 3: f = (3-q)^5_+ - 6 (2-q)^5_+ + 15 (1-q)^5_+. C^4.
//!
//! One formula gives every derivative: d^k/dq^k (a - q)^N = (-1)^k N!/(N-k)! (a - q)^(N-k).
//! The degree is a const parameter so the powers compile to a few multiplications.

use super::Profile;

#[derive(Clone, Debug)]
pub struct TruncatedPowers<const K: usize, const N: i32> {
    /// Breakpoints a_i, the largest first (it is the support radius).
    knots: [f64; K],
    coefficients: [f64; K],
}

pub type CubicBSpline = TruncatedPowers<2, 3>;
pub type QuinticSpline = TruncatedPowers<3, 5>;

impl CubicBSpline {
    pub fn cubic() -> CubicBSpline {
        TruncatedPowers { knots: [2.0, 1.0], coefficients: [1.0 / 6.0, -4.0 / 6.0] }
    }
}

impl QuinticSpline {
    pub fn quintic() -> QuinticSpline {
        TruncatedPowers { knots: [3.0, 2.0, 1.0], coefficients: [1.0, -6.0, 15.0] }
    }
}

impl<const K: usize, const N: i32> Profile for TruncatedPowers<K, N> {
    fn support(&self) -> f64 {
        self.knots[0]
    }
    #[inline(always)]
    fn derivative(&self, q: f64, order: usize) -> f64 {
        let k = order as i32;
        // (-1)^k N!/(N-k)!, folded to a constant once `order` is known
        let falling: f64 = (0..k).map(|i| -(N - i) as f64).product();
        let mut sum = 0.0;
        for (&a, &c) in self.knots.iter().zip(&self.coefficients) {
            // (a - q)_+^(N-k); the zeroth power needs the indicator itself
            let x = (a - q).max(0.0);
            sum += c * if N == k { (q < a) as u8 as f64 } else { x.powi(N - k) };
        }
        falling * sum
    }
}
