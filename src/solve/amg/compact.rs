//! The hierarchy's matrices as the V-cycle reads them: `u32` columns and `f32` values, half the
//! bytes of the `usize`/`f64` CSR the setup builds, arithmetic still in `f64`. A V-cycle is
//! bound by memory traffic (its sweeps and residuals stream every level's matrix), and a
//! preconditioner needs no more than single-precision entries: the rounded matrix is a fixed
//! matrix, so each V-cycle stays the same linear map and the Krylov method's guarantees hold.

use rayon::prelude::*;

use crate::error::SphError;
use crate::memory::try_vec;
use crate::sparse::CsrRef;

/// Rows per parallel task of a product.
const ROWS_PER_TASK: usize = 2048;

/// A CSR matrix with `u32` columns and `f32` values.
#[derive(Clone, Debug, Default)]
pub(crate) struct Compact {
    pub indptr: Vec<usize>,
    pub indices: Vec<u32>,
    pub data: Vec<f32>,
}

impl Compact {
    /// `a` rounded to single precision.
    ///
    /// Errors: `InvalidArgument` for a matrix with `2^32` columns or more; `OutOfMemory`.
    pub fn new(a: CsrRef<'_>) -> Result<Compact, SphError> {
        if a.ncols > u32::MAX as usize {
            return Err(SphError::invalid("matrix", "multigrid handles at most 2^32 - 1 unknowns"));
        }
        let mut indices = try_vec(a.nnz(), "a multigrid matrix")?;
        let mut data = try_vec(a.nnz(), "a multigrid matrix")?;
        a.indices.par_iter().map(|&j| j as u32).collect_into_vec(&mut indices);
        a.data.par_iter().map(|&v| v as f32).collect_into_vec(&mut data);
        Ok(Compact { indptr: a.indptr.to_vec(), indices, data })
    }

    /// Stored entries.
    pub fn nnz(&self) -> usize {
        self.indices.len()
    }

    /// Row `i`'s columns and values.
    #[inline(always)]
    pub fn row(&self, i: usize) -> (&[u32], &[f32]) {
        let range = self.indptr[i]..self.indptr[i + 1];
        (&self.indices[range.clone()], &self.data[range])
    }

    /// `y = A x` (`add`: `y += A x`), in parallel over fixed blocks of rows.
    pub fn product(&self, x: &[f64], y: &mut [f64], add: bool) {
        y.par_chunks_mut(ROWS_PER_TASK).enumerate().for_each(|(block, ys)| {
            let first = block * ROWS_PER_TASK;
            for (k, yi) in ys.iter_mut().enumerate() {
                let (cols, vals) = self.row(first + k);
                let s: f64 = cols.iter().zip(vals).map(|(&j, &v)| f64::from(v) * x[j as usize]).sum();
                *yi = if add { *yi + s } else { s };
            }
        });
    }
}
