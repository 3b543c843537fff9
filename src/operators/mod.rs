//! SPH particle operators assembled as sparse matrices.
//!
//! Every operator maps values at *source* particles to values at *target* particles; the
//! sparsity pattern is the neighbour list of the targets among the sources (support radius
//! `kernel.support() * h`). Sources are usually the targets themselves, plus ghosts.
//! [`Assembly`] holds these inputs, checked once, and assembles each form by a method of its own.
//!
//! - [`pairwise`]: sums of kernel values or derivatives, one weight per pair: interpolation,
//!   the plain gradient, the paper's direct Laplacian sum_j V_j f_j lap W_ij, Brookshaw's form.
//! - [`bonet_lok`]: the gradient with the Bonet & Lok (1999) correction matrix, exact for
//!   linear fields.
//! - [`reproducing`]: weights exact for every polynomial up to a chosen degree, for any linear
//!   differential functional (a lap u + b . grad u + c u, a normal derivative, ...): a
//!   kernel-weighted moment correction of the FPM / MSPH / RKPM family (generalised moving least
//!   squares). Degree 3 gives a second-order Laplacian on any layout, 5 fourth, 7 sixth.

pub mod assembly;
pub mod bonet_lok;
mod chebyshev;
mod graded;
mod moments;
mod monomials;
pub mod pairwise;
mod qr;
pub mod reproducing;

pub use assembly::{Assembly, AssemblyOptions};
pub use reproducing::{Functional, ReproducingOptions, RowFunctionals, Smoothing};

use crate::error::SphError;
use crate::particles::Particles;

/// What an interrupted assembly reports.
pub(crate) const WHAT: &str = "the operator assembly";

/// Whether `ok` holds for every element: a fold without early exit, which vectorises.
#[inline]
pub(crate) fn all<T>(values: &[T], ok: impl Fn(&T) -> bool) -> bool {
    values.iter().fold(true, |acc, v| acc & ok(v))
}

/// An error unless every assembled value is finite: at extreme scales (h near the smallest or
/// largest doubles, huge volumes) the kernel's normalisation h^-d or its derivatives overflow.
pub(crate) fn check_finite(values: &[f64], h: f64) -> Result<(), SphError> {
    if all(values, |v| v.is_finite()) {
        return Ok(());
    }
    Err(SphError::invalid(
        "h",
        format!(
            "the operator has non-finite entries at h = {h:e}: the kernel's normalisation overflows at this \
             scale; rescale the coordinates (and h) to order 1"
        ),
    ))
}

/// Displacement x_i - x_j (the minimum image in `space`'s periodic axes) and its length.
#[inline]
pub(crate) fn displacement<const D: usize>(space: &Particles, xi: &[f64], xj: &[f64]) -> ([f64; D], f64) {
    let mut d = [0.0; D];
    let open = space.is_open(); // one predictable branch; the folds only where an axis wraps
    for a in 0..D {
        let raw = xi[a] - xj[a];
        d[a] = if open { raw } else { space.image(a, raw) };
    }
    let r = d.iter().map(|v| v * v).sum::<f64>().sqrt();
    (d, r)
}

/// Keep the error of the lowest-numbered failing row, so errors do not depend on scheduling.
pub(crate) fn first_error(errors: impl Iterator<Item = SphError>) -> Option<SphError> {
    errors.min_by_key(|e| match e {
        SphError::InsufficientNeighbours { particle, .. } => *particle,
        _ => usize::MAX,
    })
}
