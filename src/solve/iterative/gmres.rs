//! Restarted GMRES with right preconditioning (Saad & Schultz 1986; Saad, *Iterative Methods
//! for Sparse Linear Systems*, 2nd ed., section 9.3.2): minimises `||b - A x||_2` over a Krylov
//! space of `A M^-1`, so the residual it reports is the true, unpreconditioned one. The
//! Arnoldi basis is orthogonalised by classical Gram-Schmidt applied twice (as stable as the
//! modified variant, and one pass over the vectors per sweep instead of one per basis vector).

use super::operator::{LinearOperator, Preconditioner};
use super::vector::{axpy, copy, multi_dot, norm, residual_from_product, scale, subtract_combination};
use super::workspace::Workspace;
use super::{Progress, Stop};
use crate::error::SphError;

/// Solves `A x = b` from the guess in `x`, restarting every `restart` iterations.
pub(crate) fn gmres(
    a: &dyn LinearOperator,
    m: &mut dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    restart: usize,
    stop: &Stop<'_>,
    space: &mut Workspace,
) -> Result<Progress, SphError> {
    let n = b.len();
    let restart = restart.clamp(1, stop.maxiter.max(1));
    // the Arnoldi basis grows a vector per iteration (most solves stop well before `restart`)
    let basis: Vec<Vec<f64>> = vec![space.take(n)?];
    let (z, w) = (space.take(n)?, space.take(n)?);
    let mut vectors = Arnoldi { restart, basis, z, w, space };
    let result = cycles(a, m, b, x, stop, &mut vectors);
    let Arnoldi { basis, z, w, space, .. } = vectors;
    basis.into_iter().chain([z, w]).for_each(|v| space.give(v));
    result
}

/// The vectors of [`gmres`]'s cycles: the Arnoldi basis (at most `restart + 1` vectors,
/// grown from `space` as needed) and two more of `n`.
struct Arnoldi<'s> {
    restart: usize,
    basis: Vec<Vec<f64>>,
    z: Vec<f64>,
    w: Vec<f64>,
    space: &'s mut Workspace,
}

/// The restart cycles of [`gmres`], on its vectors.
fn cycles(
    a: &dyn LinearOperator,
    m: &mut dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    stop: &Stop<'_>,
    vectors: &mut Arnoldi<'_>,
) -> Result<Progress, SphError> {
    let Arnoldi { restart, basis, z, w, space } = vectors;
    let (restart, z, w) = (*restart, z.as_mut_slice(), w.as_mut_slice());
    // Hessenberg matrix, column by column (column j has j + 2 entries), and the rotations
    let mut h = vec![0.0; (restart + 1) * restart];
    let (mut cs, mut sn, mut g) = (vec![0.0; restart], vec![0.0; restart], vec![0.0; restart + 1]);
    let mut progress = Progress::start(stop.norm_b);

    a.apply(x, w);
    residual_from_product(b, w);
    let mut beta = norm(w);
    progress.record(beta);
    while !progress.done(beta, stop)? {
        copy(w, &mut basis[0]);
        scale(1.0 / beta, &mut basis[0]);
        g.iter_mut().for_each(|v| *v = 0.0);
        g[0] = beta;
        let mut k = 0;
        while k < restart && progress.iterations < stop.maxiter {
            let j = k;
            m.apply(&basis[j], z);
            a.apply(z, w);
            let column = &mut h[j * (restart + 1)..(j + 1) * (restart + 1)];
            column.iter_mut().for_each(|v| *v = 0.0);
            {
                let vs: Vec<&[f64]> = basis[..=j].iter().map(|v| v.as_slice()).collect();
                let mut c = vec![0.0; j + 1];
                for _ in 0..2 {
                    multi_dot(&vs, w, &mut c);
                    subtract_combination(&vs, &c, w);
                    column.iter_mut().zip(&c).for_each(|(hc, ci)| *hc += ci);
                }
            }
            let next = norm(w);
            if !next.is_finite() {
                // no basis vector j + 1 can be made from it (and the next iteration needs one)
                return Err(progress.breakdown("GMRES", "a Krylov vector is not finite"));
            }
            column[j + 1] = next;
            if next > 0.0 {
                if basis.len() == j + 1 {
                    basis.push(space.take(b.len())?);
                }
                let v = &mut basis[j + 1];
                copy(w, v);
                scale(1.0 / next, v);
            }
            for i in 0..j {
                let (hi, hi1) = (column[i], column[i + 1]);
                column[i] = cs[i] * hi + sn[i] * hi1;
                column[i + 1] = -sn[i] * hi + cs[i] * hi1;
            }
            let r = column[j].hypot(column[j + 1]);
            (cs[j], sn[j]) = if r == 0.0 { (1.0, 0.0) } else { (column[j] / r, column[j + 1] / r) };
            column[j] = r;
            column[j + 1] = 0.0;
            g[j + 1] = -sn[j] * g[j];
            g[j] *= cs[j];
            k += 1;
            progress.iterations += 1;
            progress.record(g[j + 1].abs());
            stop.interrupt.check("the GMRES solve")?;
            // lucky breakdown (the space is invariant), the estimate has converged, or it will not in time
            if next == 0.0 || g[j + 1].abs() <= stop.target() || progress.hopeless(stop) {
                break;
            }
        }
        // y = H_k^-1 g_k (upper triangular), then x += M^-1 V_k y
        let mut y = g[..k].to_vec();
        for i in (0..k).rev() {
            let hii = h[i * (restart + 1) + i];
            if hii == 0.0 {
                return Err(progress.breakdown("GMRES", "the Krylov space is singular (A M^-1 is singular)"));
            }
            y[i] /= hii;
            for r in 0..i {
                y[r] -= h[i * (restart + 1) + r] * y[i];
            }
        }
        w.iter_mut().for_each(|v| *v = 0.0);
        for (v, &yi) in basis.iter().zip(&y) {
            axpy(yi, v, w);
        }
        m.apply(w, z);
        axpy(1.0, z, x);
        a.apply(x, w);
        residual_from_product(b, w);
        beta = norm(w);
        progress.restarts += 1;
        if !beta.is_finite() {
            return Err(progress.breakdown("GMRES", "the residual is not finite"));
        }
    }
    Ok(progress)
}
