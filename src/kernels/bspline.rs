//! Spline kernels written as sums of truncated powers, f(q) = sum_i c_i (a_i - q)_+^n.
//!
//! - cubic B-spline (M4), support 2: f = [(2-q)^3_+ - 4 (1-q)^3_+] / 6, which is
//!   2/3 - q^2 + q^3/2 on [0, 1) and (2-q)^3/6 on [1, 2). C^2, continuous at the edge.
//! - quintic spline (M6), support 3: f = (3-q)^5_+ - 6 (2-q)^5_+ + 15 (1-q)^5_+. C^4.
//!
//! One formula gives every derivative: d^k/dq^k (a - q)^n = (-1)^k n!/(n-k)! (a - q)^(n-k).

use super::Profile;

#[derive(Clone, Debug)]
pub struct TruncatedPowers {
    /// Breakpoints a_i, the largest first (it is the support radius).
    knots: &'static [f64],
    coefficients: &'static [f64],
    degree: i32,
}

impl TruncatedPowers {
    pub fn cubic() -> TruncatedPowers {
        TruncatedPowers { knots: &[2.0, 1.0], coefficients: &[1.0 / 6.0, -4.0 / 6.0], degree: 3 }
    }
    pub fn quintic() -> TruncatedPowers {
        TruncatedPowers { knots: &[3.0, 2.0, 1.0], coefficients: &[1.0, -6.0, 15.0], degree: 5 }
    }
    /// The breakpoints inside the support (where some derivative may jump), in increasing order.
    pub fn breakpoints(&self) -> Vec<f64> {
        self.knots.iter().rev().copied().collect()
    }
}

impl Profile for TruncatedPowers {
    fn support(&self) -> f64 {
        self.knots[0]
    }
    fn derivative(&self, q: f64, order: usize) -> f64 {
        let n = self.degree;
        let k = order as i32;
        // (-1)^k n!/(n-k)!
        let falling: f64 = (0..k).map(|i| -(n - i) as f64).product();
        let mut sum = 0.0;
        for (&a, &c) in self.knots.iter().zip(self.coefficients) {
            if q < a {
                sum += c * (a - q).powi(n - k);
            }
        }
        falling * sum
    }
}
