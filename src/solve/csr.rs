//! The input matrix: a square sparse matrix in compressed sparse row (CSR) form, and its
//! conversion to the compressed sparse column (CSC) form faer factorises.
//!
//! CSR is what the operator assembly produces (one row per particle). Column indices within a
//! row may be unsorted and may repeat; repeated entries are summed, as in scipy.sparse.
//!
//! ```
//! use sphkit::solve::CsrMatrix;
//! // [[2, -1], [-1, 2]]
//! let indptr = [0, 2, 4];
//! let indices = [0, 1, 0, 1];
//! let data = [2.0, -1.0, -1.0, 2.0];
//! let a = CsrMatrix::try_new(2, &indptr, &indices, &data).unwrap();
//! assert_eq!(a.nnz(), 4);
//! assert_eq!(a.norm_1(), 3.0);
//! ```

use crate::error::SphError;

/// A borrowed, validated square CSR matrix of order `n`.
///
/// Row `i` holds the entries `data[indptr[i]..indptr[i + 1]]` in the columns
/// `indices[indptr[i]..indptr[i + 1]]`.
#[derive(Clone, Copy, Debug)]
pub struct CsrMatrix<'a> {
    n: usize,
    indptr: &'a [usize],
    indices: &'a [usize],
    data: &'a [f64],
}

impl<'a> CsrMatrix<'a> {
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
        if let Some(p) = indices.iter().position(|&j| j >= n) {
            return Err(SphError::invalid(
                "indices",
                format!("column index {} at position {p} is out of range for n = {n}", indices[p]),
            ));
        }
        if let Some(p) = data.iter().position(|v| !v.is_finite()) {
            let row = indptr.partition_point(|&q| q <= p) - 1;
            return Err(SphError::invalid(
                "data",
                format!("matrix entry ({row}, {}) is {}: every entry must be finite", indices[p], data[p]),
            ));
        }
        Ok(CsrMatrix { n, indptr, indices, data })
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
        let csc = CscMatrix::from_csr(self);
        csc.norm_1()
    }

    /// The infinity norm `max_i sum_j |a_ij|` (largest absolute row sum), duplicates summed first.
    pub fn norm_inf(&self) -> f64 {
        let csc = CscMatrix::from_csr(self);
        csc.norm_inf()
    }
}

/// Converts signed indices (numpy's int64) to `usize`, rejecting negative values.
pub fn indices_from_i64(values: &[i64], argument: &'static str) -> Result<Vec<usize>, SphError> {
    let mut out = Vec::new();
    out.try_reserve_exact(values.len())
        .map_err(|_| SphError::OutOfMemory { what: format!("{} {argument} entries", values.len()) })?;
    for (p, &v) in values.iter().enumerate() {
        match usize::try_from(v) {
            Ok(u) => out.push(u),
            Err(_) => return Err(SphError::invalid(argument, format!("entry {p} is {v}: must be >= 0"))),
        }
    }
    Ok(out)
}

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
    pub fn from_csr(a: &CsrMatrix<'_>) -> CscMatrix {
        let n = a.n;
        let nnz = a.nnz();
        let mut count = vec![0usize; n + 1];
        for &j in a.indices {
            count[j + 1] += 1;
        }
        for j in 0..n {
            count[j + 1] += count[j];
        }
        // Rows come out non-decreasing within each column because rows are visited in order.
        let canonical = (0..n).all(|i| a.indices[a.indptr[i]..a.indptr[i + 1]].windows(2).all(|w| w[0] < w[1]));
        if canonical {
            // Fast path (scipy's canonical form, the usual assembly output): no duplicates, so
            // every CSR entry gets its own CSC slot and no merge pass is needed.
            let mut next = count.clone();
            let mut row_idx = vec![0usize; nnz];
            let mut values = vec![0.0; nnz];
            let mut csr_to_csc = vec![0usize; nnz];
            for i in 0..n {
                for p in a.indptr[i]..a.indptr[i + 1] {
                    let slot = &mut next[a.indices[p]];
                    row_idx[*slot] = i;
                    values[*slot] = a.data[p];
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
            for p in a.indptr[i]..a.indptr[i + 1] {
                let j = a.indices[p];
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
        csc.set_values(a.data);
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

    /// `y = A x`.
    pub fn matvec(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for (j, &xj) in x.iter().enumerate().take(self.n) {
            if xj == 0.0 {
                continue;
            }
            for q in self.col_ptr[j]..self.col_ptr[j + 1] {
                y[self.row_idx[q]] += self.values[q] * xj;
            }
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
        let a = CsrMatrix::try_new(2, &indptr, &indices, &data).unwrap();
        let c = CscMatrix::from_csr(&a);
        assert_eq!(c.col_ptr, vec![0, 2, 4]);
        assert_eq!(c.row_idx, vec![0, 1, 0, 1]);
        assert_eq!(c.values, vec![4.0, 5.0, 2.0, 4.0]);
        assert_eq!(c.get(0, 0), 4.0);
        assert_eq!(a.norm_1(), 9.0);
        assert_eq!(a.norm_inf(), 9.0);
        let mut y = [0.0; 2];
        a.matvec(&[1.0, 1.0], &mut y);
        assert_eq!(y, [6.0, 9.0]);
        c.matvec(&[1.0, 1.0], &mut y);
        assert_eq!(y, [6.0, 9.0]);
    }

    #[test]
    fn bad_structure_is_rejected() {
        let data = [1.0, 1.0];
        assert!(CsrMatrix::try_new(2, &[0, 1], &[0], &data[..1]).is_err());
        assert!(CsrMatrix::try_new(2, &[0, 2, 1], &[0, 1], &data).is_err());
        assert!(CsrMatrix::try_new(2, &[0, 1, 2], &[0, 2], &data).is_err());
        assert!(CsrMatrix::try_new(2, &[0, 1, 2], &[0, 1], &[1.0, f64::NAN]).is_err());
        assert!(CsrMatrix::try_new(0, &[0], &[], &[]).is_err());
        assert!(indices_from_i64(&[0, -1], "indices").is_err());
    }
}
