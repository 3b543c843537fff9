//! The compressed-sparse-column copy of a [`SquareView`] that faer factorises.

// Compressed-column conversions read clearest with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::sparse::SquareView;

/// A square CSC matrix with sorted, unique row indices per column, plus the map from every
/// CSR position of the matrix it came from to its CSC value slot (so new values on the same
/// pattern are scattered in O(nnz) without re-sorting).
#[derive(Clone, Debug)]
pub(crate) struct CscMatrix {
    pub n: usize,
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
    pub values: Vec<f64>,
    /// `csr_to_csc[p]` is the slot in `values` receiving CSR entry `p`.
    pub csr_to_csc: Vec<usize>,
}

impl CscMatrix {
    /// Transposes the CSR layout by a counting sort over columns, then merges duplicates.
    /// `D a` (`D = diag(scale)`, identity when `None`).
    pub fn from_csr(a: &SquareView<'_>, scale: Option<&[f64]>) -> CscMatrix {
        let n = a.n();
        let (indptr, indices, data) = (a.indptr(), a.indices(), a.data());
        let nnz = a.nnz();
        let mut count = vec![0usize; n + 1];
        for &j in indices {
            count[j + 1] += 1;
        }
        for j in 0..n {
            count[j + 1] += count[j];
        }
        // Rows come out non-decreasing within each column because rows are visited in order.
        let canonical = (0..n).all(|i| indices[indptr[i]..indptr[i + 1]].windows(2).all(|w| w[0] < w[1]));
        if canonical {
            // Fast path (scipy's canonical form, the usual assembly output): no duplicates, so
            // every CSR entry gets its own CSC slot and no merge pass is needed.
            let mut next = count.clone();
            let mut row_idx = vec![0usize; nnz];
            let mut values = vec![0.0; nnz];
            let mut csr_to_csc = vec![0usize; nnz];
            for i in 0..n {
                let d = scale.map_or(1.0, |s| s[i]);
                for p in indptr[i]..indptr[i + 1] {
                    let slot = &mut next[indices[p]];
                    row_idx[*slot] = i;
                    values[*slot] = d * data[p];
                    csr_to_csc[p] = *slot;
                    *slot += 1;
                }
            }
            return CscMatrix { n, col_ptr: count, row_idx, values, csr_to_csc };
        }
        let mut next = count.clone();
        let mut rows = vec![0usize; nnz];
        let mut source = vec![0usize; nnz];
        for i in 0..n {
            for p in indptr[i]..indptr[i + 1] {
                let j = indices[p];
                rows[next[j]] = i;
                source[next[j]] = p;
                next[j] += 1;
            }
        }
        let mut col_ptr = vec![0usize; n + 1];
        let mut row_idx = Vec::with_capacity(nnz);
        let mut csr_to_csc = vec![0usize; nnz];
        for j in 0..n {
            for q in count[j]..count[j + 1] {
                let start = col_ptr[j];
                if row_idx.len() == start || *row_idx.last().unwrap() != rows[q] {
                    row_idx.push(rows[q]);
                }
                csr_to_csc[source[q]] = row_idx.len() - 1;
            }
            col_ptr[j + 1] = row_idx.len();
        }
        let values = vec![0.0; row_idx.len()];
        let mut csc = CscMatrix { n, col_ptr, row_idx, values, csr_to_csc };
        csc.set_values(data);
        if let Some(s) = scale {
            csc.values.iter_mut().zip(&csc.row_idx).for_each(|(v, &i)| *v *= s[i]);
        }
        csc
    }

    /// Scatters new CSR values (same pattern as the one this was built from), summing duplicates.
    pub fn set_values(&mut self, data: &[f64]) {
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for (&slot, &v) in self.csr_to_csc.iter().zip(data) {
            self.values[slot] += v;
        }
    }

    pub fn as_faer(&self) -> faer::sparse::SparseColMatRef<'_, usize, f64> {
        // The invariants hold by construction (sorted, unique, in range); checked once here.
        let symbolic =
            faer::sparse::SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx);
        faer::sparse::SparseColMatRef::new(symbolic, &self.values)
    }

    /// Largest absolute column sum.
    pub fn norm_1(&self) -> f64 {
        (0..self.n)
            .map(|j| self.values[self.col_ptr[j]..self.col_ptr[j + 1]].iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// Largest absolute row sum.
    pub fn norm_inf(&self) -> f64 {
        let mut rows = vec![0.0; self.n];
        for (&i, &v) in self.row_idx.iter().zip(&self.values) {
            rows[i] += v.abs();
        }
        rows.into_iter().fold(0.0, f64::max)
    }

    /// Largest absolute entry.
    pub fn max_abs(&self) -> f64 {
        self.values.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// The value at (i, j), zero if not stored.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let range = self.col_ptr[j]..self.col_ptr[j + 1];
        match self.row_idx[range.clone()].binary_search(&i) {
            Ok(q) => self.values[range.start + q],
            Err(_) => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_are_summed_and_rows_sorted() {
        // row 0: (0, 1.0), (1, 2.0), (0, 3.0); row 1: (1, 4.0), (0, 5.0)
        let indptr = [0, 3, 5];
        let indices = [0, 1, 0, 1, 0];
        let data = [1.0, 2.0, 3.0, 4.0, 5.0];
        let a = SquareView::try_new(2, &indptr, &indices, &data).unwrap();
        let c = CscMatrix::from_csr(&a, None);
        assert_eq!(c.col_ptr, vec![0, 2, 4]);
        assert_eq!(c.row_idx, vec![0, 1, 0, 1]);
        assert_eq!(c.values, vec![4.0, 5.0, 2.0, 4.0]);
        assert_eq!(c.get(0, 0), 4.0);
        assert_eq!(a.norm_1(), 9.0);
        assert_eq!(a.norm_inf(), 9.0);
        let mut y = [0.0; 2];
        a.matvec(&[1.0, 1.0], &mut y);
        assert_eq!(y, [6.0, 9.0]);
    }

    #[test]
    fn bad_structure_is_rejected() {
        let data = [1.0, 1.0];
        assert!(SquareView::try_new(2, &[0, 1], &[0], &data[..1]).is_err());
        assert!(SquareView::try_new(2, &[0, 2, 1], &[0, 1], &data).is_err());
        assert!(SquareView::try_new(2, &[0, 1, 2], &[0, 2], &data).is_err());
        assert!(SquareView::try_new(2, &[0, 1, 2], &[0, 1], &[1.0, f64::NAN]).is_err());
        assert!(SquareView::try_new(0, &[0], &[], &[]).is_err());
    }
}
