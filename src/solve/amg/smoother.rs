//! Hybrid Gauss-Seidel: Gauss-Seidel within blocks of consecutive rows, Jacobi between them
//! (the blocks read each other's values from before the sweep). The blocks depend on the
//! number of rows alone, not on the number of threads, so neither does the result; particles
//! ordered along space (as lattices and the neighbour search's cells are) make each block a
//! slab of the domain, inside which it smooths as Gauss-Seidel does.

use rayon::prelude::*;

use super::compact::Compact;

/// Fewest rows per Gauss-Seidel block.
const MIN_BLOCK: usize = 4096;

/// Blocks per level (at most): enough for the threads of a large machine, few enough that most
/// of a block's couplings stay inside it (in 3D a particle couples to others some 2.6 planes
/// of particles away, a quarter of a block of 1e6 / 16 particles).
const BLOCKS: usize = 16;

/// The block size for `n` rows (a function of `n` alone, so results do not depend on threads).
fn block_size(n: usize) -> usize {
    n.div_ceil(BLOCKS).max(MIN_BLOCK)
}

/// Sweep order within each block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Direction {
    Forward,
    Backward,
}

/// The smoother of one level: the inverse diagonal, where each row stores its diagonal, and a
/// copy of the iterate for the between-block reads.
#[derive(Debug)]
pub(crate) struct Smoother {
    inv_diag: Vec<f64>,
    /// Position of row `i`'s diagonal entry within the row.
    diag_at: Vec<u32>,
    before: Vec<f64>,
}

impl Smoother {
    /// The smoother of `a` (canonical, every row storing its diagonal), whose inverse diagonal
    /// is `inv_diag`.
    pub(crate) fn new(a: &Compact, inv_diag: Vec<f64>) -> Smoother {
        let n = inv_diag.len();
        let diag_at = (0..n)
            .into_par_iter()
            .with_min_len(MIN_BLOCK)
            .map(|i| a.row(i).0.partition_point(|&j| (j as usize) < i) as u32)
            .collect();
        Smoother { inv_diag, diag_at, before: vec![0.0; n] }
    }

    /// One sweep on `a x = b`. With `zero_start`, `x` is zero on entry (the first sweep of a
    /// V-cycle), and the between-block terms vanish.
    pub(crate) fn sweep(&mut self, a: &Compact, b: &[f64], x: &mut [f64], direction: Direction, zero_start: bool) {
        if !zero_start {
            crate::solve::iterative::vector::copy(x, &mut self.before);
        }
        let (before, inv_diag, diag_at) = (&self.before, &self.inv_diag, &self.diag_at);
        let block = block_size(x.len());
        let forward = direction == Direction::Forward;
        x.par_chunks_mut(block).enumerate().for_each(|(k, xb)| {
            let lo = k * block;
            let hi = lo + xb.len();
            let mut relax = |i: usize| {
                let (cols, vals) = a.row(i);
                let d = diag_at[i] as usize;
                let inside =
                    cols.first().is_some_and(|&j| j as usize >= lo) && cols.last().is_some_and(|&j| (j as usize) < hi);
                let value = |q: usize| f64::from(vals[q]) * xb[cols[q] as usize - lo];
                let sum = if inside {
                    // Two sums, the one holding the value updated just before (column i - 1
                    // going forward, i + 1 going back) ending with it: each row then waits on
                    // the previous one for one addition, not for the rest of its row.
                    let (below, above): (f64, f64) = if forward {
                        ((0..d).map(value).sum(), (d + 1..cols.len()).map(value).sum())
                    } else {
                        ((0..d).map(value).sum(), (d + 1..cols.len()).rev().map(value).sum())
                    };
                    below + above
                } else {
                    // columns outside the block read the values from before the sweep
                    let (mut sum, mut q) = (0.0, 0);
                    for (&j, &v) in cols.iter().zip(vals) {
                        let j = j as usize;
                        if q != d {
                            sum += f64::from(v)
                                * if (lo..hi).contains(&j) {
                                    xb[j - lo]
                                } else if zero_start {
                                    0.0
                                } else {
                                    before[j]
                                };
                        }
                        q += 1;
                    }
                    sum
                };
                xb[i - lo] = (b[i] - sum) * inv_diag[i];
            };
            if forward {
                (lo..hi).for_each(&mut relax);
            } else {
                (lo..hi).rev().for_each(&mut relax);
            }
        });
    }
}
