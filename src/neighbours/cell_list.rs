//! The cell-linked list: particles binned into cells of width >= radius / REACH, sorted by cell.
//!
//! Cells are indexed by integer coordinates `[i64; D]`. Particles are stored sorted by cell in
//! lexicographic (row-major) order, so the cells `lo..=hi` along the last axis of one row are a
//! single contiguous run of particles. A query point therefore visits `(2 REACH + 1)^(D - 1)`
//! rows (fewer at open borders), each one contiguous slice of particles.
//!
//! When the grid has few enough cells (at most a few per particle) the cell starts live in a
//! dense table; otherwise (widely spread or clustered points) only the occupied cells are kept,
//! sorted, and rows are found by binary search. Both give the same candidates.

use rayon::prelude::*;

use super::geometry::Geometry;

/// Dense table if the grid has at most this many cells per particle (plus a small constant).
const DENSE_CELLS_PER_POINT: usize = 4;

/// How the occupied cells are looked up.
#[derive(Clone, Debug)]
enum Lookup<const D: usize> {
    /// `start[linear(cell)]..start[linear(cell) + 1]` are the cell's particles.
    Dense { start: Vec<usize> },
    /// Occupied cells in lexicographic order, `start[k]..start[k + 1]` the particles of `keys[k]`.
    Sparse { keys: Vec<[i64; D]>, start: Vec<usize> },
}

/// Particles sorted by cell, with the geometry that bins them.
#[derive(Clone, Debug)]
pub(crate) struct CellList<const D: usize> {
    pub(crate) geom: Geometry<D>,
    /// Coordinates per axis (wrapped into the box on periodic axes) in cell order: one array
    /// per axis, so that the candidate loops vectorise.
    pub(crate) coords: [Vec<f64>; D],
    /// Caller's index of each sorted particle.
    pub(crate) id: Vec<usize>,
    /// The inverse of `id` (position of each caller's index), empty when positions overflow u32.
    pub(crate) pos_of_id: Vec<u32>,
    lookup: Lookup<D>,
}

/// Up to two inclusive index intervals along one axis (two when a periodic range wraps).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Intervals {
    pub(crate) len: usize,
    pub(crate) iv: [(i64, i64); 2],
}

impl<const D: usize> CellList<D> {
    /// Bin `points` (already validated and wrapped) into cells.
    pub(crate) fn build(geom: Geometry<D>, points: &[[f64; D]]) -> CellList<D> {
        let n = points.len();
        let grid_cells = geom.ncell.iter().try_fold(1usize, |acc, &k| acc.checked_mul(k as usize));
        let dense_limit = DENSE_CELLS_PER_POINT * n + 1024;
        let (order, lookup) = match grid_cells {
            Some(g) if g <= dense_limit => {
                // Counting sort by linear cell index: stable, so each cell keeps the caller's order.
                let mut start = vec![0usize; g + 1];
                let lin: Vec<usize> = points.par_iter().map(|p| geom.linear(&geom.cell_of(p))).collect();
                for &l in &lin {
                    start[l + 1] += 1;
                }
                for k in 0..g {
                    start[k + 1] += start[k];
                }
                let mut next = start.clone();
                let mut order = vec![0usize; n];
                for (i, &l) in lin.iter().enumerate() {
                    order[next[l]] = i;
                    next[l] += 1;
                }
                (order, Lookup::Dense { start })
            }
            _ => {
                let cells: Vec<[i64; D]> = points.iter().map(|p| geom.cell_of(p)).collect();
                let mut order: Vec<usize> = (0..n).collect();
                order.sort_unstable_by(|&a, &b| cells[a].cmp(&cells[b]).then(a.cmp(&b)));
                let mut keys: Vec<[i64; D]> = Vec::new();
                let mut start = Vec::new();
                for (k, &i) in order.iter().enumerate() {
                    if keys.last() != Some(&cells[i]) {
                        keys.push(cells[i]);
                        start.push(k);
                    }
                }
                start.push(n);
                (order, Lookup::Sparse { keys, start })
            }
        };
        // One random read per particle (not one per axis), then a sequential split by axis.
        let sorted: Vec<[f64; D]> = order.par_iter().map(|&i| points[i]).collect();
        let coords = std::array::from_fn(|a| sorted.iter().map(|p| p[a]).collect());
        let mut pos_of_id = Vec::new();
        if n <= u32::MAX as usize {
            pos_of_id.resize(n, 0);
            for (k, &i) in order.iter().enumerate() {
                pos_of_id[i] = k as u32;
            }
        }
        CellList { geom, coords, id: order, pos_of_id, lookup }
    }

    /// Number of particles in the structure.
    pub(crate) fn len(&self) -> usize {
        self.id.len()
    }

    /// The particle range of cells `prefix ++ [lo..=hi]` (one row segment along the last axis).
    #[inline]
    fn row_range(&self, cell: &[i64; D], lo: i64, hi: i64) -> (usize, usize) {
        match &self.lookup {
            Lookup::Dense { start } => {
                let mut c = *cell;
                c[D - 1] = lo;
                let a = self.geom.linear(&c);
                let b = a + (hi - lo) as usize + 1;
                (start[a], start[b])
            }
            Lookup::Sparse { keys, start } => {
                let mut c = *cell;
                c[D - 1] = lo;
                let a = keys.partition_point(|k| k < &c);
                c[D - 1] = hi;
                let b = a + keys[a..].partition_point(|k| k <= &c);
                (start[a], start[b])
            }
        }
    }

    /// Append to `out` the particle ranges of every cell within REACH of `cell` (each once).
    pub(crate) fn ranges(&self, cell: &[i64; D], out: &mut Vec<(usize, usize)>) {
        out.clear();
        let axes: [Intervals; D] = std::array::from_fn(|a| self.geom.reach(a, cell[a]));
        // Odometer over the cells of the first D - 1 axes.
        let mut c = *cell;
        let mut slot = [0usize; D]; // (interval, offset) flattened per axis: interval index
        let mut val = [0i64; D];
        for a in 0..D - 1 {
            slot[a] = 0;
            val[a] = axes[a].iv[0].0;
        }
        loop {
            c[..(D - 1)].copy_from_slice(&val[..(D - 1)]);
            let last = &axes[D - 1];
            for &(lo, hi) in &last.iv[..last.len] {
                let r = self.row_range(&c, lo, hi);
                if r.0 < r.1 {
                    out.push(r);
                }
            }
            // Advance the odometer.
            let mut a = D - 1;
            loop {
                if a == 0 {
                    return;
                }
                a -= 1;
                let iv = &axes[a];
                if val[a] < iv.iv[slot[a]].1 {
                    val[a] += 1;
                    break;
                }
                if slot[a] + 1 < iv.len {
                    slot[a] += 1;
                    val[a] = iv.iv[slot[a]].0;
                    break;
                }
                slot[a] = 0;
                val[a] = iv.iv[0].0;
            }
        }
    }

    /// A lower bound on the number of pairs (i, j), self pairs included, within the radius
    /// among the particles of this structure, computed without distances: all pairs when the
    /// whole domain fits in the radius, else all pairs sharing a cell when a cell does.
    pub(crate) fn pair_lower_bound(&self) -> u128 {
        let n = self.len() as u128;
        if self.geom.domain_within_radius() {
            return n * n;
        }
        if !self.geom.cell_within_radius() {
            return n;
        }
        let occ = |s: &[usize]| s.windows(2).map(|w| ((w[1] - w[0]) as u128).pow(2)).sum::<u128>();
        match &self.lookup {
            Lookup::Dense { start } => occ(start),
            Lookup::Sparse { start, .. } => occ(start),
        }
    }

    /// An upper bound on the pairs a self-search examines (and so on the pairs it finds):
    /// the sum over cells of occupancy times the particles within reach. Cheap (per cell).
    pub(crate) fn candidate_upper_bound(&self) -> u128 {
        let mut ranges = Vec::new();
        let mut total: u128 = 0;
        let mut k = 0;
        while k < self.len() {
            let p: [f64; D] = std::array::from_fn(|a| self.coords[a][k]);
            let c = self.geom.cell_of(&p);
            let (a, b) = self.row_range(&c, c[D - 1], c[D - 1]);
            self.ranges(&c, &mut ranges);
            let near: usize = ranges.iter().map(|&(a, b)| b - a).sum();
            total += ((b - a) * near) as u128;
            k = b.max(k + 1);
        }
        total
    }
}
