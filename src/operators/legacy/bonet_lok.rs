use std::sync::Arc;

use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

use super::super::{check_finite, displacement, first_error, WHAT};
use super::check_assembly;
use crate::error::SphError;
use crate::interrupt::{Interrupt, NEVER};
use crate::kernels::Kernel;
use crate::particles::Particles;
use crate::sparse::{split_rows_mut, CsrMatrix, Pattern};

/// The radial kernel derivatives the corrected gradient evaluates.
pub const KERNEL_ORDERS: &[usize] = &[1];

/// One matrix per axis, each sharing `pattern`; targets must be the first sources (the diagonal
/// is column i).
///
/// Errors: `InvalidArgument` for inconsistent inputs; `InsufficientNeighbours` (the lowest
/// such particle) where the correction matrix is singular; `OutOfMemory`.
pub fn assemble(
    targets: &Particles,
    sources: &Particles,
    pattern: &Arc<Pattern>,
    kernel: &Kernel,
    h: f64,
) -> Result<Vec<CsrMatrix>, SphError> {
    assemble_interruptible(targets, sources, pattern, kernel, h, &NEVER)
}

/// [`assemble`], ending early with `Interrupted` once `interrupt` is raised (checked before
/// every row).
///
/// Errors as [`assemble`]; `Interrupted`.
pub fn assemble_interruptible(
    targets: &Particles,
    sources: &Particles,
    pattern: &Arc<Pattern>,
    kernel: &Kernel,
    h: f64,
    interrupt: &Interrupt,
) -> Result<Vec<CsrMatrix>, SphError> {
    check_assembly(targets, sources, pattern, kernel, h, true)?;
    let mats = match targets.dim() {
        1 => assemble_dim::<1>(targets, sources, pattern, kernel, h, interrupt),
        2 => assemble_dim::<2>(targets, sources, pattern, kernel, h, interrupt),
        _ => assemble_dim::<3>(targets, sources, pattern, kernel, h, interrupt),
    }?;
    for m in &mats {
        check_finite(m.data(), h)?;
    }
    Ok(mats)
}

fn assemble_dim<const D: usize>(
    targets: &Particles,
    sources: &Particles,
    pattern: &Arc<Pattern>,
    kernel: &Kernel,
    h: f64,
    interrupt: &Interrupt,
) -> Result<Vec<CsrMatrix>, SphError> {
    let mut mats: Vec<CsrMatrix> = (0..D).map(|_| CsrMatrix::zeros(pattern.clone())).collect::<Result<_, _>>()?;
    let mut per_axis: Vec<Vec<&mut [f64]>> =
        mats.iter_mut().map(|m| split_rows_mut(m.data_mut(), pattern.indptr(), 1)).collect();
    let mut per_row: Vec<Vec<&mut [f64]>> = (0..targets.len()).map(|_| Vec::with_capacity(D)).collect();
    for axis in per_axis.iter_mut() {
        for (i, r) in axis.drain(..).enumerate() {
            per_row[i].push(r);
        }
    }
    let w1 = kernel.evaluator(h, 1);
    let errors: Vec<SphError> = per_row
        .par_iter_mut()
        .enumerate()
        .filter_map(|(i, out)| {
            if interrupt.is_raised() {
                return None; // reported below, before any row's error
            }
            let xi = targets.point(i);
            let cols = pattern.row(i);
            let grad = |j: usize| -> SVector<f64, D> {
                let (d, r) = displacement::<D>(sources, xi, sources.point(j));
                let c = if r > 0.0 { sources.volume(j) * w1.at(r) / r } else { 0.0 };
                SVector::<f64, D>::from_fn(|a, _| c * d[a])
            };
            let mut m = SMatrix::<f64, D, D>::zeros();
            for &j in cols {
                let (d, _) = displacement::<D>(sources, sources.point(j), xi);
                m += grad(j) * SVector::<f64, D>::from_fn(|a, _| d[a]).transpose();
            }
            let Some(inv) = m.try_inverse().filter(|inv| inv.iter().all(|v| v.is_finite())) else {
                return Some(SphError::InsufficientNeighbours {
                    particle: i,
                    message: format!("its {} neighbours give a singular correction matrix: increase h", cols.len()),
                });
            };
            let mut diag = [0.0; D];
            let mut self_entry = None;
            for (e, &j) in cols.iter().enumerate() {
                if j == i {
                    self_entry = Some(e);
                    continue;
                }
                let g = inv * grad(j);
                for a in 0..D {
                    out[a][e] = g[a];
                    diag[a] -= g[a];
                }
            }
            if let Some(e) = self_entry {
                for a in 0..D {
                    out[a][e] = diag[a];
                }
            }
            None
        })
        .collect();
    drop(per_row);
    interrupt.check(WHAT)?;
    match first_error(errors.into_iter()) {
        Some(e) => Err(e),
        None => Ok(mats),
    }
}
