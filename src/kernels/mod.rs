//! SPH kernel functions W(r, h) and their first three radial derivatives.
//!
//! Every kernel is a dimensionless radial profile f(q), q = r/h, times a normalisation:
//!
//! ```text
//! d^k W / dr^k (r, h) = sigma * h^(-p - k) * f^(k)(r / h),     p = dim (or 0, see below)
//! ```
//!
//! so one [`Profile`] per kernel family holds the shape and [`Kernel`] holds the constants for
//! one dimension. `p = dim` for every kernel except `w_eps` with the paper's printed
//! normalisation (`4/pi`, no `h` scaling), kept so the paper can be run as printed.
//!
//! ```
//! use sphkit::kernels::{Kernel, KernelSpec};
//! let k = Kernel::new(&KernelSpec::cubic_bspline(), 1).unwrap();
//! assert!((k.eval(0.0, 1.0, 0) - 2.0 / 3.0).abs() < 1e-15);
//! ```

mod batch;
mod bspline;
mod bump;
mod gaussian;
mod spec;
mod w_eps;
mod wendland;

pub use bspline::{CubicBSpline, QuinticSpline, TruncatedPowers};
pub use bump::Bump;
pub use gaussian::Gaussian;
pub use spec::{KernelName, KernelSpec, WEpsNormalisation, KERNEL_NAMES};
pub use w_eps::WEps;
pub use wendland::Wendland;

use crate::error::SphError;

/// Highest radial derivative every kernel provides analytically.
pub const MAX_ORDER: usize = 3;

/// A dimensionless radial profile f(q) on `0 <= q <= support()`, zero beyond.
pub trait Profile: Send + Sync {
    /// Support radius in units of h.
    fn support(&self) -> f64;
    /// `f^(order)(q)` for `0 <= q <= support()`, `order <= MAX_ORDER`. Callers handle `q > support`.
    fn derivative(&self, q: f64, order: usize) -> f64;
    /// `[f, f', f'', f''']` at once (shares the expensive parts, e.g. one `exp`).
    fn derivatives(&self, q: f64) -> [f64; 4] {
        [0, 1, 2, 3].map(|k| self.derivative(q, k))
    }
}

/// The kernel families, each a [`Profile`]; dispatch happens once per batch, not per element.
// Wendland's precomputed tables make it the largest variant; kernels are built once, so no Box.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Family {
    Gaussian(Gaussian),
    CubicBSpline(CubicBSpline),
    QuinticSpline(QuinticSpline),
    Wendland(Wendland),
    WEps(WEps),
    Bump(Bump),
}

/// Run `$body` with `$p` bound to the concrete profile inside `$family`.
macro_rules! with_profile {
    ($family:expr, $p:ident => $body:expr) => {
        match $family {
            Family::Gaussian($p) => $body,
            Family::CubicBSpline($p) => $body,
            Family::QuinticSpline($p) => $body,
            Family::Wendland($p) => $body,
            Family::WEps($p) => $body,
            Family::Bump($p) => $body,
        }
    };
}
pub(crate) use with_profile;

/// A kernel in one dimension: profile plus normalisation constants.
#[derive(Clone, Debug)]
pub struct Kernel {
    name: KernelName,
    dim: usize,
    family: Family,
    /// Dimensionless normalisation: W = sigma h^-h_power f(q).
    sigma: f64,
    /// Power of h in the normalisation (dim, or 0 for the paper's printed w_eps).
    h_power: i32,
    /// True when the profile is continuous (value 0) at the support edge.
    continuous_at_edge: bool,
    /// Order k such that the kernel is C^k on R^dim (`None` = C-infinity).
    smoothness: Option<u32>,
}

impl Kernel {
    /// Build a kernel for `dim` = 1, 2 or 3 dimensions.
    pub fn new(spec: &KernelSpec, dim: usize) -> Result<Kernel, SphError> {
        if !(1..=3).contains(&dim) {
            return Err(SphError::invalid("dim", format!("must be 1, 2 or 3, got {dim}")));
        }
        spec.build(dim)
    }

    pub(crate) fn from_parts(
        name: KernelName,
        dim: usize,
        family: Family,
        sigma: f64,
        h_power: i32,
        continuous_at_edge: bool,
        smoothness: Option<u32>,
    ) -> Kernel {
        Kernel { name, dim, family, sigma, h_power, continuous_at_edge, smoothness }
    }

    pub fn name(&self) -> KernelName {
        self.name
    }
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Support radius in units of h.
    pub fn support(&self) -> f64 {
        with_profile!(&self.family, p => p.support())
    }
    /// Dimensionless normalisation sigma (W = sigma h^-p f(q)).
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
    /// The power p of h in the normalisation.
    pub fn h_power(&self) -> i32 {
        self.h_power
    }
    pub fn continuous_at_edge(&self) -> bool {
        self.continuous_at_edge
    }
    /// k such that W is C^k (None: C-infinity on its support, see `continuous_at_edge`).
    pub fn smoothness(&self) -> Option<u32> {
        self.smoothness
    }
    pub fn family(&self) -> &Family {
        &self.family
    }

    /// The factor sigma h^(-p-k) that turns f^(k)(q) into d^k W / dr^k.
    #[inline]
    pub fn scale(&self, h: f64, order: usize) -> f64 {
        self.sigma * h.powi(-self.h_power - order as i32)
    }

    /// `d^order W / dr^order (r, h)` for one distance. No validation: see [`Kernel::eval_many`].
    pub fn eval(&self, r: f64, h: f64, order: usize) -> f64 {
        let q = r * (1.0 / h); // as eval_many, so single and batch results agree bit for bit
        with_profile!(&self.family, p => {
            if q > p.support() { 0.0 } else { self.scale(h, order) * p.derivative(q, order) }
        })
    }

    /// `[W, W', W'', W''']` (radial derivatives) for one distance.
    pub fn eval_all(&self, r: f64, h: f64) -> [f64; 4] {
        let q = r * (1.0 / h); // as eval_many, so single and batch results agree bit for bit
        with_profile!(&self.family, p => {
            if q > p.support() {
                [0.0; 4]
            } else {
                let f = p.derivatives(q);
                [0, 1, 2, 3].map(|k| self.scale(h, k) * f[k])
            }
        })
    }
}

/// `d^order W / dr^order (., h)` with the constants computed once: for loops over many distances.
#[derive(Clone, Copy, Debug)]
pub struct RadialEvaluator<'a> {
    kernel: &'a Kernel,
    inv_h: f64,
    scale: f64,
    order: usize,
}

impl RadialEvaluator<'_> {
    #[inline]
    pub fn at(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        with_profile!(&self.kernel.family, p => {
            if q > p.support() { 0.0 } else { self.scale * p.derivative(q, self.order) }
        })
    }

    /// Replace each distance in `r` by the derivative there: one dispatch on the family and
    /// the order per call, so the loop runs monomorphised (for short rows of neighbours).
    pub fn values_in_place(&self, r: &mut [f64]) {
        with_profile!(&self.kernel.family, p => match self.order {
            0 => batch::map_in_place::<_, 0>(p, self.inv_h, self.scale, r),
            1 => batch::map_in_place::<_, 1>(p, self.inv_h, self.scale, r),
            2 => batch::map_in_place::<_, 2>(p, self.inv_h, self.scale, r),
            _ => batch::map_in_place::<_, 3>(p, self.inv_h, self.scale, r),
        })
    }
}

impl Kernel {
    /// An evaluator of the `order`-th radial derivative at smoothing length `h` (unchecked).
    pub fn evaluator(&self, h: f64, order: usize) -> RadialEvaluator<'_> {
        RadialEvaluator { kernel: self, inv_h: 1.0 / h, scale: self.scale(h, order), order }
    }
}

/// Check a smoothing length: finite and positive.
pub fn check_h(h: f64) -> Result<(), SphError> {
    if h.is_finite() && h > 0.0 {
        Ok(())
    } else {
        Err(SphError::invalid("h", format!("must be finite and > 0, got {h}")))
    }
}

/// Check a derivative order.
pub fn check_order(order: usize) -> Result<(), SphError> {
    if order <= MAX_ORDER {
        Ok(())
    } else {
        Err(SphError::invalid("order", format!("must be 0..={MAX_ORDER}, got {order}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interrupt::NEVER;

    fn all_kernels() -> Vec<Kernel> {
        KERNEL_NAMES
            .iter()
            .flat_map(|n| (1..=3).map(move |d| Kernel::new(&KernelSpec::new(n.parse().unwrap()), d).unwrap()))
            .collect()
    }

    /// Mass over R^dim by the midpoint rule in r (smooth enough kernels converge fast).
    fn mass(k: &Kernel, h: f64) -> f64 {
        let n = 200_000;
        let dr = k.support() * h / n as f64;
        let sphere = [2.0, 2.0 * std::f64::consts::PI, 4.0 * std::f64::consts::PI][k.dim() - 1];
        (0..n)
            .map(|i| {
                let r = (i as f64 + 0.5) * dr;
                sphere * r.powi(k.dim() as i32 - 1) * k.eval(r, h, 0) * dr
            })
            .sum()
    }

    #[test]
    fn unit_mass_except_the_cut_gaussian() {
        for k in all_kernels().iter().filter(|k| k.name() != KernelName::Gaussian) {
            let m = mass(k, 0.8);
            // midpoint rule: w_eps's edge jump limits it to O(dr)
            assert!((m - 1.0).abs() < 1e-7, "{} {}D mass {m}", k.name(), k.dim());
        }
    }

    #[test]
    fn derivatives_match_central_differences() {
        let h = 1.3;
        let step = 1e-5;
        for k in all_kernels() {
            for q in [0.13, 0.45, 0.77, 1.21, 1.55] {
                if q >= k.support() - 0.05 || (q - 1.0f64).abs() < 0.05 {
                    continue;
                }
                let r = q * h;
                let d = k.eval_all(r, h);
                for (order, &exact) in d.iter().enumerate().skip(1) {
                    let fd = (k.eval(r + step, h, order - 1) - k.eval(r - step, h, order - 1)) / (2.0 * step);
                    let tol = 1e-6 * (1.0 + exact.abs());
                    assert!((fd - exact).abs() < tol, "{} {}D order {order} q {q}: {fd} vs {exact}", k.name(), k.dim());
                }
            }
        }
    }

    #[test]
    fn in_place_values_agree_with_the_evaluator() {
        for k in all_kernels() {
            let r: Vec<f64> = (0..200).map(|i| i as f64 * 0.017).collect();
            for order in 0..=MAX_ORDER {
                let w = k.evaluator(0.9, order);
                let mut v = r.clone();
                w.values_in_place(&mut v);
                assert!(r.iter().zip(&v).all(|(&ri, &vi)| vi == w.at(ri)), "{} {}D order {order}", k.name(), k.dim());
            }
        }
    }

    #[test]
    fn batch_agrees_with_scalar_and_rejects_bad_input() {
        let k = Kernel::new(&KernelSpec::cubic_bspline(), 2).unwrap();
        let r: Vec<f64> = (0..100_000).map(|i| i as f64 * 3e-5).collect();
        let mut out = vec![0.0; r.len()];
        k.eval_many(&r, 0.9, 2, &mut out, &NEVER).unwrap();
        assert!(r.iter().zip(&out).all(|(&ri, &o)| o == k.eval(ri, 0.9, 2)));
        let mut bad = r.clone();
        bad[77_777] = f64::NAN;
        let err = k.eval_many(&bad, 0.9, 0, &mut out, &NEVER).unwrap_err();
        assert!(err.to_string().contains("r[77777]"), "{err}");
        assert!(k.eval_many(&r, 0.0, 0, &mut out, &NEVER).is_err());
        assert!(k.eval_many(&r, 1.0, 4, &mut out, &NEVER).is_err());
        assert!(Kernel::new(&KernelSpec::cubic_bspline(), 4).is_err());
    }

    #[test]
    fn a_raised_interrupt_stops_a_batch_before_its_chunks() {
        use crate::interrupt::Interrupt;
        let k = Kernel::new(&KernelSpec::cubic_bspline(), 3).unwrap();
        let r: Vec<f64> = (0..100_000).map(|i| i as f64 * 3e-5).collect();
        let (stop, go) = (Interrupt::new(), Interrupt::new());
        stop.raise();
        // no chunk runs once raised: the output keeps its poison
        let mut out = vec![f64::NAN; r.len()];
        let err = k.eval_many(&r, 0.9, 1, &mut out, &stop).unwrap_err();
        assert!(matches!(err, SphError::Interrupted { .. }) && out.iter().all(|v| v.is_nan()), "{err}");
        let dx: Vec<f64> = r[..99_999].iter().map(|v| v * 0.5).collect();
        let mut grad = vec![f64::NAN; dx.len()];
        let err = k.gradient_many(&dx, 0.9, &mut grad, &stop).unwrap_err();
        assert!(matches!(err, SphError::Interrupted { .. }) && grad.iter().all(|v| v.is_nan()), "{err}");
        // not raised: the same values as without an interrupt
        k.eval_many(&r, 0.9, 1, &mut out, &go).unwrap();
        assert!(r.iter().zip(&out).all(|(&ri, &o)| o == k.eval(ri, 0.9, 1)));
    }
}
