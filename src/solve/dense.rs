//! Dense LU with partial pivoting (faer's `partial_piv_lu`), for small systems where the
//! sparse machinery (ordering, symbolic analysis) costs more than it saves.

use faer::prelude::*;
use faer::{Mat, MatMut};

use super::singular;
use super::Norms;
use crate::error::SphError;
use crate::sparse::SquareView;

/// Peak number of `f64` values held while factorising an `n x n` matrix densely: the copy that
/// is factorised in place plus the separate `L` and `U` faer returns.
fn peak_values(n: usize) -> Option<usize> {
    n.checked_mul(n)?.checked_mul(3)
}

/// A dense `PA = LU` factorisation.
#[derive(Debug)]
pub struct DenseLu {
    lu: faer::linalg::solvers::PartialPivLu<f64>,
}

impl DenseLu {
    /// Densifies `D a` (repeated entries summed; `D = diag(scale)`, identity when `None`) and
    /// factorises it; also returns its norms.
    /// Fails with `OutOfMemory` when `3 n^2` doubles cannot be reserved, and with `Singular` on
    /// an exactly zero or non-finite pivot.
    pub(crate) fn factorise(a: &SquareView<'_>, scale: Option<&[f64]>) -> Result<(DenseLu, Norms), SphError> {
        let n = a.n();
        let what = || format!("a dense {n} x {n} LU factorisation (use the sparse LU instead)");
        let values = peak_values(n).ok_or_else(|| SphError::OutOfMemory { what: what() })?;
        // Probe the allocation first: faer aborts on allocation failure, we report it instead.
        let mut probe: Vec<f64> = Vec::new();
        probe.try_reserve_exact(values).map_err(|_| SphError::OutOfMemory { what: what() })?;
        drop(probe);
        let mut dense = Mat::<f64>::zeros(n, n);
        let (indptr, indices, data) = (a.indptr(), a.indices(), a.data());
        for i in 0..n {
            let d = scale.map_or(1.0, |s| s[i]);
            for q in indptr[i]..indptr[i + 1] {
                dense[(i, indices[q])] += d * data[q];
            }
        }
        let norms = Norms {
            one: (0..n).map(|j| (0..n).map(|i| dense[(i, j)].abs()).sum::<f64>()).fold(0.0, f64::max),
            inf: (0..n).map(|i| (0..n).map(|j| dense[(i, j)].abs()).sum::<f64>()).fold(0.0, f64::max),
        };
        let lu = dense.partial_piv_lu();
        let u = lu.U();
        if let Some(k) = (0..n).find(|&k| {
            let d = u[(k, k)];
            d == 0.0 || !d.is_finite()
        }) {
            return Err(singular(format!("dense LU found a zero pivot in column {k}")));
        }
        Ok((DenseLu { lu }, norms))
    }

    /// Solves `A X = B` in place; `rhs` holds `B` column by column.
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        self.lu.solve_in_place(rhs);
    }

    /// Solves `A^T X = B` in place.
    pub fn solve_transpose_in_place(&self, rhs: MatMut<'_, f64>) {
        self.lu.solve_transpose_in_place(rhs);
    }
}
