//! ILU(0): the incomplete LU factorisation with the sparsity of `A` itself (no fill), a cheap
//! preconditioner for small and moderately hard systems. Its triangular solves are sequential.

use super::operator::Preconditioner;
use crate::error::SphError;
use crate::memory::{try_filled, try_vec};
use crate::sparse::SquareView;

/// `L U ~ A` on `A`'s pattern: `L` unit lower (stored below the diagonal), `U` upper.
#[derive(Clone, Debug)]
pub struct Ilu0 {
    indptr: Vec<usize>,
    indices: Vec<usize>,
    values: Vec<f64>,
    /// Position of each row's diagonal entry in `indices`/`values`.
    diag: Vec<usize>,
    /// The smallest `|u_ii| / max_j |a_ij|` over the rows: how close the factorisation came to
    /// a zero pivot (tiny pivots make the triangular solves amplify rounding without bound).
    pivot_ratio: f64,
}

impl Ilu0 {
    /// Factorises `a` (canonical: ascending columns, no repeats).
    ///
    /// Errors: `Singular` for a row that stores no diagonal or meets a zero pivot;
    /// `OutOfMemory`.
    pub fn new(a: &SquareView<'_>) -> Result<Ilu0, SphError> {
        let n = a.n();
        let copy = |from: &[usize]| -> Result<Vec<usize>, SphError> {
            let mut v = try_vec(from.len(), "ILU(0) factors")?;
            v.extend_from_slice(from);
            Ok(v)
        };
        let (indptr, indices) = (copy(a.indptr())?, copy(a.indices())?);
        let mut values = try_vec(a.nnz(), "ILU(0) factors")?;
        values.extend_from_slice(a.data());
        let mut diag = try_vec(n, "ILU(0) diagonal positions")?;
        for i in 0..n {
            let row = &indices[indptr[i]..indptr[i + 1]];
            match row.binary_search(&i) {
                Ok(k) => diag.push(indptr[i] + k),
                Err(_) => return Err(zero_pivot(i)),
            }
        }
        // position of column j in the current row, or usize::MAX
        let mut slot = try_filled(n, usize::MAX, "ILU(0) work")?;
        let mut pivot_ratio = f64::INFINITY;
        for i in 0..n {
            let row_max = values[indptr[i]..indptr[i + 1]].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let span = indptr[i]..indptr[i + 1];
            for p in span.clone() {
                slot[indices[p]] = p;
            }
            for p in indptr[i]..diag[i] {
                let k = indices[p];
                let pivot = values[diag[k]];
                let lik = values[p] / pivot;
                values[p] = lik;
                for q in diag[k] + 1..indptr[k + 1] {
                    let s = slot[indices[q]];
                    if s != usize::MAX {
                        values[s] -= lik * values[q];
                    }
                }
            }
            let d = values[diag[i]];
            if !(d != 0.0 && d.is_finite()) {
                return Err(zero_pivot(i));
            }
            pivot_ratio = pivot_ratio.min(d.abs() / row_max);
            for p in span {
                slot[indices[p]] = usize::MAX;
            }
        }
        Ok(Ilu0 { indptr, indices, values, diag, pivot_ratio })
    }

    /// The smallest pivot over its row's largest entry (see the field).
    pub fn pivot_ratio(&self) -> f64 {
        self.pivot_ratio
    }
}

fn zero_pivot(i: usize) -> SphError {
    SphError::Singular {
        message: format!("ILU(0) met a zero pivot in row {i}; use preconditioner=\"amg\" or a direct method"),
    }
}

impl Preconditioner for Ilu0 {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        let (indptr, indices, values) = (&self.indptr, &self.indices, &self.values);
        let n = r.len();
        for i in 0..n {
            let s: f64 = (indptr[i]..self.diag[i]).map(|p| values[p] * z[indices[p]]).sum();
            z[i] = r[i] - s;
        }
        for i in (0..n).rev() {
            let d = self.diag[i];
            let s: f64 = (d + 1..indptr[i + 1]).map(|p| values[p] * z[indices[p]]).sum();
            z[i] = (z[i] - s) / values[d];
        }
    }
    fn is_symmetric(&self) -> bool {
        false
    }
}
