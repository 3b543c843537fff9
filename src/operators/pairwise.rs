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

use std::sync::Arc;

use rayon::prelude::*;

use super::{check_assembly, displacement};
use crate::error::SphError;
use crate::kernels::{Kernel, RadialEvaluator};
use crate::memory::try_filled;
use crate::particles::Particles;
use crate::sparse::{split_rows_mut, CsrMatrix, Pattern};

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

impl PairwiseForm {
    /// The radial kernel derivatives this form evaluates in `dim` dimensions: the assembly
    /// evaluates exactly these (and reports them through this function).
    pub fn kernel_orders(self, dim: usize) -> &'static [usize] {
        match self {
            PairwiseForm::Interpolation { .. } => &[0],
            PairwiseForm::Gradient | PairwiseForm::Brookshaw { .. } => &[1],
            // lap W = W'' + (d - 1) W'/r; in 1D W'' alone
            PairwiseForm::DirectLaplacian if dim == 1 => &[2],
            PairwiseForm::DirectLaplacian => &[1, 2],
        }
    }
}

/// Assemble `form` on `pattern` (the neighbours of each target among the sources); returns one
/// matrix, or `dim` matrices for the gradient, each sharing `pattern`.
///
/// Errors: `InvalidArgument` for inconsistent inputs (see the module's checks) or a Brookshaw
/// `eta` that is not finite and > 0; `OutOfMemory`.
pub fn assemble(
    form: PairwiseForm,
    targets: &Particles,
    sources: &Particles,
    pattern: &Arc<Pattern>,
    kernel: &Kernel,
    h: f64,
) -> Result<Vec<CsrMatrix>, SphError> {
    check_assembly(targets, sources, pattern, kernel, h, matches!(form, PairwiseForm::Brookshaw { .. }))?;
    if let PairwiseForm::Brookshaw { eta } = form {
        if !(eta.is_finite() && eta > 0.0) {
            return Err(SphError::invalid("eta", format!("must be finite and > 0, got {eta}")));
        }
    }
    let values = match targets.dim() {
        1 => assemble_dim::<1>(form, targets, sources, pattern, kernel, h)?,
        2 => assemble_dim::<2>(form, targets, sources, pattern, kernel, h)?,
        _ => assemble_dim::<3>(form, targets, sources, pattern, kernel, h)?,
    };
    values.into_iter().map(|v| CsrMatrix::new(pattern.clone(), v)).collect()
}

/// The evaluator of radial derivative `order`, if `form` evaluates it.
fn evaluator<'k>(kernel: &'k Kernel, h: f64, orders: &[usize], order: usize) -> Option<RadialEvaluator<'k>> {
    orders.contains(&order).then(|| kernel.evaluator(h, order))
}

fn assemble_dim<const D: usize>(
    form: PairwiseForm,
    targets: &Particles,
    sources: &Particles,
    pattern: &Pattern,
    kernel: &Kernel,
    h: f64,
) -> Result<Vec<Vec<f64>>, SphError> {
    // One value per entry, or D interleaved values for the gradient, filled row by row in parallel.
    let width = if form == PairwiseForm::Gradient { D } else { 1 };
    let nnz = pattern.nnz();
    let mut values = try_filled(nnz * width, 0.0, "operator values")?;
    let orders = form.kernel_orders(D);
    let w0 = evaluator(kernel, h, orders, 0);
    let w1 = evaluator(kernel, h, orders, 1);
    let w2 = evaluator(kernel, h, orders, 2);
    let at = |w: &Option<RadialEvaluator>, r: f64| w.as_ref().map_or(0.0, |w| w.at(r));
    let eta2 = match form {
        PairwiseForm::Brookshaw { eta } => (eta * h).powi(2),
        _ => 0.0,
    };
    split_rows_mut(&mut values, pattern.indptr(), width).into_par_iter().enumerate().with_min_len(256).for_each(
        |(i, out)| {
            let xi = targets.point(i);
            let cols = pattern.row(i);
            for (e, &j) in cols.iter().enumerate() {
                let (d, r) = displacement::<D>(xi, sources.point(j));
                let vj = sources.volume(j);
                match form {
                    PairwiseForm::Interpolation { .. } => out[e] = vj * at(&w0, r),
                    PairwiseForm::Gradient => {
                        let c = if r > 0.0 { vj * at(&w1, r) / r } else { 0.0 };
                        for a in 0..D {
                            out[e * D + a] = c * d[a];
                        }
                    }
                    PairwiseForm::DirectLaplacian => {
                        let lap = if D == 1 {
                            at(&w2, r)
                        } else if r > 0.0 {
                            at(&w2, r) + (D as f64 - 1.0) * at(&w1, r) / r
                        } else {
                            D as f64 * at(&w2, r)
                        };
                        out[e] = vj * lap;
                    }
                    PairwiseForm::Brookshaw { .. } => out[e] = -2.0 * vj * r * at(&w1, r) / (r * r + eta2),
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
        },
    );
    super::check_finite(&values, h)?;
    if width == 1 {
        return Ok(vec![values]);
    }
    (0..width)
        .map(|a| {
            let mut axis = crate::memory::try_vec(nnz, "gradient values")?;
            axis.extend(values.iter().skip(a).step_by(width));
            Ok(axis)
        })
        .collect()
}
