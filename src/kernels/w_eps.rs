//! The paper's W_eps: f(q) = 1/(1 + q^2) for q <= 1, zero beyond (q = r/eps; eps plays h).
//!
//! Infinitely differentiable on the open support only: at q = 1 the value jumps from 1/2 to 0
//! and f' from -1/2 to 0 at the edge of its support, so it is not even continuous on R^d.

use super::Profile;

#[derive(Clone, Copy, Debug)]
pub struct WEps;

impl Profile for WEps {
    fn support(&self) -> f64 {
        1.0
    }
    fn derivative(&self, q: f64, order: usize) -> f64 {
        let q2 = q * q;
        let u = 1.0 / (1.0 + q2);
        match order {
            0 => u,
            1 => -2.0 * q * u * u,
            2 => (6.0 * q2 - 2.0) * u * u * u,
            _ => 24.0 * q * (1.0 - q2) * (u * u) * (u * u),
        }
    }
}
