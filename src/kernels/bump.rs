//! The bump: f(q) = exp(-1 / (1 - t^2)), t = q/2, zero for q >= 2.
//!
//! Infinitely differentiable on all of R^d with compact support: every derivative tends to 0 at
//! the edge, the property the paper claims for W_eps. With g = -1/u, u = 1 - t^2:
//! f' = g' f, f'' = (g'' + g'^2) f, f''' = (g''' + 3 g' g'' + g'^3) f (derivatives in t).
//! Its mass has no closed form; it is computed once by tanh-sinh quadrature, which converges
//! double-exponentially for this integrand (all derivatives vanish at t = 1).

use std::f64::consts::PI;
use std::sync::OnceLock;

use super::Profile;

const SUPPORT: f64 = 2.0;

#[derive(Clone, Copy, Debug, Default)]
pub struct Bump;

impl Bump {
    pub fn new() -> Bump {
        Bump
    }

    /// Mass of f(|x|) (h = 1) over R^dim, to full double precision.
    pub fn mass(dim: usize) -> f64 {
        static MASSES: OnceLock<[f64; 3]> = OnceLock::new();
        MASSES.get_or_init(|| {
            // |S^(d-1)| * SUPPORT^d * integral_0^1 t^(d-1) exp(-1/(1-t^2)) dt
            let sphere = [2.0, 2.0 * PI, 4.0 * PI];
            [1, 2, 3].map(|d| sphere[d - 1] * SUPPORT.powi(d as i32) * radial_moment(d as i32 - 1))
        })[dim - 1]
    }
}

/// integral_0^1 t^m exp(-1/(1-t^2)) dt by tanh-sinh: t = 1 - 1/(1 + e^(pi sinh s)).
fn radial_moment(m: i32) -> f64 {
    let step = 1.0 / 64.0;
    let mut sum = 0.0;
    for k in -320..=320 {
        let s = k as f64 * step;
        let e = (PI * s.sinh()).exp();
        let one_minus_t = 1.0 / (1.0 + e);
        let t = e / (1.0 + e);
        let u = one_minus_t * (1.0 + t);
        if u <= 0.0 || !e.is_finite() {
            continue;
        }
        // dt/ds = pi cosh(s) t (1 - t)
        let dt = PI * s.cosh() * t * one_minus_t;
        sum += t.powi(m) * (-1.0 / u).exp() * dt;
    }
    sum * step
}

impl Profile for Bump {
    fn support(&self) -> f64 {
        SUPPORT
    }
    fn derivative(&self, q: f64, order: usize) -> f64 {
        self.derivatives(q)[order]
    }
    fn derivatives(&self, q: f64) -> [f64; 4] {
        let t = q / SUPPORT;
        let u = (1.0 - t) * (1.0 + t);
        if u <= 0.0 {
            return [0.0; 4];
        }
        let v = 1.0 / u;
        let f = (-v).exp();
        if f == 0.0 {
            return [0.0; 4];
        }
        let g1 = -2.0 * t * v * v;
        let g2 = -2.0 * v * v - 8.0 * t * t * v * v * v;
        let g3 = -24.0 * t * v * v * v - 48.0 * t * t * t * v * v * v * v;
        let c = 1.0 / SUPPORT;
        [f, g1 * f * c, (g2 + g1 * g1) * f * c * c, (g3 + 3.0 * g1 * g2 + g1 * g1 * g1) * f * c * c * c]
    }
}
