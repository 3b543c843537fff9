//! Products and transposes of CSR matrices, for the Galerkin operators of multigrid.
//!
//! [`multiply`] is Gustavson's row-by-row product, in parallel over fixed blocks of rows; each
//! entry sums its terms in the order the operands store them, so the result does not depend on
//! the number of threads.

use std::sync::Arc;

use rayon::prelude::*;

use super::{split_rows_mut, CsrMatrix, Pattern, SquareView};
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

impl<'a> CsrRef<'a> {
    /// Checks the structure and values and wraps them (no copy).
    ///
    /// Errors (all `InvalidArgument`): `indptr` empty, not starting at 0 or decreasing;
    /// `indices` and `data` not of length `indptr[nrows]`; a column index `>= ncols`; a
    /// non-finite entry in `data`.
    pub fn try_new(ncols: usize, indptr: &'a [usize], indices: &'a [usize], data: &'a [f64]) -> Result<Self, SphError> {
        if indptr.is_empty() {
            return Err(SphError::invalid("indptr", "must have one entry more than the matrix has rows, got none"));
        }
        let n = indptr.len() - 1;
        if indptr[0] != 0 {
            return Err(SphError::invalid("indptr", format!("must start at 0, got {}", indptr[0])));
        }
        if let Some(i) = indptr.windows(2).position(|w| w[1] < w[0]) {
            return Err(SphError::invalid(
                "indptr",
                format!("must be non-decreasing, but indptr[{}] > indptr[{}]", i, i + 1),
            ));
        }
        let nnz = indptr[n];
        if indices.len() != nnz || data.len() != nnz {
            return Err(SphError::invalid(
                "indices",
                format!(
                    "indices and data must have indptr[n] = {nnz} entries, got {} and {}",
                    indices.len(),
                    data.len()
                ),
            ));
        }
        // folds without early exit, which vectorise; the position only on failure
        if indices.iter().fold(0, |m, &j| m.max(j)) >= ncols {
            let p = indices.iter().position(|&j| j >= ncols).unwrap();
            return Err(SphError::invalid(
                "indices",
                format!("column index {} at position {p} is out of range for {ncols} columns", indices[p]),
            ));
        }
        if !data.iter().fold(true, |ok, v| ok & v.is_finite()) {
            let p = data.iter().position(|v| !v.is_finite()).unwrap();
            let row = indptr.partition_point(|&q| q <= p) - 1;
            return Err(SphError::invalid(
                "data",
                format!("matrix entry ({row}, {}) is {}: every entry must be finite", indices[p], data[p]),
            ));
        }
        Ok(CsrRef { ncols, indptr, indices, data })
    }

    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.indptr.len() - 1
    }

    /// Stored entries.
    pub fn nnz(&self) -> usize {
        self.indices.len()
    }

    /// How much of each row's l1 norm its entry in column `columns[k]` holds (row k's
    /// diagonal, for an operator whose row k belongs to particle `columns[k]`): `|a[k,
    /// columns[k]]| / sum_j |a[k, j]|`, 0 for an empty row. A stencil row whose diagonal holds
    /// almost nothing is what a multigrid smoother cannot correct.
    ///
    /// Errors: `InvalidArgument` when `columns` has not one entry per row; `OutOfMemory`.
    ///
    /// ```
    /// use sphkit::sparse::CsrRef;
    /// let a = CsrRef::try_new(2, &[0, 2, 3], &[0, 1, 1], &[-3.0, 1.0, 0.0]).unwrap();
    /// assert_eq!(a.diagonal_shares(&[0, 0]).unwrap(), vec![0.75, 0.0]);
    /// ```
    pub fn diagonal_shares(&self, columns: &[usize]) -> Result<Vec<f64>, SphError> {
        if columns.len() != self.nrows() {
            return Err(SphError::invalid(
                "columns",
                format!("must have one entry per row ({}), got {}", self.nrows(), columns.len()),
            ));
        }
        let mut out = try_vec(self.nrows(), "the diagonal shares")?;
        (0..self.nrows())
            .into_par_iter()
            .with_min_len(ROWS_PER_TASK)
            .map(|k| {
                let (lo, hi) = (self.indptr[k], self.indptr[k + 1]);
                let (mut diagonal, mut norm) = (0.0, 0.0);
                for (&j, &v) in self.indices[lo..hi].iter().zip(&self.data[lo..hi]) {
                    norm += v.abs();
                    if j == columns[k] {
                        diagonal += v.abs();
                    }
                }
                if norm > 0.0 {
                    diagonal / norm
                } else {
                    0.0
                }
            })
            .collect_into_vec(&mut out);
        Ok(out)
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

/// One row of a product being summed: Gustavson's dense accumulator over the columns, the
/// columns met in the row so far, and which row last touched each column.
struct Accumulator<'s> {
    marker: &'s mut [usize],
    acc: &'s mut [f64],
    cols: &'s mut Vec<usize>,
    row: usize,
}

impl Accumulator<'_> {
    /// Add `v` to the row's entry in column `j` (its first term sets it).
    #[inline(always)]
    fn add(&mut self, j: usize, v: f64) {
        if self.marker[j] != self.row {
            self.marker[j] = self.row;
            self.acc[j] = v;
            self.cols.push(j);
        } else {
            self.acc[j] += v;
        }
    }
}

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
                let mut row = Accumulator { marker, acc, cols, row: i };
                for p in a.indptr[i]..a.indptr[i + 1] {
                    let (k, av) = (a.indices[p], a.data[p]);
                    for q in b.indptr[k]..b.indptr[k + 1] {
                        row.add(b.indices[q], av * b.data[q]);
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
    let empty = vec![0; r.ncols + 1];
    let base = CsrRef { ncols: r.ncols, indptr: &empty, indices: &[], data: &[] };
    add_weighted_gram(base, 1.0, r, weights, None, interrupt)
}

/// `base + scale G[rows]` in canonical form, with G = `r^T diag(weights) r` (see
/// [`weighted_gram`]) and row k of `G[rows]` row `rows[k]` of G (all rows when `None`): a
/// damped operator in one pass, without G or its rows held apart. Each entry of G sums its
/// terms as [`weighted_gram`] does and is then scaled and added to `base`'s entry, so the
/// result has the bits of that product's rows added to `base` entry by entry.
///
/// Errors: `InvalidArgument` when `weights` has not one entry per row of `r`, `rows` holds
/// a row beyond G's, `base` has not one row per selected row or fewer columns than `r`;
/// `OutOfMemory`; `Interrupted`.
pub fn add_weighted_gram(
    base: CsrRef<'_>,
    scale: f64,
    r: CsrRef<'_>,
    weights: &[f64],
    rows: Option<&[usize]>,
    interrupt: &Interrupt,
) -> Result<CsrMatrix, SphError> {
    if weights.len() != r.nrows() {
        return Err(SphError::invalid("weights", format!("needs one per row ({}), got {}", r.nrows(), weights.len())));
    }
    if let Some(bad) = rows.and_then(|rows| rows.iter().find(|&&t| t >= r.ncols)) {
        return Err(SphError::invalid("rows", format!("row {bad} is beyond the Gram matrix's {} rows", r.ncols)));
    }
    let nrows = rows.map_or(r.ncols, <[usize]>::len);
    if base.nrows() != nrows || base.ncols < r.ncols {
        return Err(SphError::invalid(
            "base",
            format!(
                "is {} x {}, but the selected rows of the Gram matrix are {nrows} x {}",
                base.nrows(),
                base.ncols,
                r.ncols
            ),
        ));
    }
    let mut scaled = try_vec(r.nnz(), "a weighted Gram matrix")?;
    for (row, &w) in r.indptr.windows(2).zip(weights) {
        scaled.extend(r.data[row[0]..row[1]].iter().map(|v| v * w));
    }
    let rt = transpose(r)?;
    let rt = rt.csr();
    interrupt.check(WHAT)?;
    let ncols = base.ncols;
    // every term of row k: the Gram entries first (each summed as `multiply` sums), then base's
    let terms = |k: usize, row: &mut Accumulator<'_>| {
        let t = rows.map_or(k, |rows| rows[k]);
        for p in rt.indptr[t]..rt.indptr[t + 1] {
            let (i, av) = (rt.indices[p], rt.data[p]);
            let span = r.indptr[i]..r.indptr[i + 1];
            for (&j, &v) in r.indices[span.clone()].iter().zip(&scaled[span]) {
                row.add(j, av * v);
            }
        }
        for &j in row.cols.iter() {
            row.acc[j] *= scale;
        }
        for p in base.indptr[k]..base.indptr[k + 1] {
            row.add(base.indices[p], base.data[p]);
        }
    };
    // two passes, counting and then filling, so that the result is the only copy of itself: a
    // damped operator's rows hold several times a plain one's entries
    let scratch = || (vec![usize::MAX; ncols], vec![0.0f64; ncols], Vec::<usize>::new());
    let blocks: Vec<std::ops::Range<usize>> =
        (0..nrows.div_ceil(ROWS_PER_TASK)).map(|b| b * ROWS_PER_TASK..((b + 1) * ROWS_PER_TASK).min(nrows)).collect();
    let counts: Vec<Result<Vec<usize>, SphError>> = blocks
        .par_iter()
        .map_init(scratch, |(marker, acc, cols), span| {
            interrupt.check(WHAT)?;
            let mut lengths = try_vec(span.len(), "a sparse product")?;
            for k in span.clone() {
                cols.clear();
                terms(k, &mut Accumulator { marker, acc, cols, row: k });
                lengths.push(cols.len());
            }
            Ok(lengths)
        })
        .collect();
    let mut indptr = try_vec(nrows + 1, "a product's row pointers")?;
    indptr.push(0);
    for lengths in counts {
        for l in lengths? {
            indptr.push(indptr.last().unwrap() + l);
        }
    }
    let nnz = indptr[nrows];
    let mut indices = try_filled(nnz, 0usize, "a product's columns")?;
    let mut data = try_filled(nnz, 0.0, "a product's values")?;
    let bounds: Vec<usize> = blocks.iter().map(|span| indptr[span.start]).chain([nnz]).collect();
    let filled: Vec<Result<(), SphError>> = split_rows_mut(&mut indices, &bounds, 1)
        .into_par_iter()
        .zip(split_rows_mut(&mut data, &bounds, 1))
        .zip(&blocks)
        .map_init(scratch, |(marker, acc, cols), ((idx, val), span)| {
            interrupt.check(WHAT)?;
            let mut at = 0;
            for k in span.clone() {
                cols.clear();
                terms(k, &mut Accumulator { marker, acc, cols, row: k });
                cols.sort_unstable();
                idx[at..at + cols.len()].copy_from_slice(cols);
                for (v, &j) in val[at..at + cols.len()].iter_mut().zip(cols.iter()) {
                    *v = acc[j];
                }
                at += cols.len();
            }
            Ok(())
        })
        .collect();
    filled.into_iter().collect::<Result<(), SphError>>()?;
    CsrMatrix::new(Arc::new(Pattern::from_canonical(ncols, indptr, indices)), data)
}

/// What an interrupted product reports.
const WHAT: &str = "a sparse product";

fn oom(n: usize) -> SphError {
    SphError::OutOfMemory { what: format!("a sparse product ({n} more entries)") }
}

/// One matrix from consecutive blocks of rows.
///
/// The first block's arrays grow to the whole (a reallocation the allocator may do in place)
/// and each later block is freed once copied, so the peak is about one copy of the result,
/// not two.
pub(crate) fn concatenate(ncols: usize, nrows: usize, parts: Vec<RowsOut>) -> Result<CsrMatrix, SphError> {
    let nnz: usize = parts.iter().map(|p| p.1.len()).sum();
    let mut indptr = try_vec(nrows + 1, "a product's row pointers")?;
    indptr.push(0);
    let mut parts = parts.into_iter();
    let (mut indices, mut data) = match parts.next() {
        Some((lengths, idx, val)) => {
            for l in lengths {
                indptr.push(indptr.last().unwrap() + l);
            }
            (idx, val)
        }
        None => (Vec::new(), Vec::new()),
    };
    indices.try_reserve_exact(nnz - indices.len()).map_err(|_| oom(nnz))?;
    data.try_reserve_exact(nnz - data.len()).map_err(|_| oom(nnz))?;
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

    #[test]
    fn a_gram_added_to_a_base_equals_the_sum_of_its_rows() {
        let r = sample(300, 40, 3);
        let weights: Vec<f64> = (0..300).map(|i| 0.5 - (i % 5) as f64).collect();
        let g = weighted_gram(r.csr(), &weights, &NEVER).unwrap();
        let rows = [7, 0, 39, 7, 12];
        // a base with one column beyond the Gram's (a ghost) and an unsorted, repeated row
        let base = CsrMatrix::from_unsorted(
            41,
            vec![0, 2, 2, 5, 6, 8],
            vec![40, 3, 1, 0, 1, 7, 39, 2],
            vec![1.5, -2.0, 0.25, 3.0, 0.75, -1.0, 4.0, 0.5],
        )
        .unwrap();
        let scale = -0.3;
        let sum = add_weighted_gram(base.csr(), scale, r.csr(), &weights, Some(&rows), &NEVER).unwrap();
        let (dg, db, ds) = (dense(g.csr()), dense(base.csr()), dense(sum.csr()));
        for (k, &t) in rows.iter().enumerate() {
            for j in 0..41 {
                let gram = if j < 40 { dg[t][j] } else { 0.0 };
                // each entry: the Gram's, scaled, plus the base's, in that order of rounding
                assert_eq!(
                    ds[k][j],
                    if db[k][j] == 0.0 { scale * gram } else { scale * gram + db[k][j] },
                    "({k}, {j})"
                );
            }
        }
        // canonical: ascending columns in each row
        let (indptr, indices) = (sum.pattern().indptr(), sum.pattern().indices());
        assert!(indptr.windows(2).all(|w| indices[w[0]..w[1]].windows(2).all(|c| c[0] < c[1])));
        let on = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| add_weighted_gram(base.csr(), scale, r.csr(), &weights, Some(&rows), &NEVER).unwrap())
        };
        assert_eq!(on(1), on(3));
        let invalid = |e| matches!(e, Err(SphError::InvalidArgument { .. }));
        assert!(invalid(add_weighted_gram(base.csr(), scale, r.csr(), &weights, Some(&[40]), &NEVER)));
        assert!(invalid(add_weighted_gram(base.csr(), scale, r.csr(), &weights, Some(&rows[..4]), &NEVER)));
        assert!(invalid(add_weighted_gram(base.csr(), scale, r.csr(), &weights, None, &NEVER)));
    }
}
