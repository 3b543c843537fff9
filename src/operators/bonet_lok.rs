//! The corrected gradient of Bonet & Lok (1999):
//! grad f_i = M_i^-1 sum_j V_j (f_j - f_i) grad W_ij, with M_i = sum_j V_j grad W_ij (x_j - x_i)^T,
//! exact for every linear field on any particle layout where M_i is invertible.
//! [`Assembly::bonet_lok_gradient`] assembles it.

use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

use super::assembly::{Assembly, PerDimension};
use super::{displacement, first_error, WHAT};
use crate::error::SphError;
use crate::interrupt::Interrupt;
use crate::sparse::{split_rows_mut, CsrMatrix};

/// The radial kernel derivatives the corrected gradient evaluates.
pub const KERNEL_ORDERS: &[usize] = &[1];

/// The corrected gradient on the assembly's pattern at smoothing length `h`: one matrix per
/// axis, ending early with `Interrupted` once `interrupt` is raised (checked before every row).
/// [`Assembly::bonet_lok_gradient`] has checked the inputs.
pub(super) struct Gradient<'a> {
    pub assembly: &'a Assembly<'a>,
    pub h: f64,
    pub interrupt: &'a Interrupt,
}

impl PerDimension for Gradient<'_> {
    type Output = Result<Vec<CsrMatrix>, SphError>;

    fn run<const D: usize>(self) -> Self::Output {
        assemble_dim::<D>(self)
    }
}

fn assemble_dim<const D: usize>(work: Gradient<'_>) -> Result<Vec<CsrMatrix>, SphError> {
    let Gradient { assembly, h, interrupt } = work;
    let (targets, sources, pattern, kernel) =
        (assembly.targets(), assembly.sources(), assembly.pattern(), assembly.kernel());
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
