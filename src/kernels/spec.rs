//! Kernel names, options, and the constants each name gets in each dimension.

use std::f64::consts::{LN_2, PI};
use std::fmt;
use std::str::FromStr;

use super::{Bump, CubicBSpline, Family, Gaussian, Kernel, QuinticSpline, WEps, Wendland};
use crate::error::SphError;

/// Every kernel name, in the order the docs list them.
pub const KERNEL_NAMES: [&str; 8] =
    ["gaussian", "cubic_bspline", "quintic_spline", "wendland_c2", "wendland_c4", "wendland_c6", "w_eps", "bump"];

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KernelName {
    Gaussian,
    CubicBSpline,
    QuinticSpline,
    WendlandC2,
    WendlandC4,
    WendlandC6,
    WEps,
    Bump,
}

impl KernelName {
    pub fn as_str(self) -> &'static str {
        KERNEL_NAMES[self as usize]
    }
}

impl fmt::Display for KernelName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for KernelName {
    type Err = SphError;
    fn from_str(s: &str) -> Result<Self, SphError> {
        use KernelName::*;
        let all = [Gaussian, CubicBSpline, QuinticSpline, WendlandC2, WendlandC4, WendlandC6, WEps, Bump];
        all.into_iter().find(|k| k.as_str() == s).ok_or_else(|| {
            SphError::invalid("name", format!("unknown kernel {s:?}; choose one of {}", KERNEL_NAMES.join(", ")))
        })
    }
}

/// Which constant `w_eps` carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WEpsNormalisation {
    /// Unit mass in every dimension: 2/(pi h), 1/(pi ln2 h^2), 1/((4 pi - pi^2) h^3).
    Unit,
    /// The printed 4/pi with no h scaling (mass 2 h in 1D): the paper as printed.
    Paper,
}

/// A kernel name and its options, independent of dimension.
#[derive(Clone, Debug)]
pub struct KernelSpec {
    pub name: KernelName,
    /// Gaussian only: cut radius in units of h (PySPH's default is 3).
    pub truncation: f64,
    /// Gaussian only: rescale to unit mass on the cut support.
    pub renormalise: bool,
    /// w_eps only.
    pub normalisation: WEpsNormalisation,
}

/// Default Gaussian cut radius, as PySPH.
pub const DEFAULT_TRUNCATION: f64 = 3.0;

impl KernelSpec {
    pub fn new(name: KernelName) -> KernelSpec {
        KernelSpec { name, truncation: DEFAULT_TRUNCATION, renormalise: false, normalisation: WEpsNormalisation::Unit }
    }
    pub fn cubic_bspline() -> KernelSpec {
        KernelSpec::new(KernelName::CubicBSpline)
    }

    pub(crate) fn build(&self, dim: usize) -> Result<Kernel, SphError> {
        use KernelName as N;
        let d = dim - 1; // index into per-dimension tables
        let kernel = |family, sigma, continuous, smooth| {
            Kernel::from_parts(self.name, dim, family, sigma, dim as i32, continuous, smooth)
        };
        Ok(match self.name {
            N::Gaussian => {
                let t = self.truncation;
                if !(t.is_finite() && t > 0.0) {
                    return Err(SphError::invalid("truncation", format!("must be finite and > 0, got {t}")));
                }
                // Paper / Liu & Liu (2003) eq. 3.18: alpha_d = pi^(-d/2) h^(-d).
                let mut sigma = PI.powf(-(dim as f64) / 2.0);
                if self.renormalise {
                    sigma /= Gaussian::truncated_mass(t, dim);
                }
                kernel(Family::Gaussian(Gaussian::new(t)), sigma, false, None)
            }
            // Monaghan & Lattanzio (1985); the paper's W_B with R^3/2 restored. Equals PySPH CubicSpline.
            N::CubicBSpline => kernel(
                Family::CubicBSpline(CubicBSpline::cubic()),
                [1.0, 15.0 / (7.0 * PI), 1.5 / PI][d],
                true,
                Some(2),
            ),
            // Morris, Fox & Zhu (1997): 1/120, 7/(478 pi), 1/(120 pi) (masses 120, 478 pi/7, 120 pi).
            N::QuinticSpline => kernel(
                Family::QuinticSpline(QuinticSpline::quintic()),
                [1.0 / 120.0, 7.0 / (478.0 * PI), 1.0 / (120.0 * PI)][d],
                true,
                Some(4),
            ),
            N::WendlandC2 | N::WendlandC4 | N::WendlandC6 => {
                let k = match self.name {
                    N::WendlandC2 => 1,
                    N::WendlandC4 => 2,
                    _ => 3,
                };
                let w = Wendland::new(k, dim);
                kernel(Family::Wendland(w.clone()), w.sigma(), true, Some(2 * k as u32))
            }
            N::WEps => {
                let (sigma, h_power) = match self.normalisation {
                    // Masses of 1/(1+q^2) on the unit ball: pi/2, pi ln 2, 4 pi - pi^2.
                    WEpsNormalisation::Unit => {
                        ([2.0 / PI, 1.0 / (PI * LN_2), 1.0 / (4.0 * PI - PI * PI)][d], dim as i32)
                    }
                    WEpsNormalisation::Paper => (4.0 / PI, 0),
                };
                Kernel::from_parts(self.name, dim, Family::WEps(WEps), sigma, h_power, false, None)
            }
            N::Bump => {
                let b = Bump::new();
                kernel(Family::Bump(b), 1.0 / Bump::mass(dim), true, None)
            }
        })
    }
}
