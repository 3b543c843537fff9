//! [`SquareView`]: a borrowed, validated square CSR matrix, the input of every solve.
//!
//! Column indices within a row may be unsorted and may repeat; repeated entries are summed, as
//! in scipy.sparse. [`super::CsrMatrix::as_square`] makes one from an assembled matrix without
//! copying.
//!
//! ```
//! use sphkit::sparse::SquareView;
//! // [[2, -1], [-1, 2]]
//! let indptr = [0, 2, 4];
//! let indices = [0, 1, 0, 1];
//! let data = [2.0, -1.0, -1.0, 2.0];
//! let a = SquareView::try_new(2, &indptr, &indices, &data).unwrap();
//! assert_eq!(a.nnz(), 4);
//! assert_eq!(a.norm_1(), 3.0);
//! ```

use super::CsrRef;
use crate::error::SphError;

/// A borrowed, validated square CSR matrix of order `n`.
///
/// Row `i` holds the entries `data[indptr[i]..indptr[i + 1]]` in the columns
/// `indices[indptr[i]..indptr[i + 1]]`.
#[derive(Clone, Copy, Debug)]
pub struct SquareView<'a> {
    n: usize,
    indptr: &'a [usize],
    indices: &'a [usize],
    data: &'a [f64],
}

impl<'a> SquareView<'a> {
    /// Checks the structure and values and wraps them (no copy).
    ///
    /// Errors (all `InvalidArgument`): `n == 0`; `indptr` not of length `n + 1`, not starting at
    /// 0 or decreasing; `indices` and `data` not of length `indptr[n]`; a column index `>= n`;
    /// a non-finite entry in `data`.
    pub fn try_new(n: usize, indptr: &'a [usize], indices: &'a [usize], data: &'a [f64]) -> Result<Self, SphError> {
        if n == 0 {
            return Err(SphError::invalid("matrix", "must have at least one row"));
        }
        if indptr.len() != n + 1 {
            return Err(SphError::invalid(
                "indptr",
                format!("must have n + 1 = {} entries, got {}", n + 1, indptr.len()),
            ));
        }
        CsrRef::try_new(n, indptr, indices, data)?;
        Ok(SquareView { n, indptr, indices, data })
    }

    /// A view of arrays that were checked by [`SquareView::try_new`] before (a kept copy).
    pub(crate) fn trusted(n: usize, indptr: &'a [usize], indices: &'a [usize], data: &'a [f64]) -> Self {
        debug_assert!(SquareView::try_new(n, indptr, indices, data).is_ok());
        SquareView { n, indptr, indices, data }
    }

    /// The order of the (square) matrix.
    pub fn n(&self) -> usize {
        self.n
    }
    /// Number of stored entries (duplicates counted separately).
    pub fn nnz(&self) -> usize {
        self.data.len()
    }
    /// Row pointers, length `n + 1`.
    pub fn indptr(&self) -> &'a [usize] {
        self.indptr
    }
    /// Column index of every stored entry.
    pub fn indices(&self) -> &'a [usize] {
        self.indices
    }
    /// Value of every stored entry.
    pub fn data(&self) -> &'a [f64] {
        self.data
    }

    /// Whether every row's columns are strictly ascending (no repeats): scipy's canonical form,
    /// which ILU(0) and multigrid need.
    pub fn is_canonical(&self) -> bool {
        (0..self.n()).all(|i| self.indices[self.indptr[i]..self.indptr[i + 1]].windows(2).all(|w| w[0] < w[1]))
    }

    /// `y = A x`.
    pub fn matvec(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.n);
        assert_eq!(y.len(), self.n);
        for (i, yi) in y.iter_mut().enumerate() {
            let range = self.indptr[i]..self.indptr[i + 1];
            *yi = self.indices[range.clone()].iter().zip(&self.data[range]).map(|(&j, &v)| v * x[j]).sum();
        }
    }

    /// The 1-norm `max_j sum_i |a_ij|` (largest absolute column sum), duplicates summed first.
    pub fn norm_1(&self) -> f64 {
        // |sum of duplicates| <= sum of |duplicates|: sum signed values per (row, col) first.
        crate::solve::csc::CscMatrix::from_csr(self, None).norm_1()
    }

    /// The infinity norm `max_i sum_j |a_ij|` (largest absolute row sum), duplicates summed first.
    pub fn norm_inf(&self) -> f64 {
        crate::solve::csc::CscMatrix::from_csr(self, None).norm_inf()
    }
}
