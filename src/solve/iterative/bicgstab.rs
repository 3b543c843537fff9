//! BiCGStab with right preconditioning (van der Vorst 1992; Saad, 2nd ed., algorithm 7.7): short
//! recurrences and constant memory for non-symmetric systems, at two products per iteration.
//! The recurred residual drifts from the true one, so convergence is confirmed on `b - A x`,
//! and the iteration restarts from the true residual when they disagree.

use super::operator::{LinearOperator, Preconditioner};
use super::vector::{axpy, copy, dot, norm, residual_from_product};
use super::workspace::Workspace;
use super::{Progress, Stop};
use crate::error::SphError;

/// Solves `A x = b` from the guess in `x`.
pub(crate) fn bicgstab(
    a: &dyn LinearOperator,
    m: &mut dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    stop: &Stop<'_>,
    space: &mut Workspace,
) -> Result<Progress, SphError> {
    space.lend(b.len(), |vectors| iterate(a, m, b, x, stop, vectors))
}

/// The iterations of [`bicgstab`], on its vectors.
fn iterate(
    a: &dyn LinearOperator,
    m: &mut dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    stop: &Stop<'_>,
    vectors: &mut [Vec<f64>; 7],
) -> Result<Progress, SphError> {
    let [r, shadow, p, v, p_hat, s_hat, t] = vectors;
    let mut progress = Progress::start(stop.norm_b);

    a.apply(x, r);
    residual_from_product(b, r);
    let mut true_residual = norm(r);
    progress.record(true_residual);
    while !progress.done(true_residual, stop)? {
        // (re)start from the true residual
        copy(r, shadow);
        p.iter_mut().for_each(|e| *e = 0.0);
        v.iter_mut().for_each(|e| *e = 0.0);
        let (mut rho, mut alpha, mut omega) = (1.0f64, 1.0f64, 1.0f64);
        let mut recurred = true_residual;
        while recurred > stop.target() && progress.iterations < stop.maxiter {
            let rho_next = dot(shadow, r);
            if rho_next == 0.0 || omega == 0.0 {
                break; // breakdown: restart from the true residual
            }
            let beta = (rho_next / rho) * (alpha / omega);
            // p = r + beta (p - omega v)
            p.iter_mut().zip(r.iter()).zip(v.iter()).for_each(|((p, r), v)| *p = r + beta * (*p - omega * v));
            m.apply(p, p_hat);
            a.apply(p_hat, v);
            let shadow_v = dot(shadow, v);
            if shadow_v == 0.0 {
                break;
            }
            alpha = rho_next / shadow_v;
            axpy(-alpha, v, r); // r is now s
            axpy(alpha, p_hat, x);
            progress.iterations += 1;
            let s_norm = norm(r);
            if s_norm <= stop.target() {
                progress.record(s_norm);
                break;
            }
            m.apply(r, s_hat);
            a.apply(s_hat, t);
            let tt = dot(t, t);
            omega = if tt > 0.0 { dot(t, r) / tt } else { 0.0 };
            axpy(omega, s_hat, x);
            axpy(-omega, t, r);
            rho = rho_next;
            recurred = norm(r);
            progress.record(recurred);
            stop.interrupt.check("the BiCGStab solve")?;
            if !recurred.is_finite() {
                return Err(progress.breakdown("BiCGStab", "the residual is not finite"));
            }
        }
        a.apply(x, r);
        residual_from_product(b, r);
        true_residual = norm(r);
        progress.restarts += 1;
        if !true_residual.is_finite() {
            return Err(progress.breakdown("BiCGStab", "the residual is not finite"));
        }
    }
    Ok(progress)
}
