//! Operators whose entries are one kernel expression per pair (i, j):
//!
//! | operator | entry (i, j) |
//! | --- | --- |
//! | interpolation | V_j W(r_ij) (Shepard: divided by the row sum) |
//! | plain gradient, axis a | V_j dW/dx_a = V_j W'(r) (x_i - x_j)_a / r |
//! | direct Laplacian (the paper's) | V_j lap W = V_j (W'' + (d-1) W'/r), d W''(0) at r = 0 |
//! | Brookshaw Laplacian | 2 V_j r W'(r) / (r^2 + eta^2) on (f_i - f_j), so the row sums to 0 |
//!
//! Targets must be the first sources for the Brookshaw form (its diagonal is column i).

use rayon::prelude::*;

use super::{check_assembly, displacement, Neighbourhood, Particles};
use crate::error::SphError;
use crate::kernels::Kernel;
use crate::sparse::{split_rows_mut, CsrMatrix};

/// Which kernel-sum operator to build.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PairwiseForm {
    Interpolation {
        shepard: bool,
    },
    /// The plain gradient: one matrix per axis.
    Gradient,
    /// The paper's sum_j V_j f_j lap W_ij.
    DirectLaplacian,
    /// Brookshaw (1985): 2 sum_j V_j (f_i - f_j) (x_ij . grad W_ij) / (r^2 + eta^2), `eta` in units of h.
    Brookshaw {
        eta: f64,
    },
}

/// Assemble `form`; returns one matrix, or `dim` matrices for the gradient.
pub fn assemble(
    form: PairwiseForm,
    targets: &Particles,
    sources: &Particles,
    neighbours: &Neighbourhood,
    kernel: &Kernel,
    h: f64,
) -> Result<Vec<CsrMatrix>, SphError> {
    check_assembly(targets, sources, neighbours, kernel, h, matches!(form, PairwiseForm::Brookshaw { .. }))?;
    Ok(match targets.dim {
        1 => assemble_dim::<1>(form, targets, sources, neighbours, kernel, h),
        2 => assemble_dim::<2>(form, targets, sources, neighbours, kernel, h),
        _ => assemble_dim::<3>(form, targets, sources, neighbours, kernel, h),
    })
}

fn assemble_dim<const D: usize>(
    form: PairwiseForm,
    targets: &Particles,
    sources: &Particles,
    nbr: &Neighbourhood,
    kernel: &Kernel,
    h: f64,
) -> Vec<CsrMatrix> {
    // One value per entry, or D interleaved values for the gradient, filled row by row in parallel.
    let width = if form == PairwiseForm::Gradient { D } else { 1 };
    let mut values = vec![0.0; nbr.indices.len() * width];
    let w0 = kernel.evaluator(h, 0);
    let w1 = kernel.evaluator(h, 1);
    let w2 = kernel.evaluator(h, 2);
    let eta2 = match form {
        PairwiseForm::Brookshaw { eta } => (eta * h).powi(2),
        _ => 0.0,
    };
    split_rows_mut(&mut values, nbr.indptr, width).into_par_iter().enumerate().for_each(|(i, out)| {
        let xi = targets.point(i);
        let cols = nbr.row(i);
        for (e, &j) in cols.iter().enumerate() {
            let (d, r) = displacement::<D>(xi, sources.point(j));
            let vj = sources.volumes[j];
            match form {
                PairwiseForm::Interpolation { .. } => out[e] = vj * w0.at(r),
                PairwiseForm::Gradient => {
                    let c = if r > 0.0 { vj * w1.at(r) / r } else { 0.0 };
                    for a in 0..D {
                        out[e * D + a] = c * d[a];
                    }
                }
                PairwiseForm::DirectLaplacian => {
                    // lap W = W'' + (d - 1) W'/r; in 1D W'' alone (W' is not evaluated)
                    let lap = if D == 1 {
                        w2.at(r)
                    } else if r > 0.0 {
                        w2.at(r) + (D as f64 - 1.0) * w1.at(r) / r
                    } else {
                        D as f64 * w2.at(r)
                    };
                    out[e] = vj * lap;
                }
                PairwiseForm::Brookshaw { .. } => out[e] = -2.0 * vj * r * w1.at(r) / (r * r + eta2),
            }
        }
        match form {
            PairwiseForm::Interpolation { shepard: true } => {
                let sum: f64 = out.iter().sum();
                if sum > 0.0 {
                    out.iter_mut().for_each(|v| *v /= sum);
                }
            }
            PairwiseForm::Brookshaw { .. } => {
                // sum_j w_ij (f_j - f_i): the diagonal carries minus the off-diagonal sum
                let off: f64 = cols.iter().zip(out.iter()).filter(|(&j, _)| j != i).map(|(_, v)| v).sum();
                if let Some(e) = cols.iter().position(|&j| j == i) {
                    out[e] = -off;
                }
            }
            _ => {}
        }
    });
    (0..width)
        .map(|a| {
            let data = if width == 1 {
                std::mem::take(&mut values)
            } else {
                values.iter().skip(a).step_by(width).copied().collect()
            };
            CsrMatrix {
                nrows: targets.len(),
                ncols: sources.len(),
                indptr: nbr.indptr.to_vec(),
                indices: nbr.indices.to_vec(),
                data,
            }
        })
        .collect()
}
