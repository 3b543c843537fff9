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

    /// Mass of pi^(-d/2) exp(-|x|^2) on the ball |x| <= t (the full-space mass is 1), to
    /// rounding for every t: the closed forms of 2D and 3D cancel for small t (3D at t = 1e-8
    /// lost all its digits), so 2D uses expm1 and 3D its Taylor series below t = 1.
    pub fn truncated_mass(t: f64, dim: usize) -> f64 {
        match dim {
            1 => libm::erf(t),
            2 => -libm::expm1(-t * t),
            _ if t < 1.0 => {
                // (4 / sqrt(pi)) sum_k (-1)^k t^(2k+3) / (k! (2k+3)); terms fall like 1/k!
                let (t2, mut power, mut sum) = (t * t, t * t * t, 0.0);
                for k in 0..30 {
                    let term = power / (2 * k + 3) as f64;
                    sum += if k % 2 == 0 { term } else { -term };
                    power *= t2 / (k + 1) as f64;
                }
                4.0 / PI.sqrt() * sum
            }
            _ => libm::erf(t) - 2.0 * t * (-t * t).exp() / PI.sqrt(),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncated_mass_is_accurate_for_small_truncations() {
        // leading terms of the 3D series: (4 / (3 sqrt pi)) t^3 (1 - 3 t^2 / 5)
        for t in [1e-8f64, 1e-5, 1e-3] {
            let lead = 4.0 / (3.0 * PI.sqrt()) * t.powi(3) * (1.0 - 0.6 * t * t);
            assert!((Gaussian::truncated_mass(t, 3) / lead - 1.0).abs() < 1e-12, "t = {t}");
            assert!((Gaussian::truncated_mass(t, 2) / (t * t * (1.0 - 0.5 * t * t)) - 1.0).abs() < 1e-12);
        }
        // the series meets the closed form where they hand over
        let t = 1.0 - 1e-12;
        let closed = libm::erf(t) - 2.0 * t * (-t * t).exp() / PI.sqrt();
        assert!((Gaussian::truncated_mass(t, 3) - closed).abs() < 1e-15);
    }
}
