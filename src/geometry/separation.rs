//! [`SeparationGrid`]: the points accepted so far, in cells, asked "is any within r of x?".

use crate::error::SphError;
use crate::memory::try_filled;

const EMPTY: u32 = u32::MAX;

/// An incremental cell list over a box: cells of side `cell` (the smallest separation asked
/// about, so a query of radius r scans `ceil(r / cell)` cells each way), each a linked list of
/// its points (`head` per cell, `next` per point).
#[derive(Debug)]
pub struct SeparationGrid<const D: usize> {
    lo: [f64; D],
    cell: f64,
    shape: [usize; D],
    head: Vec<u32>,
    next: Vec<u32>,
    points: Vec<[f64; D]>,
}

impl<const D: usize> SeparationGrid<D> {
    /// An empty grid over the box `lo..hi` with cells of side `cell`; `OutOfMemory` when the
    /// cells would not fit, and an error when there would be more than `u32::MAX` of them.
    pub fn new(lo: [f64; D], hi: [f64; D], cell: f64) -> Result<SeparationGrid<D>, SphError> {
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
        let head = try_filled(cells as usize, EMPTY, "the generator's cells")?;
        Ok(SeparationGrid { lo, cell, shape, head, next: Vec::new(), points: Vec::new() })
    }

    /// Room for `n` more points, or `OutOfMemory`.
    pub fn reserve(&mut self, n: usize) -> Result<(), SphError> {
        let oom = || SphError::OutOfMemory { what: format!("the generator's points ({n} more)") };
        self.points.try_reserve(n).map_err(|_| oom())?;
        self.next.try_reserve(n).map_err(|_| oom())
    }

    /// The points inserted so far, in insertion order.
    pub fn points(&self) -> &[[f64; D]] {
        &self.points
    }

    fn cell_of(&self, x: &[f64; D]) -> [usize; D] {
        std::array::from_fn(|a| (((x[a] - self.lo[a]) / self.cell).max(0.0) as usize).min(self.shape[a] - 1))
    }

    fn flat(&self, c: &[usize; D]) -> usize {
        (0..D).fold(0, |acc, a| acc * self.shape[a] + c[a])
    }

    /// Add `x`; returns its index. `x` must lie in the grid's box (it is clamped to the edge
    /// cells otherwise, which keeps queries exact but slower).
    pub fn insert(&mut self, x: [f64; D]) -> usize {
        let c = self.flat(&self.cell_of(&x));
        let index = self.points.len();
        self.next.push(self.head[c]);
        self.head[c] = index as u32;
        self.points.push(x);
        index
    }

    /// Whether no point lies closer than `r` to `x`.
    pub fn is_clear(&self, x: &[f64; D], r: f64) -> bool {
        let reach = (r / self.cell).ceil() as usize;
        let centre = self.cell_of(x);
        let lo: [usize; D] = std::array::from_fn(|a| centre[a].saturating_sub(reach));
        let hi: [usize; D] = std::array::from_fn(|a| (centre[a] + reach).min(self.shape[a] - 1));
        let r2 = r * r;
        let mut c = lo;
        loop {
            let mut p = self.head[self.flat(&c)];
            while p != EMPTY {
                let q = &self.points[p as usize];
                let d2: f64 = (0..D).map(|a| (q[a] - x[a]) * (q[a] - x[a])).sum();
                if d2 < r2 {
                    return false;
                }
                p = self.next[p as usize];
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
    fn finds_points_within_r_only() {
        let mut g = SeparationGrid::new([0.0, 0.0], [1.0, 1.0], 0.1).unwrap();
        g.insert([0.5, 0.5]);
        assert!(!g.is_clear(&[0.55, 0.5], 0.1));
        assert!(g.is_clear(&[0.61, 0.5], 0.1));
        assert!(!g.is_clear(&[0.75, 0.5], 0.3));
        assert_eq!(g.points().len(), 1);
    }

    #[test]
    fn refuses_too_many_cells() {
        assert!(SeparationGrid::new([0.0; 3], [1.0; 3], 1e-4).is_err());
    }
}
