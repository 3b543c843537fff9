//! [`LinearOperator`]: what a Krylov solver multiplies by, and [`Preconditioner`]: what it
//! applies to a residual.

use rayon::prelude::*;

use crate::sparse::{CsrMatrix, SquareView};

/// Rows per parallel task of a sparse product.
const ROWS_PER_TASK: usize = 2048;

/// A square matrix as a product `y = A x`.
pub trait LinearOperator: Sync {
    /// The order `n` (vectors have `n` entries).
    fn order(&self) -> usize;
    /// `y = A x`.
    fn apply(&self, x: &[f64], y: &mut [f64]);
}

/// `y = A x` for CSR arrays, in parallel over blocks of rows; each row's sum runs in its stored
/// order, so the result does not depend on the thread count.
pub(crate) fn csr_product(indptr: &[usize], indices: &[usize], data: &[f64], x: &[f64], y: &mut [f64]) {
    y.par_chunks_mut(ROWS_PER_TASK).enumerate().for_each(|(block, ys)| {
        let first = block * ROWS_PER_TASK;
        for (k, yi) in ys.iter_mut().enumerate() {
            let range = indptr[first + k]..indptr[first + k + 1];
            *yi = indices[range.clone()].iter().zip(&data[range]).map(|(&j, &v)| v * x[j]).sum();
        }
    });
}

impl LinearOperator for SquareView<'_> {
    fn order(&self) -> usize {
        self.n()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        csr_product(self.indptr(), self.indices(), self.data(), x, y);
    }
}

impl LinearOperator for CsrMatrix {
    fn order(&self) -> usize {
        self.nrows()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let p = self.pattern();
        csr_product(p.indptr(), p.indices(), self.data(), x, y);
    }
}

/// An approximate inverse `z = M^-1 r`, applied once per Krylov iteration. It may keep scratch
/// vectors, hence `&mut self`.
pub trait Preconditioner: Send {
    /// `z = M^-1 r` (`z`'s previous contents are ignored).
    fn apply(&mut self, r: &[f64], z: &mut [f64]);
    /// Whether `M` is symmetric (conjugate gradients need it).
    fn is_symmetric(&self) -> bool;
    /// Rebuilds `M` (for the matrix `a` it was built for) into a stronger, costlier one; false
    /// when there is none. Multigrid: block ILU(0) smoothing on the finest level.
    fn escalate(&mut self, _a: &crate::sparse::SquareView<'_>) -> Result<bool, crate::error::SphError> {
        Ok(false)
    }
    /// The multigrid's finest smoother (None for other preconditioners).
    fn smoother(&self) -> Option<crate::solve::amg::AmgSmoother> {
        None
    }
}

/// No preconditioning: `z = r`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Identity;

impl Preconditioner for Identity {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        super::vector::copy(r, z);
    }
    fn is_symmetric(&self) -> bool {
        true
    }
}
