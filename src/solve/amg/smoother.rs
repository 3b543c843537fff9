//! Gauss-Seidel in parallel without giving up Gauss-Seidel: the rows are cut into blocks of
//! consecutive rows, two blocks conflict when a row of one reads a column of the other, and
//! the blocks are coloured so that no two of one colour conflict. A sweep visits the colours in
//! turn; the blocks of a colour run in parallel, each a sequential sweep over its own rows. Every
//! row then reads the latest value of every column, as a sequential sweep in the order "colour
//! by colour, block by block" would: the sweep is an exact Gauss-Seidel sweep of the matrix in
//! that order, on any number of threads. (A hybrid of Gauss-Seidel within blocks and Jacobi
//! between them, which reads the other blocks' old values, diverges on the wide 3D stencils:
//! there most rows of a block reach into its neighbours.)
//!
//! Particles ordered along space (lattices, and the neighbour search's cells) make the blocks
//! slabs that meet only their two neighbours: two colours, half the blocks at a time. The
//! blocks and colours depend on the matrix alone, never on the number of threads.

use std::ops::Range;

use rayon::prelude::*;

use super::compact::Compact;

/// Fewest rows per block: below it a level is one block (a sequential sweep).
const MIN_BLOCK: usize = 4096;

/// Blocks per level (at most): enough for the threads of a large machine, and each block thick
/// enough that it meets few others.
const BLOCKS: usize = 32;

/// The blocks of `n` rows (a function of `n` alone).
fn blocks(n: usize) -> Vec<Range<usize>> {
    let size = n.div_ceil(BLOCKS).max(MIN_BLOCK);
    (0..n.div_ceil(size)).map(|k| k * size..((k + 1) * size).min(n)).collect()
}

/// Sweep order: ascending rows (and colours), or descending.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Direction {
    Forward,
    Backward,
}

/// The blocks of one level's rows and their colours.
#[derive(Clone, Debug)]
pub(crate) struct Colouring {
    pub blocks: Vec<Range<usize>>,
    /// The blocks of each colour, ascending.
    pub colours: Vec<Vec<usize>>,
}

impl Colouring {
    /// The blocks of `a`'s rows, coloured (see [`colour`]).
    pub(crate) fn new(a: &Compact) -> Colouring {
        let blocks = blocks(a.indptr.len() - 1);
        let colours = colour(a, &blocks);
        Colouring { blocks, colours }
    }

    /// Runs `relax(k, x)` for every block `k`, colour by colour (in reverse going backward),
    /// the blocks of a colour in parallel.
    ///
    /// # Safety
    /// `relax(k, x)` may write only block `k`'s rows of `x` and read only the columns of block
    /// `k`'s rows of the matrix coloured.
    pub(crate) unsafe fn for_each_block(
        &self,
        x: &mut [f64],
        direction: Direction,
        relax: impl Fn(usize, Shared) + Sync,
    ) {
        let shared = Shared(x.as_mut_ptr());
        let mut visit = |members: &Vec<usize>| members.par_iter().for_each(|&k| relax(k, shared));
        match direction {
            Direction::Forward => self.colours.iter().for_each(&mut visit),
            Direction::Backward => self.colours.iter().rev().for_each(&mut visit),
        }
    }
}

/// The Gauss-Seidel smoother of one level: the inverse diagonal, where each row stores its
/// diagonal, and the coloured blocks.
#[derive(Debug)]
pub(crate) struct Smoother {
    inv_diag: Vec<f64>,
    /// Position of row `i`'s diagonal entry within the row.
    diag_at: Vec<u32>,
    colouring: Colouring,
}

/// `x` shared between the blocks of one colour: each writes only its own rows and reads only
/// its own rows and those of blocks of other colours, which no one writes meanwhile.
#[derive(Clone, Copy)]
pub(crate) struct Shared(pub *mut f64);

// SAFETY: the pointer is only dereferenced under the colouring's discipline above: no element is
// written by one thread while another reads or writes it.
unsafe impl Send for Shared {}
// SAFETY: as for `Send`.
unsafe impl Sync for Shared {}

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
        Smoother { inv_diag, diag_at, colouring: Colouring::new(a) }
    }

    /// One Gauss-Seidel sweep on `a x = b`.
    pub(crate) fn sweep(&self, a: &Compact, b: &[f64], x: &mut [f64], direction: Direction) {
        debug_assert_eq!(x.len(), self.inv_diag.len());
        let forward = direction == Direction::Forward;
        let blocks = &self.colouring.blocks;
        // SAFETY: `relax_block` writes block k's rows and reads the columns of its rows.
        unsafe {
            self.colouring.for_each_block(x, direction, |k, x| self.relax_block(a, b, x, blocks[k].clone(), forward))
        }
    }

    /// Relaxes `rows` in order (reversed going backward).
    ///
    /// # Safety
    /// `x` points to `n` values; no other thread writes `x[j]` for a column `j` of these rows,
    /// nor reads or writes these rows' own entries, meanwhile ([`Colouring::for_each_block`]).
    unsafe fn relax_block(&self, a: &Compact, b: &[f64], x: Shared, rows: Range<usize>, forward: bool) {
        let relax = |i: usize| {
            let (cols, vals) = a.row(i);
            let d = self.diag_at[i] as usize;
            // SAFETY: every column of row i is this block's or another colour's (the caller).
            let value = |q: usize| f64::from(vals[q]) * unsafe { *x.0.add(cols[q] as usize) };
            // Two sums, the one holding the value updated just before (column i - 1 going
            // forward, i + 1 going back) ending with it: each row then waits on the previous
            // one for one addition, not for the rest of its row.
            let below: f64 = (0..d).map(value).sum();
            let above: f64 =
                if forward { (d + 1..cols.len()).map(value).sum() } else { (d + 1..cols.len()).rev().map(value).sum() };
            // SAFETY: row i is this block's own.
            unsafe { *x.0.add(i) = (b[i] - (below + above)) * self.inv_diag[i] };
        };
        if forward {
            rows.for_each(relax);
        } else {
            rows.rev().for_each(relax);
        }
    }
}

/// A greedy colouring of the blocks (in block order, each the smallest colour none of its
/// conflicting blocks holds). Block `k` conflicts with every block between those of its rows'
/// smallest and largest columns, and conflicts are made mutual.
fn colour(a: &Compact, blocks: &[Range<usize>]) -> Vec<Vec<usize>> {
    let m = blocks.len();
    if m <= 1 {
        return vec![(0..m).collect()];
    }
    let size = blocks[0].len();
    // the blocks each block's rows read: a range of blocks
    let reach: Vec<Range<usize>> = blocks
        .par_iter()
        .map(|rows| {
            let (mut lo, mut hi) = (rows.start, rows.end - 1);
            for i in rows.clone() {
                let (cols, _) = a.row(i);
                if let (Some(&first), Some(&last)) = (cols.first(), cols.last()) {
                    lo = lo.min(first as usize);
                    hi = hi.max(last as usize);
                }
            }
            lo / size..hi / size + 1
        })
        .collect();
    let conflicts = |k: usize, l: usize| reach[k].contains(&l) || reach[l].contains(&k);
    let mut colours: Vec<Vec<usize>> = Vec::new();
    for k in 0..m {
        let c = (0..)
            .find(|&c| colours.get(c).is_none_or(|members: &Vec<usize>| members.iter().all(|&l| !conflicts(k, l))))
            .expect("a new colour is always free");
        if c == colours.len() {
            colours.push(Vec::new());
        }
        colours[c].push(k);
    }
    colours
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::CsrRef;

    /// The 1D Laplacian `[-1, 2, -1]` coupling each row to `reach` neighbours either side.
    fn banded(n: usize, reach: usize) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let (mut indptr, mut indices, mut data) = (vec![0], vec![], vec![]);
        for i in 0..n {
            for j in i.saturating_sub(reach)..(i + reach + 1).min(n) {
                indices.push(j);
                data.push(if i == j { 2.0 * reach as f64 + 1.0 } else { -1.0 });
            }
            indptr.push(indices.len());
        }
        (indptr, indices, data)
    }

    fn sequential_sweep(indptr: &[usize], indices: &[usize], data: &[f64], b: &[f64], x: &mut [f64], order: &[usize]) {
        for &i in order {
            let mut sum = 0.0;
            let mut diag = 0.0;
            for p in indptr[i]..indptr[i + 1] {
                // the f32 rounding the smoother's compact matrix applies
                let v = f64::from(data[p] as f32);
                if indices[p] == i {
                    diag = v;
                } else {
                    sum += v * x[indices[p]];
                }
            }
            x[i] = (b[i] - sum) / diag;
        }
    }

    #[test]
    fn a_coloured_sweep_is_a_gauss_seidel_sweep_in_colour_order() {
        let n = 40_000;
        let (indptr, indices, data) = banded(n, 3);
        let csr = CsrRef { ncols: n, indptr: &indptr, indices: &indices, data: &data };
        let compact = Compact::new(csr).unwrap();
        let inv_diag: Vec<f64> = (0..n).map(|_| 1.0 / f64::from(7.0f32)).collect();
        let smoother = Smoother::new(&compact, inv_diag);
        assert_eq!(smoother.colouring.colours.len(), 2, "slabs meet only their neighbours");
        let b: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        let order: Vec<usize> = smoother
            .colouring
            .colours
            .iter()
            .flat_map(|c| c.iter().flat_map(|&k| smoother.colouring.blocks[k].clone()))
            .collect();
        for direction in [Direction::Forward, Direction::Backward] {
            let mut x: Vec<f64> = (0..n).map(|i| (i % 5) as f64).collect();
            let mut expected = x.clone();
            smoother.sweep(&compact, &b, &mut x, direction);
            let mut o = order.clone();
            if direction == Direction::Backward {
                o.reverse();
            }
            sequential_sweep(&indptr, &indices, &data, &b, &mut expected, &o);
            let worst = x.iter().zip(&expected).map(|(a, e)| (a - e).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-12, "{direction:?}: {worst}");
        }
    }

    #[test]
    fn a_block_that_reads_every_other_block_gets_a_colour_of_its_own() {
        // row 0 couples to the last row: block 0 reaches every block
        let n = 3 * MIN_BLOCK;
        let (mut indptr, mut indices, mut data) = banded(n, 1);
        indices.insert(2, n - 1);
        data.insert(2, -0.5);
        indptr[1..].iter_mut().for_each(|p| *p += 1);
        let csr = CsrRef { ncols: n, indptr: &indptr, indices: &indices, data: &data };
        let compact = Compact::new(csr).unwrap();
        let smoother = Smoother::new(&compact, vec![1.0; n]);
        assert_eq!(smoother.colouring.colours[0], vec![0]);
        assert!(smoother.colouring.colours.iter().skip(1).all(|c| !c.contains(&0)));
    }
}
