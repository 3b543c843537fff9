//! Wendland kernels (Wendland 1995; Dehnen & Aly 2012), support 2 in q, t = q/2:
//! psi(t) = (1-t)^a P(t) on [0, 1], the positive definite C^2k functions for the dimension.
//!
//! | kernel | 1D (psi_{2,k}) | 2D, 3D (psi_{3,k}) |
//! | --- | --- | --- |
//! | C2 | (1-t)^3 (1+3t) | (1-t)^4 (1+4t) |
//! | C4 | (1-t)^5 (1+5t+8t^2) | (1-t)^6 (1+6t+35/3 t^2) |
//! | C6 | (1-t)^7 (1+7t+19t^2+21t^3) | (1-t)^8 (1+8t+25t^2+32t^3) |
//!
//! Derivatives by Leibniz: D^k[(1-t)^a P] = sum_j C(k,j) (-1)^j a!/(a-j)! (1-t)^(a-j) P^(k-j),
//! which stays accurate near t = 1, where an expanded polynomial would cancel.

use std::f64::consts::PI;

use super::Profile;

/// Support radius in units of h.
const SUPPORT: f64 = 2.0;

#[derive(Clone, Debug)]
pub struct Wendland {
    power: i32,
    /// `leibniz[k][j]` = C(k, j) (-1)^j a!/(a-j)! / 2^k: the factor of (1-t)^(a-j) P^(k-j)(t).
    leibniz: [[f64; 4]; 4],
    /// `poly[m]`: coefficients of P^(m), lowest degree first, padded with zeros.
    poly: [[f64; 4]; 4],
    sigma: f64,
}

impl Wendland {
    /// The C^(2k) Wendland function for `dim` (k = 1, 2, 3).
    pub fn new(k: usize, dim: usize) -> Wendland {
        let d = dim - 1;
        // (power, P, sigma) with sigma the unit-mass constant for the profile in q (support 2):
        // sigma = 1 / (2^d * mass of psi(t) on the unit ball); the masses are exact Beta integrals,
        // e.g. 1D C2: 2 * (1/4 + 3/20) = 4/5, so sigma = 5/4 / 2 = 5/8 (PySPH WendlandQuinticC2_1D).
        let (power, p, sigma) = match (k, dim) {
            (1, 1) => (3, [1.0, 3.0, 0.0, 0.0], 5.0 / 8.0),
            (2, 1) => (5, [1.0, 5.0, 8.0, 0.0], 3.0 / 4.0),
            (3, 1) => (7, [1.0, 7.0, 19.0, 21.0], 55.0 / 64.0),
            (1, _) => (4, [1.0, 4.0, 0.0, 0.0], [0.0, 7.0 / (4.0 * PI), 21.0 / (16.0 * PI)][d]),
            (2, _) => (6, [1.0, 6.0, 35.0 / 3.0, 0.0], [0.0, 9.0 / (4.0 * PI), 495.0 / (256.0 * PI)][d]),
            _ => (8, [1.0, 8.0, 25.0, 32.0], [0.0, 39.0 / (14.0 * PI), 1365.0 / (512.0 * PI)][d]),
        };
        let mut poly = [[0.0; 4]; 4];
        poly[0] = p;
        for m in 1..4 {
            for i in 0..3 {
                poly[m][i] = (i + 1) as f64 * poly[m - 1][i + 1];
            }
        }
        let mut leibniz = [[0.0; 4]; 4];
        for (order, row) in leibniz.iter_mut().enumerate() {
            let mut binom = 1.0;
            let mut falling = 1.0;
            for (j, entry) in row.iter_mut().enumerate().take(order + 1) {
                *entry = binom * falling * SUPPORT.powi(-(order as i32));
                binom = binom * (order - j) as f64 / (j + 1) as f64;
                falling *= -(power - j as i32) as f64;
            }
        }
        Wendland { power, leibniz, poly, sigma }
    }

    pub fn sigma(&self) -> f64 {
        self.sigma
    }
}

/// s^n for 0 <= n <= 8 by squaring: a chain of three products at most, not n.
#[inline(always)]
fn small_power(s: f64, n: i32) -> f64 {
    let s2 = s * s;
    let s4 = s2 * s2;
    match n {
        0 => 1.0,
        1 => s,
        2 => s2,
        3 => s2 * s,
        4 => s4,
        5 => s4 * s,
        6 => s4 * s2,
        7 => s4 * s2 * s,
        _ => s4 * s4,
    }
}

#[inline(always)]
fn horner(c: &[f64; 4], t: f64) -> f64 {
    ((c[3] * t + c[2]) * t + c[1]) * t + c[0]
}

impl Profile for Wendland {
    fn support(&self) -> f64 {
        SUPPORT
    }
    #[inline(always)]
    fn derivative(&self, q: f64, order: usize) -> f64 {
        let t = q * (1.0 / SUPPORT);
        let s = (1.0 - t).max(0.0);
        // s^(a - order), then one more factor of s per Leibniz term
        let mut s_pow = small_power(s, self.power - order as i32);
        let mut sum = 0.0;
        for j in (0..=order).rev() {
            sum += self.leibniz[order][j] * s_pow * horner(&self.poly[order - j], t);
            s_pow *= s;
        }
        sum
    }
}
