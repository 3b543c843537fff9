//! A plain compressed-sparse-row matrix: what the operator assembly produces. The solvers take
//! the borrowed, validated square view [`crate::solve::CsrMatrix`]; [`CsrMatrix::as_square`]
//! makes one without copying.
//!
//! ```
//! use sphkit::solve::{solve, SolveOptions};
//! use sphkit::sparse::CsrMatrix;
//! // [[2, -1], [-1, 2]] x = [1, 1]  =>  x = [1, 1]
//! let mut a = CsrMatrix::with_pattern(2, vec![0, 2, 4], vec![0, 1, 0, 1]);
//! a.data.copy_from_slice(&[2.0, -1.0, -1.0, 2.0]);
//! let report = solve(&a.as_square().unwrap(), &[1.0, 1.0], 1, &SolveOptions::default()).unwrap();
//! assert!(report.solution.iter().all(|x| (x - 1.0).abs() < 1e-14));
//! ```

use crate::error::SphError;

/// CSR matrix with `usize` indices; row `i` holds `indices[indptr[i]..indptr[i + 1]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct CsrMatrix {
    pub nrows: usize,
    pub ncols: usize,
    pub indptr: Vec<usize>,
    pub indices: Vec<usize>,
    pub data: Vec<f64>,
}

impl CsrMatrix {
    /// A matrix with the given pattern and zero values.
    pub fn with_pattern(ncols: usize, indptr: Vec<usize>, indices: Vec<usize>) -> CsrMatrix {
        let data = vec![0.0; indices.len()];
        CsrMatrix { nrows: indptr.len() - 1, ncols, indptr, indices, data }
    }

    /// `(columns, values)` of row `i`.
    pub fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let span = self.indptr[i]..self.indptr[i + 1];
        (&self.indices[span.clone()], &self.data[span])
    }

    /// y = A x.
    pub fn matvec(&self, x: &[f64]) -> Vec<f64> {
        (0..self.nrows)
            .map(|i| {
                let (cols, vals) = self.row(i);
                cols.iter().zip(vals).map(|(&j, &v)| v * x[j]).sum()
            })
            .collect()
    }

    /// This matrix as the validated square view the solvers take (no copy).
    ///
    /// Errors: `InvalidArgument` when it is not square, else as
    /// [`crate::solve::CsrMatrix::try_new`].
    pub fn as_square(&self) -> Result<crate::solve::CsrMatrix<'_>, SphError> {
        if self.nrows != self.ncols {
            return Err(SphError::invalid("matrix", format!("must be square, got {} x {}", self.nrows, self.ncols)));
        }
        crate::solve::CsrMatrix::try_new(self.nrows, &self.indptr, &self.indices, &self.data)
    }

    /// Disjoint mutable value slices, one per row, for filling rows in parallel.
    pub fn rows_mut(&mut self) -> Vec<&mut [f64]> {
        split_rows_mut(&mut self.data, &self.indptr, 1)
    }
}

/// Split `data` (holding `width` values per stored entry) into one mutable slice per CSR row.
pub fn split_rows_mut<'a>(data: &'a mut [f64], indptr: &[usize], width: usize) -> Vec<&'a mut [f64]> {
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
    use super::CsrMatrix;
    use crate::error::SphError;

    #[test]
    fn as_square_checks_the_shape_and_the_entries() {
        let rect = CsrMatrix::with_pattern(3, vec![0, 1, 2], vec![0, 2]);
        assert!(matches!(rect.as_square(), Err(SphError::InvalidArgument { argument: "matrix", .. })));
        let mut a = CsrMatrix::with_pattern(2, vec![0, 1, 2], vec![0, 1]);
        assert_eq!(a.as_square().unwrap().nnz(), 2);
        a.data[1] = f64::NAN;
        assert!(a.as_square().is_err());
    }
}
