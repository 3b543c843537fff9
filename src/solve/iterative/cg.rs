//! Preconditioned conjugate gradients (Hestenes & Stiefel 1952; Saad, 2nd ed., algorithm 9.1),
//! for symmetric positive definite `A` with a symmetric positive definite preconditioner.
//! Convergence is confirmed on the true residual `b - A x`.

use super::operator::{LinearOperator, Preconditioner};
use super::vector::{axpy, copy, dot, norm, residual_from_product, xpby};
use super::workspace::Workspace;
use super::{Progress, Stop};
use crate::error::SphError;

/// Solves `A x = b` from the guess in `x`.
pub(crate) fn cg(
    a: &dyn LinearOperator,
    m: &mut dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    stop: &Stop<'_>,
    space: &mut Workspace,
) -> Result<Progress, SphError> {
    space.lend(b.len(), |vectors| iterate(a, m, b, x, stop, vectors))
}

/// The iterations of [`cg`], on its vectors.
fn iterate(
    a: &dyn LinearOperator,
    m: &mut dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    stop: &Stop<'_>,
    vectors: &mut [Vec<f64>; 4],
) -> Result<Progress, SphError> {
    let [r, z, p, q] = vectors;
    let mut progress = Progress::start(stop.norm_b);

    a.apply(x, r);
    residual_from_product(b, r);
    let mut true_residual = norm(r);
    progress.record(true_residual);
    while !progress.done(true_residual, stop)? {
        m.apply(r, z);
        copy(z, p);
        let mut rz = dot(r, z);
        let mut recurred = true_residual;
        while recurred > stop.target() && progress.iterations < stop.maxiter {
            a.apply(p, q);
            let pq = dot(p, q);
            if pq.is_nan() || pq <= 0.0 {
                return Err(progress.breakdown(
                    "CG",
                    "p^T A p <= 0: the matrix (or the preconditioner) is not symmetric positive definite; \
                     use solver=\"gmres\"",
                ));
            }
            let alpha = rz / pq;
            axpy(alpha, p, x);
            axpy(-alpha, q, r);
            progress.iterations += 1;
            recurred = norm(r);
            progress.record(recurred);
            stop.interrupt.check("the CG solve")?;
            if recurred <= stop.target() {
                break;
            }
            m.apply(r, z);
            let rz_next = dot(r, z);
            xpby(z, rz_next / rz, p);
            rz = rz_next;
        }
        a.apply(x, r);
        residual_from_product(b, r);
        true_residual = norm(r);
        progress.restarts += 1;
        if !true_residual.is_finite() {
            return Err(progress.breakdown("CG", "the residual is not finite"));
        }
    }
    Ok(progress)
}
