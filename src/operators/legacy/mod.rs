//! The assembly entry points as they were before [`super::Assembly`], kept for one test:
//! the context's results equal theirs bit for bit, form by form.

#![allow(dead_code, clippy::too_many_arguments)]

pub mod bonet_lok;
pub mod pairwise;
pub mod reproducing;

use crate::error::SphError;
use crate::kernels::{check_h, Kernel};
use crate::particles::Particles;
use crate::sparse::Pattern;

/// The checks every assembly shares: a valid h, one dimension for the kernel and the particles,
/// volumes on the sources, a pattern with one row per target and one column per source and,
/// for forms that weight the diagonal, targets that are the first sources.
pub(crate) fn check_assembly(
    targets: &Particles,
    sources: &Particles,
    pattern: &Pattern,
    kernel: &Kernel,
    h: f64,
    diagonal: bool,
) -> Result<(), SphError> {
    check_h(h)?;
    if kernel.dim() != targets.dim() || sources.dim() != targets.dim() {
        return Err(SphError::invalid(
            "kernel",
            format!("is {}D but the particles are {}D", kernel.dim(), targets.dim()),
        ));
    }
    if !sources.has_volumes() {
        return Err(SphError::invalid("sources", "need volumes (Particles::with_volumes)"));
    }
    if pattern.nrows() != targets.len() || pattern.ncols() != sources.len() {
        return Err(SphError::invalid(
            "pattern",
            format!(
                "is {} x {}, but there are {} targets and {} sources",
                pattern.nrows(),
                pattern.ncols(),
                targets.len(),
                sources.len()
            ),
        ));
    }
    if diagonal && sources.len() < targets.len() {
        return Err(SphError::invalid("sources", "must start with the targets for a form that weights the diagonal"));
    }
    if targets.period() != sources.period() {
        return Err(SphError::invalid("sources", "are periodic in another box than the targets"));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
