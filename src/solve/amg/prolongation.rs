//! The smoothed prolongator `P = (I - omega / rho D^-1 A) T` of smoothed aggregation (Vaněk,
//! Mandel & Brezina 1996): `T` injects each aggregate's share of the near-null-space vector
//! `B` (constants on the finest level), and one damped Jacobi step on `A` smooths it, so that
//! the coarse space represents the smooth error the smoother leaves.

use rayon::prelude::*;

use super::aggregation::Aggregates;
use crate::error::SphError;
use crate::solve::iterative::vector;
use crate::sparse::product::{concatenate, RowsOut};
use crate::sparse::{CsrMatrix, CsrRef};

/// Rows per parallel task.
const ROWS_PER_TASK: usize = 1024;

/// Power iterations of the spectral-radius estimate.
const POWER_STEPS: usize = 15;

/// The tentative prolongator's values (`T_i,agg(i) = B_i / ||B_agg||`) and the next level's
/// near-null-space vector (`||B_agg||` per aggregate).
pub(crate) fn tentative(aggregates: &Aggregates, b: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut norm2 = vec![0.0; aggregates.count];
    for (i, g) in aggregates.of_row.iter().enumerate() {
        if let Some(g) = *g {
            norm2[g] += b[i] * b[i];
        }
    }
    let coarse: Vec<f64> = norm2.iter().map(|v| v.sqrt()).collect();
    let t = aggregates
        .of_row
        .iter()
        .zip(b)
        .map(|(g, bi)| g.map_or(0.0, |g| if coarse[g] > 0.0 { bi / coarse[g] } else { 0.0 }))
        .collect();
    (t, coarse)
}

/// `rho(D^-1 A)` estimated by power iteration from a fixed start (deterministic).
pub(crate) fn spectral_radius(a: CsrRef<'_>, inv_diag: &[f64]) -> f64 {
    let n = a.nrows();
    // a start with components along every eigenvector (no symmetry of the lattice to hide one)
    let mut v: Vec<f64> = (0..n).map(|i| 1.0 + ((i * 2654435761) % 1000) as f64 / 1000.0).collect();
    let mut w = vec![0.0; n];
    let mut rho = 0.0;
    for _ in 0..POWER_STEPS {
        let norm = vector::norm(&v);
        if norm == 0.0 || !norm.is_finite() {
            break;
        }
        vector::scale(1.0 / norm, &mut v);
        crate::solve::iterative::csr_product(a.indptr, a.indices, a.data, &v, &mut w);
        w.iter_mut().zip(inv_diag).for_each(|(w, d)| *w *= d);
        rho = vector::norm(&w);
        std::mem::swap(&mut v, &mut w);
    }
    rho
}

/// `P = T - (omega / rho) D^-1 A T`, canonical, `n x aggregates.count`.
pub(crate) fn smoothed(
    a: CsrRef<'_>,
    inv_diag: &[f64],
    aggregates: &Aggregates,
    t: &[f64],
    weight: f64,
) -> Result<CsrMatrix, SphError> {
    let n = a.nrows();
    let ncols = aggregates.count;
    let blocks = n.div_ceil(ROWS_PER_TASK);
    let scratch = || (vec![usize::MAX; ncols], vec![0.0f64; ncols], Vec::<usize>::new());
    let parts: Vec<RowsOut> = (0..blocks)
        .into_par_iter()
        .map_init(scratch, |(marker, acc, cols), block| {
            let rows = block * ROWS_PER_TASK..((block + 1) * ROWS_PER_TASK).min(n);
            let (mut lengths, mut idx, mut val) = (Vec::with_capacity(rows.len()), Vec::new(), Vec::new());
            for i in rows {
                cols.clear();
                let mut add = |j: usize, v: f64| {
                    if marker[j] != i {
                        marker[j] = i;
                        acc[j] = v;
                        cols.push(j);
                    } else {
                        acc[j] += v;
                    }
                };
                if let Some(g) = aggregates.of_row[i] {
                    add(g, t[i]);
                }
                let s = -weight * inv_diag[i];
                for p in a.indptr[i]..a.indptr[i + 1] {
                    let j = a.indices[p];
                    if let Some(g) = aggregates.of_row[j] {
                        add(g, s * a.data[p] * t[j]);
                    }
                }
                cols.sort_unstable();
                idx.extend_from_slice(cols);
                val.extend(cols.iter().map(|&j| acc[j]));
                lengths.push(cols.len());
            }
            (lengths, idx, val)
        })
        .collect();
    concatenate(ncols, n, parts)
}
