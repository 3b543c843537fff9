//! Block Gauss-Seidel with incomplete-LU block solves: the smoother for operators whose rows do
//! not let a point smoother work. Gauss-Seidel divides by the diagonal; on the high-degree
//! corrected Laplacians of jittered particles some rows have a diagonal much smaller than their
//! largest entry, or of the other sign, and a point sweep amplifies the error there. Here each
//! block of rows ([`Colouring`]) relaxes as one: `x_k += ILU(A_kk)^-1 (b - A x)_k`, with the
//! ILU(0) of the block's own square of the matrix, which couples a row to all its neighbours
//! inside the block instead of dividing by its diagonal alone. The blocks run colour by colour,
//! as the point smoother's do, so every block reads the latest values of the others.

use std::sync::Mutex;

use rayon::prelude::*;

use super::compact::Compact;
use super::smoother::{Colouring, Direction, Shared};
use crate::error::SphError;
use crate::memory::{try_vec, try_zeros};
use crate::solve::iterative::{Ilu0, Preconditioner};
use crate::sparse::{CsrRef, SquareView};

/// The ILU(0) factors of one block and the block's work vectors.
#[derive(Debug)]
struct Block {
    factors: Ilu0,
    residual: Vec<f64>,
    correction: Vec<f64>,
}

/// The smoother: a factorised block per block of the colouring.
#[derive(Debug)]
pub(crate) struct IluSmoother {
    colouring: Colouring,
    /// Each block behind a lock that only its own task takes (no contention: the blocks of one
    /// colour are distinct), so that the shared smoother can hand out its work vectors.
    blocks: Vec<Mutex<Block>>,
}

impl IluSmoother {
    /// Factorises the diagonal blocks of `a` (canonical CSR, every row storing its diagonal)
    /// for the blocks of `colouring`.
    ///
    /// Errors: `Singular` for a zero pivot; `OutOfMemory`.
    pub(crate) fn new(a: CsrRef<'_>, colouring: Colouring) -> Result<IluSmoother, SphError> {
        let blocks = colouring
            .blocks
            .par_iter()
            .map(|rows| {
                let (lo, hi) = (rows.start, rows.end);
                let stored = a.indptr[hi] - a.indptr[lo];
                let mut indptr = try_vec(hi - lo + 1, "a block ILU(0) smoother")?;
                let mut indices = try_vec(stored, "a block ILU(0) smoother")?;
                let mut data = try_vec(stored, "a block ILU(0) smoother")?;
                indptr.push(0);
                for i in rows.clone() {
                    for p in a.indptr[i]..a.indptr[i + 1] {
                        let j = a.indices[p];
                        if (lo..hi).contains(&j) {
                            indices.push(j - lo);
                            data.push(a.data[p]);
                        }
                    }
                    indptr.push(indices.len());
                }
                let m = hi - lo;
                let factors = Ilu0::new(&SquareView::trusted(m, &indptr, &indices, &data))?;
                let residual = try_zeros(m, "a block ILU(0) smoother")?;
                let correction = try_zeros(m, "a block ILU(0) smoother")?;
                Ok(Mutex::new(Block { factors, residual, correction }))
            })
            .collect::<Result<Vec<_>, SphError>>()?;
        Ok(IluSmoother { colouring, blocks })
    }

    /// The smallest pivot over its row's largest entry, over every block.
    pub(crate) fn pivot_ratio(&self) -> f64 {
        self.blocks
            .iter()
            .map(|b| b.lock().expect("no task panics holding a block").factors.pivot_ratio())
            .fold(f64::INFINITY, f64::min)
    }

    /// One sweep over the blocks on `a x = b` (`a`: the level's operator, rounded).
    pub(crate) fn sweep(&self, a: &Compact, b: &[f64], x: &mut [f64], direction: Direction) {
        let relax = |k: usize, x: Shared| {
            let rows = self.colouring.blocks[k].clone();
            let mut block = self.blocks[k].lock().expect("no task panics holding a block");
            let Block { factors, residual, correction } = &mut *block;
            for (r, i) in residual.iter_mut().zip(rows.clone()) {
                let (cols, vals) = a.row(i);
                // SAFETY: the columns of block k's rows: this block's or another colour's.
                let s: f64 = cols.iter().zip(vals).map(|(&j, &v)| f64::from(v) * unsafe { *x.0.add(j as usize) }).sum();
                *r = b[i] - s;
            }
            factors.apply(residual, correction);
            for (c, i) in correction.iter().zip(rows) {
                // SAFETY: row i is block k's own.
                unsafe { *x.0.add(i) += c };
            }
        };
        // SAFETY: `relax` writes block k's rows and reads the columns of its rows.
        unsafe { self.colouring.for_each_block(x, direction, relax) }
    }
}
