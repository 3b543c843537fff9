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
use super::sink::Sink;
use crate::error::SphError;
use crate::memory::{try_filled, try_vec};

/// Dense table if the grid has at most this many cells per particle (plus a small constant).
const DENSE_CELLS_PER_POINT: usize = 4;

/// The counting sort splits the particles into at most this many chunks (one per thread)...
const MAX_SORT_CHUNKS: usize = 8;
/// ...of at least this many particles.
const MIN_SORT_CHUNK: usize = 1 << 14;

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
    ///
    /// Errors: `OutOfMemory` when a buffer of the structure cannot be allocated (every one is
    /// reserved fallibly: a request too large for the machine is an error, not an abort).
    pub(crate) fn build(geom: Geometry<D>, points: &[[f64; D]]) -> Result<CellList<D>, SphError> {
        let n = points.len();
        let grid_cells = geom.ncell.iter().try_fold(1usize, |acc, &k| acc.checked_mul(k as usize));
        let dense_limit = DENSE_CELLS_PER_POINT * n + 1024;
        let (order, pos_of_id, lookup) = match grid_cells {
            Some(g) if g <= dense_limit => {
                let mut lin = try_vec::<usize>(n, "the cell of each particle")?;
                // the capacity is reserved: the parallel extend writes into it without growing
                if geom.is_gapped() {
                    lin.par_extend(points.par_iter().map(|p| geom.linear(&geom.cell_of(p))));
                } else {
                    lin.par_extend(points.par_iter().map(|p| geom.linear(&geom.uniform_cell_of(p))));
                }
                let (order, pos, start) = counting_sort(&lin, g)?;
                (order, pos, Lookup::Dense { start })
            }
            _ => {
                let mut cells = try_vec::<[i64; D]>(n, "the cell of each particle")?;
                cells.par_extend(points.par_iter().map(|p| geom.cell_of(p)));
                let mut order = try_vec::<usize>(n, "the particles in cell order")?;
                order.extend(0..n);
                order.sort_unstable_by(|&a, &b| cells[a].cmp(&cells[b]).then(a.cmp(&b)));
                let occupied = 1 + order.windows(2).filter(|w| cells[w[0]] != cells[w[1]]).count();
                let mut keys = try_vec::<[i64; D]>(occupied.min(n), "the occupied cells")?;
                let mut start = try_vec::<usize>(occupied.min(n) + 1, "the occupied cells")?;
                for (k, &i) in order.iter().enumerate() {
                    if keys.last() != Some(&cells[i]) {
                        keys.push(cells[i]);
                        start.push(k);
                    }
                }
                start.push(n);
                let mut pos = try_filled(if n <= u32::MAX as usize { n } else { 0 }, 0u32, "the cell order")?;
                for (k, &i) in order.iter().enumerate() {
                    if let Some(p) = pos.get_mut(i) {
                        *p = k as u32;
                    }
                }
                (order, pos, Lookup::Sparse { keys, start })
            }
        };
        let mut coords: [Vec<f64>; D] = std::array::from_fn(|_| Vec::new());
        for (a, column) in coords.iter_mut().enumerate() {
            *column = try_vec(n, "the coordinates in cell order")?;
            column.par_extend(order.par_iter().map(|&i| points[i][a]));
        }
        Ok(CellList { geom, coords, id: order, pos_of_id, lookup })
    }

    /// The particles' coordinates in cell order, as points.
    ///
    /// Errors: `OutOfMemory`.
    pub(crate) fn points_in_cell_order(&self) -> Result<Vec<[f64; D]>, SphError> {
        let mut points = try_vec(self.len(), "the points in cell order")?;
        points.par_extend((0..self.len()).into_par_iter().map(|t| self.point(t)));
        Ok(points)
    }

    /// The coordinates of the particle at position `t` of the cell order.
    #[inline(always)]
    pub(crate) fn point(&self, t: usize) -> [f64; D] {
        std::array::from_fn(|a| self.coords[a][t])
    }

    /// Number of particles in the structure.
    pub(crate) fn len(&self) -> usize {
        self.id.len()
    }

    /// The most particles any one cell holds.
    #[cfg(test)]
    pub(crate) fn fullest_cell(&self) -> usize {
        self.starts().windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0)
    }

    /// The indices into the cell table (`starts`) of cells `prefix ++ [lo..=hi]` (one row
    /// segment along the last axis): linear cell indices when dense, occupied cells' when sparse.
    #[inline]
    fn row_cells(&self, cell: &[i64; D], lo: i64, hi: i64) -> (usize, usize) {
        let mut c = *cell;
        c[D - 1] = lo;
        match &self.lookup {
            Lookup::Dense { .. } => {
                let a = self.geom.linear(&c);
                (a, a + (hi - lo) as usize + 1)
            }
            Lookup::Sparse { keys, .. } => {
                let a = keys.partition_point(|k| k < &c);
                c[D - 1] = hi;
                (a, a + keys[a..].partition_point(|k| k <= &c))
            }
        }
    }

    /// First position of each cell of the table, and the end.
    fn starts(&self) -> &[usize] {
        match &self.lookup {
            Lookup::Dense { start } => start,
            Lookup::Sparse { start, .. } => start,
        }
    }

    /// The particle range of cells `prefix ++ [lo..=hi]` (one row segment along the last axis).
    #[inline]
    fn row_range(&self, cell: &[i64; D], lo: i64, hi: i64) -> (usize, usize) {
        let (a, b) = self.row_cells(cell, lo, hi);
        (self.starts()[a], self.starts()[b])
    }

    /// The positions (in cell order) of the particles of `cell`.
    #[inline]
    pub(crate) fn cell_range(&self, cell: &[i64; D]) -> (usize, usize) {
        self.row_range(cell, cell[D - 1], cell[D - 1])
    }

    /// Append to `out` the particle ranges of every cell within REACH of `cell` (each once);
    /// returns the least and greatest caller's index among them (`(usize::MAX, 0)` if none),
    /// read off each cell's first and last particle (a cell keeps the caller's order).
    pub(crate) fn ranges(&self, cell: &[i64; D], out: &mut Vec<(usize, usize)>) -> (usize, usize) {
        out.clear();
        let start = self.starts();
        let mut span = (usize::MAX, 0usize);
        let axes: [Intervals; D] = std::array::from_fn(|a| self.geom.cells_within(a, cell[a]));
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
                let (ca, cb) = self.row_cells(&c, lo, hi);
                if start[ca] < start[cb] {
                    out.push((start[ca], start[cb]));
                    for w in start[ca..=cb].windows(2) {
                        if w[0] < w[1] {
                            span = (span.0.min(self.id[w[0]]), span.1.max(self.id[w[1] - 1]));
                        }
                    }
                }
            }
            // Advance the odometer.
            let mut a = D - 1;
            loop {
                if a == 0 {
                    return span;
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
    /// the sum over cells of occupancy times the particles within cell_reach. Per cell; first
    /// tried as every particle times the cells within cell_reach times the fullest cell, which
    /// costs nothing when that is already below `limit` pairs (the usual case).
    pub(crate) fn candidate_upper_bound(&self, limit: u128) -> u128 {
        let fullest = self.starts().windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0) as u128;
        let cells_in_reach = (2 * self.geom.cell_reach as u128 + 1).pow(D as u32);
        let crude = self.len() as u128 * cells_in_reach * fullest;
        if crude <= limit {
            return crude;
        }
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

/// The particles in cell order, the position of each in it, and the first position of each cell.
type CellOrder = (Vec<usize>, Vec<u32>, Vec<usize>);

/// Stable counting sort of the particles by cell (`lin[i]` in `0..g`), in parallel over chunks
/// of particles (the result does not depend on the chunks: a stable sort has one result).
/// Returns the particles in cell order, the position of each particle in that order (empty if
/// positions overflow u32) and the first position of each cell (`g + 1` entries).
///
/// Errors: `OutOfMemory`.
fn counting_sort(lin: &[usize], g: usize) -> Result<CellOrder, SphError> {
    let n = lin.len();
    // Each chunk holds a histogram of all g cells: at most two counters per particle in all.
    let chunks = rayon::current_num_threads().min(n / MIN_SORT_CHUNK).min(2 * n / g.max(1)).clamp(1, MAX_SORT_CHUNKS);
    let chunk = n.div_ceil(chunks).max(1);
    // Each chunk's cell counts, then turned into each chunk's first slot in each cell: cells
    // in order, and within a cell the chunks in order (so the sort is stable).
    let mut next: Vec<Vec<usize>> = lin
        .par_chunks(chunk)
        .map(|ch| {
            let mut h = try_filled(g, 0usize, "the cell counts")?;
            for &l in ch {
                h[l] += 1;
            }
            Ok(h)
        })
        .collect::<Result<_, SphError>>()?;
    let mut start = try_vec(g + 1, "the cell starts")?;
    let mut at = 0usize;
    for l in 0..g {
        start.push(at);
        for h in next.iter_mut() {
            let k = h[l];
            h[l] = at;
            at += k;
        }
    }
    start.push(at);
    let mut order: Vec<usize> = try_vec(n, "the particles in cell order")?;
    let mut pos: Vec<u32> = try_vec(if n <= u32::MAX as usize { n } else { 0 }, "the cell order")?;
    {
        let order_sink = Sink::new(&mut order.spare_capacity_mut()[..n]);
        let pos_sink = Sink::new(pos.spare_capacity_mut());
        lin.par_chunks(chunk).zip(next.par_iter_mut()).enumerate().for_each(|(c, (ch, next))| {
            for (t, &l) in ch.iter().enumerate() {
                let i = c * chunk + t;
                let k = next[l];
                next[l] += 1;
                // SAFETY: the chunks' slots partition 0..n (their cell counts laid end to end),
                // so slot k is this particle's alone; position i belongs to this chunk.
                unsafe {
                    order_sink.write(k, i);
                    if n <= u32::MAX as usize {
                        pos_sink.write(i, k as u32);
                    }
                }
            }
        });
    }
    // SAFETY: every slot of 0..n was written (see above), and every position when pos is kept.
    unsafe {
        order.set_len(n);
        pos.set_len(pos.capacity().min(n));
    }
    Ok((order, pos, start))
}

#[cfg(test)]
mod tests {
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    use super::counting_sort;

    /// The parallel counting sort equals a serial stable sort, whatever the number of chunks.
    #[test]
    fn counting_sort_is_the_stable_sort() {
        let mut rng = StdRng::seed_from_u64(5);
        let (n, g) = (100_000, 997);
        let lin: Vec<usize> = (0..n).map(|_| rng.random_range(0..g)).collect();
        let mut want: Vec<usize> = (0..n).collect();
        want.sort_by_key(|&i| lin[i]);
        for threads in [1, 2, 5] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let (order, pos, start) = pool.install(|| counting_sort(&lin, g)).unwrap();
            assert_eq!(order, want, "{threads} threads");
            assert!(order.iter().enumerate().all(|(k, &i)| pos[i] as usize == k));
            assert!((0..g).all(|l| order[start[l]..start[l + 1]].iter().all(|&i| lin[i] == l)));
            assert_eq!((start[0], start[g]), (0, n));
        }
    }
}
