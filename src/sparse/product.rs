//! Products and transposes of CSR matrices, for the Galerkin operators of multigrid.
//!
//! [`multiply`] is Gustavson's row-by-row product, in parallel over fixed blocks of rows; each
//! entry sums its terms in the order the operands store them, so the result does not depend on
//! the number of threads.

use std::sync::Arc;

use rayon::prelude::*;

use super::{CsrMatrix, Pattern, SquareView};
use crate::error::SphError;
use crate::interrupt::Interrupt;
use crate::memory::{try_filled, try_vec};

/// Rows per parallel task of [`multiply`].
const ROWS_PER_TASK: usize = 1024;

/// Borrowed CSR arrays of an `indptr.len() - 1` by `ncols` matrix (columns may be unsorted).
#[derive(Clone, Copy, Debug)]
pub struct CsrRef<'a> {
    /// Number of columns.
    pub ncols: usize,
    /// Row pointers.
    pub indptr: &'a [usize],
    /// Column of each entry.
    pub indices: &'a [usize],
    /// Value of each entry.
    pub data: &'a [f64],
}

impl CsrRef<'_> {
    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.indptr.len() - 1
    }

    /// Stored entries.
    pub fn nnz(&self) -> usize {
        self.indices.len()
    }
}

impl CsrMatrix {
    /// The matrix's arrays, borrowed.
    pub fn csr(&self) -> CsrRef<'_> {
        let p = self.pattern();
        CsrRef { ncols: p.ncols(), indptr: p.indptr(), indices: p.indices(), data: self.data() }
    }
}

impl SquareView<'_> {
    /// The matrix's arrays, borrowed.
    pub fn csr(&self) -> CsrRef<'_> {
        CsrRef { ncols: self.n(), indptr: self.indptr(), indices: self.indices(), data: self.data() }
    }
}

/// One block's rows of a product: lengths, columns, values.
pub(crate) type RowsOut = (Vec<usize>, Vec<usize>, Vec<f64>);

/// `a b` in canonical form (ascending columns; explicit zeros from cancellation are kept),
/// ending early with `Interrupted` once `interrupt` is raised (checked before each block of
/// rows; [`NEVER`](crate::interrupt::NEVER) for none).
///
/// Errors: `InvalidArgument` when `a` has not as many columns as `b` rows; `OutOfMemory`;
/// `Interrupted`.
pub fn multiply(a: CsrRef<'_>, b: CsrRef<'_>, interrupt: &Interrupt) -> Result<CsrMatrix, SphError> {
    if a.ncols != b.nrows() {
        return Err(SphError::invalid("b", format!("a product of {} columns with {} rows", a.ncols, b.nrows())));
    }
    let nrows = a.nrows();
    let blocks = nrows.div_ceil(ROWS_PER_TASK);
    let scratch = || (vec![usize::MAX; b.ncols], vec![0.0f64; b.ncols], Vec::<usize>::new());
    let parts: Vec<Result<RowsOut, SphError>> = (0..blocks)
        .into_par_iter()
        .map_init(scratch, |(marker, acc, cols), block| {
            interrupt.check(WHAT)?;
            let rows = block * ROWS_PER_TASK..((block + 1) * ROWS_PER_TASK).min(nrows);
            let mut lengths = try_vec(rows.len(), "a sparse product")?;
            let (mut idx, mut val) = (Vec::new(), Vec::new());
            for i in rows {
                cols.clear();
                for p in a.indptr[i]..a.indptr[i + 1] {
                    let (k, av) = (a.indices[p], a.data[p]);
                    for q in b.indptr[k]..b.indptr[k + 1] {
                        let j = b.indices[q];
                        if marker[j] != i {
                            marker[j] = i;
                            acc[j] = av * b.data[q];
                            cols.push(j);
                        } else {
                            acc[j] += av * b.data[q];
                        }
                    }
                }
                cols.sort_unstable();
                idx.try_reserve(cols.len()).map_err(|_| oom(cols.len()))?;
                val.try_reserve(cols.len()).map_err(|_| oom(cols.len()))?;
                idx.extend_from_slice(cols);
                val.extend(cols.iter().map(|&j| acc[j]));
                lengths.push(cols.len());
            }
            Ok((lengths, idx, val))
        })
        .collect();
    let mut parts_ok = Vec::with_capacity(parts.len());
    for part in parts {
        parts_ok.push(part?);
    }
    concatenate(b.ncols, nrows, parts_ok)
}

/// `r^T diag(weights) r` (`weights`: one per row of `r`) in canonical form: the Gram matrix
/// of the rows of `r`, each weighted, as the residual damping of the corrected Laplacian takes.
///
/// Errors: `InvalidArgument` (argument `weights`) when `weights` has not one entry per row;
/// `OutOfMemory`; `Interrupted`.
pub fn weighted_gram(r: CsrRef<'_>, weights: &[f64], interrupt: &Interrupt) -> Result<CsrMatrix, SphError> {
    if weights.len() != r.nrows() {
        return Err(SphError::invalid("weights", format!("needs one per row ({}), got {}", r.nrows(), weights.len())));
    }
    let mut scaled = try_vec(r.nnz(), "a weighted Gram matrix")?;
    for (row, &w) in r.indptr.windows(2).zip(weights) {
        scaled.extend(r.data[row[0]..row[1]].iter().map(|v| v * w));
    }
    let rt = transpose(r)?;
    interrupt.check(WHAT)?;
    multiply(rt.csr(), CsrRef { data: &scaled, ..r }, interrupt)
}

/// What an interrupted product reports.
const WHAT: &str = "a sparse product";

fn oom(n: usize) -> SphError {
    SphError::OutOfMemory { what: format!("a sparse product ({n} more entries)") }
}

/// One matrix from consecutive blocks of rows.
pub(crate) fn concatenate(ncols: usize, nrows: usize, parts: Vec<RowsOut>) -> Result<CsrMatrix, SphError> {
    let nnz: usize = parts.iter().map(|p| p.1.len()).sum();
    let mut indptr = try_vec(nrows + 1, "a product's row pointers")?;
    let mut indices = try_vec(nnz, "a product's columns")?;
    let mut data = try_vec(nnz, "a product's values")?;
    indptr.push(0);
    for (lengths, idx, val) in parts {
        for l in lengths {
            indptr.push(indptr.last().unwrap() + l);
        }
        indices.extend_from_slice(&idx);
        data.extend_from_slice(&val);
    }
    CsrMatrix::new(Arc::new(Pattern::from_canonical(ncols, indptr, indices)), data)
}

/// `a^T` in canonical form (repeated entries of `a` stay repeated).
///
/// Errors: `OutOfMemory`.
pub fn transpose(a: CsrRef<'_>) -> Result<CsrMatrix, SphError> {
    let nnz = a.nnz();
    let mut indptr = try_filled(a.ncols + 1, 0usize, "a transpose's row pointers")?;
    for &j in a.indices {
        indptr[j + 1] += 1;
    }
    for j in 0..a.ncols {
        indptr[j + 1] += indptr[j];
    }
    let mut next = indptr[..a.ncols].to_vec();
    let mut indices = try_filled(nnz, 0usize, "a transpose's columns")?;
    let mut data = try_filled(nnz, 0.0, "a transpose's values")?;
    for i in 0..a.nrows() {
        for p in a.indptr[i]..a.indptr[i + 1] {
            let j = a.indices[p];
            indices[next[j]] = i;
            data[next[j]] = a.data[p];
            next[j] += 1;
        }
    }
    let pattern = Pattern::try_new(a.nrows(), indptr, indices)
        .map_err(|_| SphError::invalid("a", "has repeated entries; a transpose of it is not canonical"))?;
    CsrMatrix::new(Arc::new(pattern), data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interrupt::NEVER;

    fn dense(m: CsrRef<'_>) -> Vec<Vec<f64>> {
        let mut d = vec![vec![0.0; m.ncols]; m.nrows()];
        for (i, row) in d.iter_mut().enumerate() {
            for p in m.indptr[i]..m.indptr[i + 1] {
                row[m.indices[p]] += m.data[p];
            }
        }
        d
    }

    fn sample(nrows: usize, ncols: usize, seed: u64) -> CsrMatrix {
        let mut state = seed;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as usize
        };
        let (mut indptr, mut indices, mut data) = (vec![0], vec![], vec![]);
        for _ in 0..nrows {
            let mut cols: Vec<usize> = (0..ncols).filter(|_| next() % 3 == 0).collect();
            cols.dedup();
            for &j in &cols {
                indices.push(j);
                data.push((next() % 1000) as f64 / 100.0 - 5.0);
            }
            indptr.push(indices.len());
        }
        CsrMatrix::from_unsorted(ncols, indptr, indices, data).unwrap()
    }

    #[test]
    fn product_and_transpose_match_dense_algebra() {
        let (a, b) = (sample(2100, 37, 1), sample(37, 53, 2));
        let c = multiply(a.csr(), b.csr(), &NEVER).unwrap();
        let (da, db, dc) = (dense(a.csr()), dense(b.csr()), dense(c.csr()));
        for i in 0..2100 {
            for j in 0..53 {
                let want: f64 = (0..37).map(|k| da[i][k] * db[k][j]).sum();
                assert!((dc[i][j] - want).abs() <= 1e-12 * want.abs().max(1.0));
            }
        }
        let t = transpose(a.csr()).unwrap();
        let dt = dense(t.csr());
        for i in 0..2100 {
            for j in 0..37 {
                assert_eq!(dt[j][i], da[i][j]);
            }
        }
        // the same bits on any number of threads
        let on = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| multiply(a.csr(), b.csr(), &NEVER).unwrap())
        };
        assert_eq!(on(1), on(3));
        let raised = Interrupt::new();
        raised.raise();
        assert!(matches!(multiply(a.csr(), b.csr(), &raised), Err(SphError::Interrupted { .. })));
    }

    #[test]
    fn weighted_gram_matches_dense_algebra_and_stops_when_interrupted() {
        let r = sample(300, 40, 3);
        let weights: Vec<f64> = (0..300).map(|i| 0.5 + (i % 7) as f64).collect();
        let g = weighted_gram(r.csr(), &weights, &NEVER).unwrap();
        let (dr, dg) = (dense(r.csr()), dense(g.csr()));
        for i in 0..40 {
            for j in 0..40 {
                let want: f64 = (0..300).map(|k| dr[k][i] * weights[k] * dr[k][j]).sum();
                assert!((dg[i][j] - want).abs() <= 1e-12 * want.abs().max(1.0));
            }
        }
        assert!(matches!(weighted_gram(r.csr(), &weights[1..], &NEVER), Err(SphError::InvalidArgument { .. })));
        let raised = Interrupt::new();
        raised.raise();
        assert!(matches!(weighted_gram(r.csr(), &weights, &raised), Err(SphError::Interrupted { .. })));
    }
}
