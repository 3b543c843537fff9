//! The grid geometry: cell widths per axis, periodic wrapping, minimum-image distances and the
//! exact squared-distance threshold.
//!
//! An open axis whose points leave wide empty gaps (a stray particle far from the rest, or
//! clusters far apart) would need more cells than the particle count, or more than the binning
//! arithmetic can index exactly. Such an axis is cut into runs of points with no gap wider
//! than [`RUN_GAP_CELLS`] times `cell_reach` cells inside a run (see [`Runs`]); the cells of each run are
//! counted from its first point and the runs are laid end to end, so the axis has at most
//! about `(RUN_GAP_CELLS + 1) * cell_reach + 1` cells per particle whatever the coordinates.

use rayon::prelude::*;

use super::cell_list::Intervals;
use crate::error::SphError;
use crate::memory::try_vec;

/// Cells per axis are capped so that cell indices and their products stay far from overflow;
/// a coarser grid only costs speed, never correctness.
const MAX_CELLS_PER_AXIS: f64 = 1e15;

/// An open axis is cut into runs when a uniform grid over its bounding box would need more than
/// this many cells per particle (plus [`RUNS_MIN_CELLS`]).
const RUNS_ABOVE_CELLS_PER_POINT: f64 = 64.0;
/// See [`RUNS_ABOVE_CELLS_PER_POINT`].
const RUNS_MIN_CELLS: f64 = 4096.0;

/// Runs are cut at gaps between consecutive coordinates wider than this many times `cell_reach`
/// cells (at least four radii). A query point then lies more than two radii from every point
/// of the runs on the far side of the cut halfway across the gap, so it needs no cell of them.
const RUN_GAP_CELLS: f64 = 4.0;

/// The runs of an open axis cut at its wide gaps: the grid index of a coordinate `x` is
/// `first[k] + floor((x - start[k]) / width)` in the run `k` whose side of the cuts `x` lies
/// on, clamped to the run's cells `first[k]..=last[k]`. Consecutive runs are `cell_reach` empty
/// cells apart, so a cell and the cells within `cell_reach` of it belong to one run.
#[derive(Clone, Debug)]
pub(crate) struct Runs {
    /// Least coordinate of each run, ascending.
    start: Vec<f64>,
    /// Between runs `k` and `k + 1`: halfway across the gap (one fewer than the runs).
    cut: Vec<f64>,
    /// First and last grid index of each run.
    first: Vec<i64>,
    last: Vec<i64>,
}

impl Runs {
    /// The runs of the coordinates along axis `a` of `points` (finite, not empty) for cells of
    /// width `width` (with `inv_width` its reciprocal) searched `cell_reach` cells on each side.
    fn new<const D: usize>(
        points: &[[f64; D]],
        a: usize,
        width: f64,
        inv_width: f64,
        cell_reach: i64,
    ) -> Result<Runs, SphError> {
        let mut sorted = try_vec::<f64>(points.len(), "the coordinates of an axis")?;
        // the capacity is reserved: the parallel extend writes into it without growing
        sorted.par_extend(points.par_iter().map(|p| p[a]));
        sorted.par_sort_unstable_by(f64::total_cmp);
        let gap = RUN_GAP_CELLS * cell_reach as f64 * width;
        let mut runs = Runs { start: vec![sorted[0]], cut: Vec::new(), first: vec![0], last: Vec::new() };
        let close = |runs: &mut Runs, end: f64| {
            let k = runs.start.len() - 1;
            // the same arithmetic as the binning, so the run's last point bins into its last cell
            let cells = ((end - runs.start[k]) * inv_width) as i64;
            runs.last.push(runs.first[k] + cells);
        };
        for w in sorted.windows(2) {
            // a difference that overflows is infinite: a gap
            if w[1] - w[0] > gap {
                close(&mut runs, w[0]);
                let k = runs.start.len() - 1;
                runs.first.push(runs.last[k] + 1 + cell_reach);
                runs.start.push(w[1]);
                // halves first: the sum of two large coordinates would overflow
                runs.cut.push(0.5 * w[0] + 0.5 * w[1]);
            }
        }
        close(&mut runs, sorted[sorted.len() - 1]);
        Ok(runs)
    }

    /// Number of grid cells along the axis.
    fn cells(&self) -> i64 {
        self.last[self.last.len() - 1] + 1
    }

    /// The grid index of coordinate `x`.
    #[inline]
    fn index(&self, x: f64, inv_width: f64) -> i64 {
        let k = self.cut.partition_point(|&c| c <= x);
        let local = ((x - self.start[k]) * inv_width) as i64;
        self.first[k] + local.clamp(0, self.last[k] - self.first[k])
    }

    /// The run holding grid index `c`, and `c`'s position in it.
    fn run_of(&self, c: i64) -> (usize, i64) {
        let k = self.first.partition_point(|&f| f <= c).saturating_sub(1);
        (k, c - self.first[k])
    }
}

/// The binning and the metric of one neighbour search.
#[derive(Clone, Debug)]
pub(crate) struct Geometry<const D: usize> {
    pub(crate) radius: f64,
    /// Largest `r2` with `sqrt(r2) <= radius`: `r2 <= r2_max` is exactly `distance <= radius`.
    pub(crate) r2_max: f64,
    /// Box length per axis; `f64::INFINITY` on open axes.
    pub(crate) box_len: [f64; D],
    /// Half box length per axis; `f64::INFINITY` on open axes, so the fold never fires there.
    pub(crate) half: [f64; D],
    pub(crate) origin: [f64; D],
    pub(crate) width: [f64; D],
    pub(crate) inv_width: [f64; D],
    pub(crate) ncell: [i64; D],
    stride: [usize; D],
    /// Cells searched on each side of a query's own cell.
    pub(crate) cell_reach: i64,
    /// Largest coordinate span of the data per axis (half the box on periodic axes).
    span: [f64; D],
    /// The runs of each open axis cut at its wide gaps (`None`: one uniform grid).
    runs: [Option<Runs>; D],
    /// Whether any axis has runs (the binning then takes the slower path).
    gapped: bool,
}

/// The smallest and largest coordinate per axis (infinite for no points), in parallel.
fn bounding_box<const D: usize>(points: &[[f64; D]]) -> ([f64; D], [f64; D]) {
    let empty = || ([f64::INFINITY; D], [f64::NEG_INFINITY; D]);
    let merge = |(mut lo, mut hi): ([f64; D], [f64; D]), (l, h): ([f64; D], [f64; D])| {
        for a in 0..D {
            lo[a] = lo[a].min(l[a]);
            hi[a] = hi[a].max(h[a]);
        }
        (lo, hi)
    };
    points.par_iter().fold(empty, |b, p| merge(b, (*p, *p))).reduce(empty, merge)
}

/// The largest `t` with `sqrt(t) <= radius` (sqrt is correctly rounded and monotone).
pub(crate) fn r2_threshold(radius: f64) -> f64 {
    let mut t = radius * radius;
    while t > 0.0 && t.sqrt() > radius {
        t = t.next_down();
    }
    while t.next_up().sqrt() <= radius && t.next_up() < f64::INFINITY {
        t = t.next_up();
    }
    t
}

impl<const D: usize> Geometry<D> {
    /// The geometry for data `points` (already wrapped on periodic axes) with cells of width
    /// at least `radius / cell_reach`.
    ///
    /// Errors: `OutOfMemory` when an axis's coordinates cannot be copied to find its runs.
    pub(crate) fn new(
        points: &[[f64; D]],
        radius: f64,
        box_len: [f64; D],
        cell_reach: usize,
    ) -> Result<Geometry<D>, SphError> {
        let cell_reach_f = cell_reach as f64;
        let n = points.len() as f64;
        let bbox = bounding_box(points);
        let mut origin = [0.0; D];
        let mut width = [1.0; D];
        let mut ncell = [1i64; D];
        let mut span = [0.0; D];
        let mut half = [f64::INFINITY; D];
        let mut runs: [Option<Runs>; D] = std::array::from_fn(|_| None);
        for a in 0..D {
            let periodic = box_len[a].is_finite();
            let extent = if periodic {
                half[a] = 0.5 * box_len[a];
                span[a] = half[a];
                box_len[a]
            } else {
                let (lo, hi) = (bbox.0[a], bbox.1[a]);
                if points.is_empty() {
                    (origin[a], span[a]) = (0.0, 0.0);
                } else {
                    (origin[a], span[a]) = (lo, hi - lo);
                }
                span[a]
            };
            // Cells of width >= radius / cell_reach, with a margin that covers the rounding of the
            // binning arithmetic (relative error ~ eps times the cell index). An open axis with
            // runs indexes each run from its own first point, within (RUN_GAP_CELLS + 1) cell_reach
            // cells per particle.
            let uniform_cells = extent / (radius / cell_reach_f);
            let gapped = !periodic && uniform_cells > RUNS_ABOVE_CELLS_PER_POINT * n + RUNS_MIN_CELLS;
            let cells_est = match gapped {
                true => (RUN_GAP_CELLS + 1.0) * cell_reach_f * n,
                false => uniform_cells.min(MAX_CELLS_PER_AXIS),
            };
            let margin = 1.0 + 1e-9 + 16.0 * f64::EPSILON * (cells_est + 2.0);
            let min_width = (radius / cell_reach_f).max(extent / MAX_CELLS_PER_AXIS) * margin;
            if gapped {
                width[a] = (radius / cell_reach_f) * margin;
                let r = Runs::new(points, a, width[a], 1.0 / width[a], cell_reach as i64)?;
                ncell[a] = r.cells();
                runs[a] = Some(r);
            } else if periodic {
                let n = (extent / min_width).floor().max(1.0);
                ncell[a] = n as i64;
                width[a] = extent / n;
            } else {
                width[a] = min_width;
                ncell[a] = (extent / min_width).floor() as i64 + 1;
            }
        }
        let mut stride = [1usize; D];
        for a in (0..D.saturating_sub(1)).rev() {
            stride[a] = stride[a + 1].saturating_mul(ncell[a + 1] as usize);
        }
        let gapped = runs.iter().any(Option::is_some);
        Ok(Geometry {
            radius,
            r2_max: r2_threshold(radius),
            box_len,
            half,
            origin,
            width,
            inv_width: width.map(|w| 1.0 / w),
            ncell,
            stride,
            cell_reach: cell_reach as i64,
            span,
            runs,
            gapped,
        })
    }

    /// The same search on a grid with cells whose diagonal fits in the radius (`cell_reach` 2 is
    /// enough for D <= 3), for lower bounds on the pair count.
    pub(crate) fn fine(&self, points: &[[f64; D]]) -> Result<Geometry<D>, SphError> {
        Geometry::new(points, self.radius, self.box_len, 2)
    }

    /// Cell coordinates of `p`, clamped into the grid (a clamped query searches a superset).
    ///
    /// Truncation stands in for `floor`: they differ only below 0, where both clamp to cell 0
    /// (and NaN casts to 0 either way). `floor` is a libm call on baseline x86_64.
    #[inline]
    pub(crate) fn cell_of(&self, p: &[f64; D]) -> [i64; D] {
        if self.gapped {
            return self.cell_of_gapped(p);
        }
        self.uniform_cell_of(p)
    }

    /// Whether some axis has runs ([`Geometry::uniform_cell_of`] does not apply).
    pub(crate) fn is_gapped(&self) -> bool {
        self.gapped
    }

    /// [`Geometry::cell_of`] on a grid without runs, for the binning loops, which test
    /// [`Geometry::is_gapped`] once instead of per point (so the loop body stays branch-free).
    #[inline(always)]
    pub(crate) fn uniform_cell_of(&self, p: &[f64; D]) -> [i64; D] {
        debug_assert!(!self.gapped);
        std::array::from_fn(|a| (((p[a] - self.origin[a]) * self.inv_width[a]) as i64).clamp(0, self.ncell[a] - 1))
    }

    /// [`Geometry::cell_of`] when some axis has runs: a binary search for the run on those
    /// axes, out of the uniform grid's hot loop.
    #[cold]
    #[inline(never)]
    fn cell_of_gapped(&self, p: &[f64; D]) -> [i64; D] {
        std::array::from_fn(|a| match &self.runs[a] {
            Some(r) => r.index(p[a], self.inv_width[a]),
            None => (((p[a] - self.origin[a]) * self.inv_width[a]) as i64).clamp(0, self.ncell[a] - 1),
        })
    }

    /// Cells along each axis.
    #[cfg(test)]
    pub(crate) fn cells_per_axis(&self) -> [i64; D] {
        self.ncell
    }

    /// Row-major linear index of a cell (dense grids only).
    #[inline]
    pub(crate) fn linear(&self, c: &[i64; D]) -> usize {
        (0..D).map(|a| c[a] as usize * self.stride[a]).sum()
    }

    /// Whether any axis is periodic.
    pub(crate) fn any_periodic(&self) -> bool {
        self.box_len.iter().any(|l| l.is_finite())
    }

    /// Squared distance from `x` to candidate `k` of `cols`, summed over axes in order and
    /// folded to the minimum image when `P` (a compile-time switch: open boxes pay nothing).
    #[inline(always)]
    pub(crate) fn r2_at<const P: bool>(&self, x: &[f64; D], cols: &[&[f64]; D], k: usize) -> f64 {
        let mut r2 = 0.0;
        for a in 0..D {
            let d = x[a] - cols[a][k];
            // Selects, not branches; half and box are infinite on open axes.
            let d = if P && d > self.half[a] { d - self.box_len[a] } else { d };
            let d = if P && d < -self.half[a] { d + self.box_len[a] } else { d };
            r2 += d * d;
        }
        r2
    }

    /// How many candidates `cols[a][k]` (one slice per axis, equal lengths) are within the
    /// radius of `x`. Branch-free; vectorises.
    #[inline(always)]
    pub(crate) fn count_within<const P: bool>(&self, x: &[f64; D], cols: &[&[f64]; D]) -> usize {
        let len = cols[0].len();
        assert!(cols.iter().all(|c| c.len() == len));
        let r2_max = self.r2_max;
        (0..len).map(|k| usize::from(self.r2_at::<P>(x, cols, k) <= r2_max)).sum()
    }

    /// `out[k]` = squared distance from `x` to candidate `k` (equal lengths). Vectorises.
    #[inline(always)]
    pub(crate) fn r2_into<const P: bool>(&self, x: &[f64; D], cols: &[&[f64]; D], out: &mut [f64]) {
        let len = out.len();
        assert!(cols.iter().all(|c| c.len() == len));
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.r2_at::<P>(x, cols, k);
        }
    }

    /// The cell indices within `cell_reach` of `c` along axis `a`, as at most two intervals.
    #[inline]
    pub(crate) fn cells_within(&self, a: usize, c: i64) -> Intervals {
        let n = self.ncell[a];
        let r = self.cell_reach;
        let one = |lo, hi| Intervals { len: 1, iv: [(lo, hi), (0, -1)] };
        if !self.box_len[a].is_finite() {
            return one((c - r).max(0), (c + r).min(n - 1));
        }
        if 2 * r + 1 >= n {
            return one(0, n - 1);
        }
        if c - r < 0 {
            Intervals { len: 2, iv: [(0, c + r), (c - r + n, n - 1)] }
        } else if c + r >= n {
            Intervals { len: 2, iv: [(0, c + r - n), (c - r, n - 1)] }
        } else {
            one(c - r, c + r)
        }
    }

    /// Where the cells along axis `a` that hold grid index `c` count from: the axis origin and
    /// `c` itself, or on an axis with runs the start of `c`'s run and `c`'s position in it; and
    /// the first and last index of that grid or run.
    fn local(&self, a: usize, c: i64) -> (f64, i64, i64, i64) {
        match &self.runs[a] {
            None => (self.origin[a], c, 0, self.ncell[a] - 1),
            Some(r) => {
                let (k, j) = r.run_of(c);
                (r.start[k], j, 0, r.last[k] - r.first[k])
            }
        }
    }

    /// A box holding every point that bins into cell `c`, widened by the binning's rounding
    /// slack; unbounded outward at the borders of the grid or of a run (clamped queries) and on
    /// periodic axes.
    #[inline]
    pub(crate) fn cell_box(&self, c: &[i64; D]) -> ([f64; D], [f64; D]) {
        if self.gapped {
            return self.cell_box_gapped(c);
        }
        let mut lo = [f64::NEG_INFINITY; D];
        let mut hi = [f64::INFINITY; D];
        for a in 0..D {
            if self.box_len[a].is_finite() {
                continue;
            }
            let slack = self.slack(a);
            if c[a] > 0 {
                lo[a] = self.origin[a] + c[a] as f64 * self.width[a] - slack;
            }
            if c[a] < self.ncell[a] - 1 {
                hi[a] = self.origin[a] + (c[a] + 1) as f64 * self.width[a] + slack;
            }
        }
        (lo, hi)
    }

    /// The binning's rounding slack along axis `a`, in coordinate units.
    #[inline]
    fn slack(&self, a: usize) -> f64 {
        self.width[a] * (1e-6 + 16.0 * f64::EPSILON * (self.ncell[a] as f64 + 2.0))
    }

    /// [`Geometry::cell_box`] when some axis has runs.
    #[cold]
    #[inline(never)]
    fn cell_box_gapped(&self, c: &[i64; D]) -> ([f64; D], [f64; D]) {
        let mut lo = [f64::NEG_INFINITY; D];
        let mut hi = [f64::INFINITY; D];
        for a in 0..D {
            if self.box_len[a].is_finite() {
                continue;
            }
            let slack = self.slack(a);
            let (origin, j, first, last) = self.local(a, c[a]);
            if j > first {
                lo[a] = origin + j as f64 * self.width[a] - slack;
            }
            if j < last {
                hi[a] = origin + (j + 1) as f64 * self.width[a] + slack;
            }
        }
        (lo, hi)
    }

    /// The centre of cell `c` (finite, also for the border cells of the grid or of a run).
    #[inline]
    pub(crate) fn cell_centre(&self, c: &[i64; D]) -> [f64; D] {
        if !self.gapped {
            return std::array::from_fn(|a| self.origin[a] + (c[a] as f64 + 0.5) * self.width[a]);
        }
        std::array::from_fn(|a| {
            let (origin, j, _, _) = self.local(a, c[a]);
            origin + (j as f64 + 0.5) * self.width[a]
        })
    }

    /// Whether every pair of points in the domain is within the radius.
    pub(crate) fn domain_within_radius(&self) -> bool {
        self.span.iter().map(|s| s * s).sum::<f64>().sqrt() <= self.radius * (1.0 - 1e-12)
    }

    /// Whether every pair of points sharing a cell is within the radius.
    pub(crate) fn cell_within_radius(&self) -> bool {
        let diag2: f64 = (0..D).map(|a| self.width[a].min(self.half[a]).powi(2)).sum();
        diag2.sqrt() <= self.radius * (1.0 - 1e-12)
    }
}

#[cfg(test)]
mod tests {
    use super::r2_threshold;

    #[test]
    fn threshold_is_exact() {
        for &r in &[1.0, 0.1, 2.6, 1e-8, 1e8, 3.0f64.sqrt(), 7.0] {
            let t = r2_threshold(r);
            assert!(t.sqrt() <= r, "{r}");
            assert!(t.next_up().sqrt() > r, "{r}");
        }
    }
}
