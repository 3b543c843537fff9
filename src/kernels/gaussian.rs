//! Gaussian: f(q) = exp(-q^2) for q <= T, zero beyond (cut, as in PySPH, at T = 3 by default).
//!
//! C-infinity inside the cut; at q = T it jumps from exp(-T^2) to 0 (the cut loses
//! 2.2e-5, 1.2e-4, 4.4e-4 of the mass in 1D, 2D, 3D at T = 3; `renormalise` restores it).

use std::f64::consts::PI;

use super::Profile;

#[derive(Clone, Debug)]
pub struct Gaussian {
    truncation: f64,
}

impl Gaussian {
    pub fn new(truncation: f64) -> Gaussian {
        Gaussian { truncation }
    }

    /// Mass of pi^(-d/2) exp(-|x|^2) on the ball |x| <= t (the full-space mass is 1).
    pub fn truncated_mass(t: f64, dim: usize) -> f64 {
        let e = (-t * t).exp();
        match dim {
            1 => libm::erf(t),
            2 => 1.0 - e,
            _ => libm::erf(t) - 2.0 * t * e / PI.sqrt(),
        }
    }
}

impl Profile for Gaussian {
    fn support(&self) -> f64 {
        self.truncation
    }
    fn derivative(&self, q: f64, order: usize) -> f64 {
        let e = (-q * q).exp();
        e * match order {
            0 => 1.0,
            1 => -2.0 * q,
            2 => 4.0 * q * q - 2.0,
            _ => q * (12.0 - 8.0 * q * q),
        }
    }
    fn derivatives(&self, q: f64) -> [f64; 4] {
        let e = (-q * q).exp();
        [e, -2.0 * q * e, (4.0 * q * q - 2.0) * e, q * (12.0 - 8.0 * q * q) * e]
    }
}
