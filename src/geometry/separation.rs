//! [`SeparationGrid`]: the points accepted so far, in cells, asked "is any within r of x?".

use std::collections::HashMap;

use crate::error::SphError;
use crate::memory::try_filled;

const EMPTY: u32 = u32::MAX;
/// A level with more cells than this many per point it may hold keeps its cells in a hash map:
/// a spacing refined a hundredfold would otherwise make its finest level mostly empty cells.
const SPARSE_CELLS_PER_POINT: f64 = 4.0;

/// The first point of each cell: an array over every cell, or a map of the occupied ones.
#[derive(Debug)]
enum Heads {
    Dense(Vec<u32>),
    Sparse(HashMap<usize, u32>),
}

impl Heads {
    fn get(&self, c: usize) -> u32 {
        match self {
            Heads::Dense(v) => v[c],
            Heads::Sparse(m) => m.get(&c).copied().unwrap_or(EMPTY),
        }
    }

    /// Make `p` the cell's first point; returns the one it replaces.
    fn replace(&mut self, c: usize, p: u32) -> u32 {
        match self {
            Heads::Dense(v) => std::mem::replace(&mut v[c], p),
            Heads::Sparse(m) => m.insert(c, p).unwrap_or(EMPTY),
        }
    }
}

/// One cell list over the box: cells of side `cell`, each a linked list of its points (`head`
/// per cell, `next` per point).
#[derive(Debug)]
struct Level<const D: usize> {
    cell: f64,
    shape: [usize; D],
    head: Heads,
    next: Vec<u32>,
}

impl<const D: usize> Level<D> {
    fn cell_of(&self, lo: &[f64; D], x: &[f64; D]) -> [usize; D] {
        std::array::from_fn(|a| (((x[a] - lo[a]) / self.cell).max(0.0) as usize).min(self.shape[a] - 1))
    }

    fn flat(&self, c: &[usize; D]) -> usize {
        (0..D).fold(0, |acc, a| acc * self.shape[a] + c[a])
    }
}

/// An incremental cell list over a box, kept at several cell sizes (the smallest radius asked
/// about, doubling up to the largest): a query of radius r scans the level whose cells are
/// between r / 2 and r, at most 5 cells each way, so a spacing that varies a hundredfold costs
/// no more per query than a uniform one.
#[derive(Debug)]
pub struct SeparationGrid<const D: usize> {
    lo: [f64; D],
    levels: Vec<Level<D>>,
    points: Vec<[f64; D]>,
}

impl<const D: usize> SeparationGrid<D> {
    /// An empty grid over the box `lo..hi` for query radii from `smallest` to `largest`, for at
    /// most about `capacity` points; `OutOfMemory` when the cells would not fit, and an error
    /// when a level would have more than `u32::MAX` of them.
    pub fn new(
        lo: [f64; D],
        hi: [f64; D],
        smallest: f64,
        largest: f64,
        capacity: usize,
    ) -> Result<SeparationGrid<D>, SphError> {
        let mut levels = Vec::new();
        let mut cell = smallest;
        loop {
            let mut shape = [1usize; D];
            let mut cells = 1.0f64;
            for a in 0..D {
                let n = ((hi[a] - lo[a]) / cell).floor() + 1.0;
                cells *= n;
                shape[a] = n as usize;
            }
            if !(cells.is_finite() && cells < EMPTY as f64) {
                return Err(SphError::invalid(
                    "spacing",
                    format!("is too small for the domain: {cells:.3e} background cells (the limit is {EMPTY})"),
                ));
            }
            let head = if cells > SPARSE_CELLS_PER_POINT * capacity.max(1) as f64 {
                Heads::Sparse(HashMap::new())
            } else {
                Heads::Dense(try_filled(cells as usize, EMPTY, "the generator's cells")?)
            };
            levels.push(Level { cell, shape, head, next: Vec::new() });
            if cell >= largest || cells <= 1.0 {
                break;
            }
            cell *= 2.0;
        }
        Ok(SeparationGrid { lo, levels, points: Vec::new() })
    }

    /// Room for `n` more points, or `OutOfMemory`.
    pub fn reserve(&mut self, n: usize) -> Result<(), SphError> {
        let oom = || SphError::OutOfMemory { what: format!("the generator's points ({n} more)") };
        self.points.try_reserve(n).map_err(|_| oom())?;
        for level in &mut self.levels {
            level.next.try_reserve(n).map_err(|_| oom())?;
        }
        Ok(())
    }

    /// The points inserted so far, in insertion order.
    pub fn points(&self) -> &[[f64; D]] {
        &self.points
    }

    /// The inserted points, in order, moved out of the grid.
    pub fn into_points(self) -> Vec<[f64; D]> {
        self.points
    }

    /// Add `x`; returns its index. `x` must lie in the grid's box (it is clamped to the edge
    /// cells otherwise, which keeps queries exact but slower).
    pub fn insert(&mut self, x: [f64; D]) -> usize {
        let index = self.points.len();
        for level in &mut self.levels {
            let c = level.flat(&level.cell_of(&self.lo, &x));
            let previous = level.head.replace(c, index as u32);
            level.next.push(previous);
        }
        self.points.push(x);
        index
    }

    /// Whether no point lies closer than `r` to `x`.
    pub fn is_clear(&self, x: &[f64; D], r: f64) -> bool {
        // the coarsest level with cells no larger than r (the finest if r is below them all)
        let level = self.levels.iter().rev().find(|l| l.cell <= r).unwrap_or(&self.levels[0]);
        let reach = (r / level.cell).ceil() as usize;
        let centre = level.cell_of(&self.lo, x);
        let lo: [usize; D] = std::array::from_fn(|a| centre[a].saturating_sub(reach));
        let hi: [usize; D] = std::array::from_fn(|a| (centre[a] + reach).min(level.shape[a] - 1));
        let r2 = r * r;
        let mut c = lo;
        loop {
            let mut p = level.head.get(level.flat(&c));
            while p != EMPTY {
                let q = &self.points[p as usize];
                let d2: f64 = (0..D).map(|a| (q[a] - x[a]) * (q[a] - x[a])).sum();
                if d2 < r2 {
                    return false;
                }
                p = level.next[p as usize];
            }
            // the next cell of the block lo..=hi, the last axis fastest
            let mut a = D;
            loop {
                if a == 0 {
                    return true;
                }
                a -= 1;
                if c[a] < hi[a] {
                    c[a] += 1;
                    break;
                }
                c[a] = lo[a];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_points_within_r_only_at_every_level() {
        for capacity in [1_000_000, 1] {
            // dense levels, then the finest ones sparse
            let mut g = SeparationGrid::new([0.0, 0.0], [1.0, 1.0], 0.01, 0.3, capacity).unwrap();
            g.insert([0.5, 0.5]);
            for (x, r, clear) in [
                ([0.505, 0.5], 0.01, false),
                ([0.52, 0.5], 0.01, true),
                ([0.55, 0.5], 0.1, false),
                ([0.61, 0.5], 0.1, true),
                ([0.75, 0.5], 0.3, false),
                ([0.81, 0.5], 0.3, true),
            ] {
                assert_eq!(g.is_clear(&x, r), clear, "{x:?} within {r}");
            }
            assert_eq!(g.points().len(), 1);
        }
    }

    #[test]
    fn refuses_too_many_cells() {
        assert!(SeparationGrid::new([0.0; 3], [1.0; 3], 1e-4, 1e-4, 10).is_err());
    }
}
