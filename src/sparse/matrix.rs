//! [`CsrMatrix`]: an owned matrix on a shared, canonical [`Pattern`].

use std::sync::Arc;

use rayon::prelude::*;

use super::pattern::check_indptr;
use super::{Pattern, SquareView};
use crate::error::SphError;
use crate::memory::try_vec;

/// Rows per parallel task in the row-wise loops below.
const ROWS_PER_TASK: usize = 2048;

/// A sparse matrix: a [`Pattern`], shared (operators assembled on one neighbour list share
/// it), and one value per stored entry.
///
/// ```
/// use std::sync::Arc;
/// use sphkit::sparse::{CsrMatrix, Pattern};
/// let pattern = Arc::new(Pattern::try_new(2, vec![0, 2, 3], vec![0, 1, 1]).unwrap());
/// let a = CsrMatrix::new(pattern.clone(), vec![2.0, -1.0, 3.0]).unwrap();
/// let mut y = [0.0; 2];
/// a.matvec(&[1.0, 1.0], &mut y);
/// assert_eq!(y, [1.0, 3.0]);
/// assert!(Arc::ptr_eq(a.pattern(), &pattern)); // no copy of the structure
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct CsrMatrix {
    pattern: Arc<Pattern>,
    data: Vec<f64>,
}

impl CsrMatrix {
    /// The matrix with `data[p]` at the `p`-th entry of `pattern`.
    ///
    /// Errors: `InvalidArgument` (argument `data`) unless there is one value per entry.
    pub fn new(pattern: Arc<Pattern>, data: Vec<f64>) -> Result<CsrMatrix, SphError> {
        if data.len() != pattern.nnz() {
            return Err(SphError::invalid(
                "data",
                format!("has {} values for a pattern of {} entries", data.len(), pattern.nnz()),
            ));
        }
        Ok(CsrMatrix { pattern, data })
    }

    /// Zeros on `pattern`.
    pub fn zeros(pattern: Arc<Pattern>) -> Result<CsrMatrix, SphError> {
        let data = crate::memory::try_zeros(pattern.nnz(), "matrix values")?;
        Ok(CsrMatrix { pattern, data })
    }

    /// The `n x n` identity.
    pub fn identity(n: usize) -> CsrMatrix {
        CsrMatrix { pattern: Arc::new(Pattern::identity(n)), data: vec![1.0; n] }
    }

    /// A matrix from CSR arrays in any order: columns within a row may be unsorted or repeat
    /// (repeats are summed, as in scipy.sparse). Canonical input is only checked.
    ///
    /// Errors: `InvalidArgument` for an invalid `indptr`, a column `>= ncols` (argument
    /// `indices`) or a length mismatch (`data`); `OutOfMemory`.
    pub fn from_unsorted(
        ncols: usize,
        indptr: Vec<usize>,
        indices: Vec<usize>,
        data: Vec<f64>,
    ) -> Result<CsrMatrix, SphError> {
        check_indptr(&indptr, indices.len())?;
        if data.len() != indices.len() {
            return Err(SphError::invalid(
                "data",
                format!("has {} values for {} column indices", data.len(), indices.len()),
            ));
        }
        if let Some(p) = indices.iter().position(|&j| j >= ncols) {
            return Err(SphError::invalid(
                "indices",
                format!("column index {} at position {p} is out of range for {ncols} columns", indices[p]),
            ));
        }
        let nrows = indptr.len() - 1;
        let (mut indices, mut data) = (indices, data);
        // Sort each row in place (in parallel), and count the repeats it holds.
        let cols = split_rows_mut(&mut indices, &indptr, 1);
        let vals = split_rows_mut(&mut data, &indptr, 1);
        let repeats: usize = cols
            .into_par_iter()
            .zip(vals)
            .with_min_len(ROWS_PER_TASK)
            .map_init(Vec::<(usize, f64)>::new, |row, (cols, vals)| {
                if cols.windows(2).all(|w| w[0] < w[1]) {
                    return 0;
                }
                row.clear();
                row.extend(cols.iter().copied().zip(vals.iter().copied()));
                row.sort_by_key(|&(j, _)| j);
                for (k, &(j, v)) in row.iter().enumerate() {
                    (cols[k], vals[k]) = (j, v);
                }
                cols.windows(2).filter(|w| w[0] == w[1]).count()
            })
            .sum();
        if repeats == 0 {
            return Ok(CsrMatrix { pattern: Arc::new(Pattern::from_canonical(ncols, indptr, indices)), data });
        }
        // Merge the repeats (sorted rows: they are adjacent), compacting in one pass.
        let (mut out_ptr, mut write) = (try_vec(nrows + 1, "a row pointer")?, 0);
        out_ptr.push(0);
        for i in 0..nrows {
            let row_start = write;
            for p in indptr[i]..indptr[i + 1] {
                if write > row_start && indices[write - 1] == indices[p] {
                    data[write - 1] += data[p];
                } else {
                    (indices[write], data[write]) = (indices[p], data[p]);
                    write += 1;
                }
            }
            out_ptr.push(write);
        }
        indices.truncate(write);
        data.truncate(write);
        Ok(CsrMatrix { pattern: Arc::new(Pattern::from_canonical(ncols, out_ptr, indices)), data })
    }

    /// The structure, shared with every matrix assembled on it.
    pub fn pattern(&self) -> &Arc<Pattern> {
        &self.pattern
    }

    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.pattern.nrows()
    }

    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.pattern.ncols()
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.data.len()
    }

    /// The value of every stored entry, row after row.
    pub fn data(&self) -> &[f64] {
        &self.data
    }

    /// The values, to change in place (the pattern stays).
    pub fn data_mut(&mut self) -> &mut [f64] {
        &mut self.data
    }

    /// `(columns, values)` of row `i`.
    #[inline]
    pub fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let span = self.pattern.span(i);
        (&self.pattern.indices()[span.clone()], &self.data[span])
    }

    /// The pattern and the values.
    pub fn into_parts(self) -> (Arc<Pattern>, Vec<f64>) {
        (self.pattern, self.data)
    }

    /// This matrix as the validated square view the solvers take (no copy).
    ///
    /// Errors: `InvalidArgument` when it is not square or has a non-finite entry.
    pub fn as_square(&self) -> Result<SquareView<'_>, SphError> {
        if self.nrows() != self.ncols() {
            return Err(SphError::invalid(
                "matrix",
                format!("must be square, got {} x {}", self.nrows(), self.ncols()),
            ));
        }
        SquareView::try_new(self.nrows(), self.pattern.indptr(), self.pattern.indices(), &self.data)
    }

    /// `y = A x`, in parallel over blocks of rows.
    ///
    /// # Panics
    /// If `x` does not have `ncols` entries or `y` `nrows`.
    pub fn matvec(&self, x: &[f64], y: &mut [f64]) {
        assert!(x.len() == self.ncols() && y.len() == self.nrows(), "matvec: wrong vector lengths");
        y.par_iter_mut().enumerate().with_min_len(ROWS_PER_TASK).for_each(|(i, yi)| {
            let (cols, vals) = self.row(i);
            *yi = cols.iter().zip(vals).map(|(&j, &v)| v * x[j]).sum();
        });
    }

    /// Multiply row `i` by `scale[i]`.
    ///
    /// # Panics
    /// If `scale` does not have `nrows` entries.
    pub fn scale_rows(&mut self, scale: &[f64]) {
        assert_eq!(scale.len(), self.nrows(), "scale_rows: one factor per row");
        let indptr = self.pattern.indptr();
        split_rows_mut(&mut self.data, indptr, 1)
            .into_par_iter()
            .zip(scale)
            .with_min_len(ROWS_PER_TASK)
            .for_each(|(row, &s)| row.iter_mut().for_each(|v| *v *= s));
    }

    /// `self += alpha * other`, for a matrix on the same pattern (the same shared pattern, or
    /// an equal one).
    ///
    /// Errors: `InvalidArgument` (argument `other`) when the patterns differ.
    pub fn add_scaled(&mut self, alpha: f64, other: &CsrMatrix) -> Result<(), SphError> {
        if !Arc::ptr_eq(&self.pattern, &other.pattern) && self.pattern != other.pattern {
            return Err(SphError::invalid("other", "must have the same sparsity pattern"));
        }
        self.data.par_iter_mut().zip(&other.data).with_min_len(1 << 14).for_each(|(a, &b)| *a += alpha * b);
        Ok(())
    }

    /// The largest absolute value in each row (0 for an empty row).
    pub fn row_max_abs(&self) -> Vec<f64> {
        (0..self.nrows())
            .into_par_iter()
            .with_min_len(ROWS_PER_TASK)
            .map(|i| self.row(i).1.iter().fold(0.0f64, |m, v| m.max(v.abs())))
            .collect()
    }
}

/// Split `data` (holding `width` values per stored entry: values, column indices, ...) into one
/// mutable slice per CSR row, for filling rows in parallel.
pub fn split_rows_mut<'a, T>(data: &'a mut [T], indptr: &[usize], width: usize) -> Vec<&'a mut [T]> {
    let mut rest = data;
    let mut rows = Vec::with_capacity(indptr.len().saturating_sub(1));
    for w in indptr.windows(2) {
        let (row, tail) = rest.split_at_mut((w[1] - w[0]) * width);
        rows.push(row);
        rest = tail;
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unsorted_input_is_sorted_and_repeats_summed() {
        // row 0: (0, 1.0), (1, 2.0), (0, 3.0); row 1: (1, 4.0), (0, 5.0)
        let a = CsrMatrix::from_unsorted(2, vec![0, 3, 5], vec![0, 1, 0, 1, 0], vec![1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!(a.pattern().indices(), &[0, 1, 0, 1]);
        assert_eq!(a.data(), &[4.0, 2.0, 5.0, 4.0]);
        assert!(CsrMatrix::from_unsorted(2, vec![0, 1], vec![2], vec![1.0]).is_err());
        assert!(CsrMatrix::from_unsorted(2, vec![0, 1], vec![1], vec![]).is_err());
    }

    #[test]
    fn row_operations() {
        let mut a = CsrMatrix::from_unsorted(2, vec![0, 2, 3], vec![0, 1, 1], vec![2.0, -4.0, 3.0]).unwrap();
        assert_eq!(a.row_max_abs(), vec![4.0, 3.0]);
        a.scale_rows(&[0.25, 2.0]);
        assert_eq!(a.data(), &[0.5, -1.0, 6.0]);
        let b = a.clone();
        a.add_scaled(-1.0, &b).unwrap();
        assert!(a.data().iter().all(|&v| v == 0.0));
        assert!(a.add_scaled(1.0, &CsrMatrix::identity(2)).is_err());
        let rect = CsrMatrix::zeros(Arc::new(Pattern::try_new(3, vec![0, 1, 2], vec![0, 2]).unwrap())).unwrap();
        assert!(matches!(rect.as_square(), Err(SphError::InvalidArgument { argument: "matrix", .. })));
    }
}
