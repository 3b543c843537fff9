//! Fixed-radius neighbour search: a cell-linked list in 1, 2 and 3 dimensions, exact, with
//! compressed sparse row (CSR) output.
//!
//! Row `i` of the result lists every particle `j` with `|x_i - x_j| <= radius`, sorted by `j`,
//! with its distance. The test is exact in floating point: a pair is a neighbour exactly when
//! the computed distance `sqrt(sum_a d_a^2)` (axes summed in order) is `<= radius`, so a particle
//! exactly on the support edge is a neighbour, and every reported distance is `<= radius`.
//!
//! # How it works
//!
//! Particles are binned into cells of width at least `radius / reach` (`reach` cells searched on
//! each side: [`default_reach`] per dimension, chosen by measurement, see `docs/neighbours.md`)
//! and sorted by cell, so that one row of cells along the last axis is one contiguous slice of
//! particles. The dimension is a const generic, so the 1D search runs 1D loops. The CSR lists are
//! built in two parallel passes over the rows (count, then fill) with no allocation per row; the
//! total is checked against the available memory before the lists are allocated. Rows come back
//! in the caller's order and do not depend on the number of threads.
//!
//! # Periodic boxes
//!
//! `periodic` gives a box length per axis (`f64::INFINITY` for an open axis). On a periodic axis
//! of length `L`, coordinates are first reduced into `[0, L)` (`x - L floor(x / L)`, exact for
//! points already in the box) and the axis difference `d = x_i - x_j` is folded to the minimum
//! image: `d - L` if `d > L/2`, `d + L` if `d < -L/2` (the same rule as scipy's cKDTree). Each
//! pair appears once, at its minimum-image distance, which needs `radius <= L/2` on every
//! periodic axis (a larger radius is an error).
//!
//! ```
//! use sphkit::neighbours::{neighbours, NeighbourOptions};
//! // Four points on a line, spacing 1: with radius 1 each sees itself and its lattice neighbours.
//! let csr = neighbours(&[0.0, 1.0, 2.0, 3.0], 1, 1.0, &NeighbourOptions::default()).unwrap();
//! assert_eq!(csr.indptr, vec![0, 2, 5, 8, 10]);
//! assert_eq!(&csr.indices[..2], &[0, 1]);
//! assert_eq!(&csr.distances[..2], &[0.0, 1.0]);
//! ```

mod cell_list;
mod csr;
mod geometry;
mod masks;
pub mod pool;
mod radix;
mod screen;
mod sink;

use cell_list::CellList;
use geometry::Geometry;
use rayon::prelude::*;

pub use csr::BYTES_PER_PAIR;

use crate::error::SphError;

/// Cells searched on each side of a query's cell in `dim` dimensions (cell width radius /
/// reach). Chosen by measurement on jittered lattices with about 77 neighbours per particle
/// (docs/neighbours.md): 1 in every dimension (1D used 2 until session 4).
pub fn default_reach(dim: usize) -> usize {
    let _ = dim;
    1
}

/// Options of a neighbour search.
#[derive(Clone, Debug, PartialEq)]
pub struct NeighbourOptions {
    /// Whether row `i` lists `i` itself (at distance 0). Only for searches of the data itself.
    pub include_self: bool,
    /// Box length per axis (`dim` entries; `f64::INFINITY` for an open axis), or `None`.
    pub periodic: Option<Vec<f64>>,
    /// Cap on the bytes of output (16 per pair); `None` uses the memory the system reports
    /// available (or no cap where it cannot tell; allocation failure is still an error).
    pub max_bytes: Option<u128>,
    /// Cells searched on each side (cell width radius / reach); `None` for [`default_reach`].
    pub reach: Option<usize>,
}

impl Default for NeighbourOptions {
    fn default() -> Self {
        NeighbourOptions { include_self: true, periodic: None, max_bytes: None, reach: None }
    }
}

/// Neighbour lists in compressed sparse row form.
///
/// Row `i` is `indices[indptr[i]..indptr[i + 1]]` (ascending column indices) with the matching
/// `distances`. Indices are `i64` (never negative) so that they pass to numpy/scipy unconverted.
#[derive(Clone, Debug, PartialEq)]
pub struct Csr {
    /// Row pointers, `nrows + 1` entries, starting at 0.
    pub indptr: Vec<i64>,
    /// Column (data particle) indices, ascending within each row.
    pub indices: Vec<i64>,
    /// Distances `|x_i - x_j|` (minimum image when periodic), each `<= radius`.
    pub distances: Vec<f64>,
    /// Number of columns: the number of data particles.
    pub ncols: usize,
}

impl Csr {
    /// Number of rows (query points).
    pub fn nrows(&self) -> usize {
        self.indptr.len() - 1
    }

    /// Total number of neighbour pairs.
    pub fn nnz(&self) -> usize {
        self.indices.len()
    }
}

/// The dimension-specific search (private: the const generic stays inside).
#[derive(Clone, Debug)]
struct Search<const D: usize> {
    cells: CellList<D>,
}

#[derive(Clone, Debug)]
enum AnySearch {
    D1(Search<1>),
    D2(Search<2>),
    D3(Search<3>),
}

/// A cell-linked list built once over data points, queried with the data itself
/// ([`NeighbourSearch::neighbours`]) or other points ([`NeighbourSearch::query`]).
#[derive(Clone, Debug)]
pub struct NeighbourSearch {
    inner: AnySearch,
    dim: usize,
    radius: f64,
    opts: NeighbourOptions,
}

/// Run `f` on row-major `points` (`dim` per point) as fixed-size arrays, checked finite:
/// the caller's memory itself for an open box, a copy wrapped into the box when periodic.
fn with_points<const D: usize, R>(
    points: &[f64],
    box_len: &[f64; D],
    argument: &'static str,
    f: impl FnOnce(&[[f64; D]]) -> R,
) -> Result<R, SphError> {
    let (arrays, rest) = points.as_chunks::<D>();
    if !rest.is_empty() {
        return Err(SphError::invalid(argument, format!("length {} is not a multiple of dim = {D}", points.len())));
    }
    // The first non-finite coordinate, found in parallel blocks (the first block that has one).
    const BLOCK: usize = 1 << 14;
    let bad = points
        .par_chunks(BLOCK)
        .enumerate()
        .find_map_first(|(b, block)| block.iter().position(|v| !v.is_finite()).map(|k| b * BLOCK + k));
    if let Some(k) = bad {
        return Err(SphError::invalid(
            argument,
            format!("point {} has a non-finite coordinate ({})", k / D, points[k]),
        ));
    }
    if box_len.iter().all(|l| l.is_infinite()) {
        return Ok(f(arrays));
    }
    let mut wrapped = csr::try_vec::<[f64; D]>(arrays.len(), "the points")?;
    arrays.par_iter().map(|p| std::array::from_fn(|a| wrap(p[a], box_len[a]))).collect_into_vec(&mut wrapped);
    Ok(f(&wrapped))
}

/// `x` reduced into `[0, l)` on a periodic axis (`l` finite), unchanged on an open one.
fn wrap(x: f64, l: f64) -> f64 {
    if l.is_finite() && !(0.0..l).contains(&x) {
        let w = x - l * (x / l).floor();
        if (0.0..l).contains(&w) {
            w
        } else {
            0.0
        }
    } else {
        x
    }
}

fn build<const D: usize>(points: &[f64], radius: f64, box_len: [f64; D], reach: usize) -> Result<Search<D>, SphError> {
    let cells = with_points::<D, _>(points, &box_len, "points", |pts| {
        CellList::build(Geometry::new(pts, radius, box_len, reach), pts)
    })?;
    Ok(Search { cells })
}

impl NeighbourSearch {
    /// Build the cell list over `points` (row-major, `dim` coordinates per point, `dim` in
    /// 1..=3) for searches within `radius`.
    ///
    /// Errors (all [`SphError::InvalidArgument`]): `dim` not 1, 2 or 3; a length that is not a
    /// multiple of `dim`; a non-finite coordinate; `radius` not finite and > 0; `periodic` with
    /// other than `dim` entries, an entry not > 0 (NaN included), or `radius > L/2` on a
    /// periodic axis; `reach` of 0.
    pub fn new(points: &[f64], dim: usize, radius: f64, opts: &NeighbourOptions) -> Result<NeighbourSearch, SphError> {
        if !(1..=3).contains(&dim) {
            return Err(SphError::invalid("dim", format!("must be 1, 2 or 3, got {dim}")));
        }
        if !(radius.is_finite() && radius > 0.0) {
            return Err(SphError::invalid("radius", format!("must be finite and > 0, got {radius}")));
        }
        let mut box_len = [f64::INFINITY; 3];
        if let Some(p) = &opts.periodic {
            if p.len() != dim {
                return Err(SphError::invalid(
                    "periodic",
                    format!("needs one box length per axis ({dim}), got {}", p.len()),
                ));
            }
            for (a, &l) in p.iter().enumerate() {
                if l.is_nan() || l <= 0.0 {
                    return Err(SphError::invalid(
                        "periodic",
                        format!("box length on axis {a} must be > 0 (or inf for an open axis), got {l}"),
                    ));
                }
                if l.is_finite() && radius > 0.5 * l {
                    return Err(SphError::invalid(
                        "periodic",
                        format!(
                            "radius {radius} exceeds half the box length {l} on axis {a}: minimum images need radius <= L/2"
                        ),
                    ));
                }
                box_len[a] = l;
            }
        }
        let reach = opts.reach.unwrap_or_else(|| default_reach(dim));
        if reach == 0 || reach > 8 {
            return Err(SphError::invalid("reach", format!("must be in 1..=8, got {reach}")));
        }
        let inner = match dim {
            1 => AnySearch::D1(build::<1>(points, radius, [box_len[0]], reach)?),
            2 => AnySearch::D2(build::<2>(points, radius, [box_len[0], box_len[1]], reach)?),
            _ => AnySearch::D3(build::<3>(points, radius, box_len, reach)?),
        };
        Ok(NeighbourSearch { inner, dim, radius, opts: opts.clone() })
    }

    /// Spatial dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Search radius.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Number of data points.
    pub fn len(&self) -> usize {
        match &self.inner {
            AnySearch::D1(s) => s.cells.len(),
            AnySearch::D2(s) => s.cells.len(),
            AnySearch::D3(s) => s.cells.len(),
        }
    }

    /// Whether there are no data points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The options the structure was built with.
    pub fn options(&self) -> &NeighbourOptions {
        &self.opts
    }

    fn limit(&self) -> u128 {
        self.opts.max_bytes.or_else(csr::available_memory).unwrap_or(u128::MAX)
    }

    /// Neighbour lists of the data points among themselves (`include_self` as built).
    ///
    /// [`SphError::OutOfMemory`] if the lists would exceed the memory limit: a cheap lower bound
    /// is checked before any distance is computed, the exact count before allocating.
    pub fn neighbours(&self) -> Result<Csr, SphError> {
        let limit = self.limit();
        let skip_self = !self.opts.include_self;
        fn run<const D: usize>(s: &Search<D>, skip_self: bool, limit: u128) -> Result<Csr, SphError> {
            let n = s.cells.len() as u128;
            let self_pairs = if skip_self { n } else { 0 };
            // Estimate before computing anything: if even the candidates could exceed the
            // limit, bound the pairs from below on a grid whose cells fit in the radius (a
            // cheap binning, no distances) and refuse early when that bound is over the limit.
            let mut lower = s.cells.pair_lower_bound() - self_pairs;
            if lower * BYTES_PER_PAIR <= limit
                && s.cells.candidate_upper_bound(limit / BYTES_PER_PAIR + self_pairs).saturating_sub(self_pairs)
                    * BYTES_PER_PAIR
                    > limit
                && !s.cells.geom.cell_within_radius()
            {
                let points = s.cells.points_in_cell_order();
                let g = s.cells.geom.fine(&points);
                lower = CellList::build(g, &points).pair_lower_bound() - self_pairs;
            }
            if lower * BYTES_PER_PAIR > limit {
                return Err(SphError::OutOfMemory {
                    what: format!(
                        "at least {lower} neighbour pairs ({:.2} GB of output, limit {:.2} GB): lower the radius or use fewer points",
                        (lower * BYTES_PER_PAIR) as f64 / 1e9,
                        limit as f64 / 1e9
                    ),
                });
            }
            csr::build(&s.cells, None, skip_self, limit)
        }
        match &self.inner {
            AnySearch::D1(s) => run(s, skip_self, limit),
            AnySearch::D2(s) => run(s, skip_self, limit),
            AnySearch::D3(s) => run(s, skip_self, limit),
        }
    }

    /// Neighbour lists of other points (row-major, `dim` per point, e.g. ghost or boundary
    /// particles) among the data points: row `i` lists every data point within the radius of
    /// `other[i]`, minimum image when periodic. `include_self` does not apply.
    pub fn query(&self, other: &[f64]) -> Result<Csr, SphError> {
        let limit = self.limit();
        fn run<const D: usize>(s: &Search<D>, other: &[f64], limit: u128) -> Result<Csr, SphError> {
            with_points::<D, _>(other, &s.cells.geom.box_len, "other", |q| csr::build(&s.cells, Some(q), false, limit))?
        }
        match &self.inner {
            AnySearch::D1(s) => run(s, other, limit),
            AnySearch::D2(s) => run(s, other, limit),
            AnySearch::D3(s) => run(s, other, limit),
        }
    }
}

/// Neighbour lists of `points` (row-major, `dim` in 1..=3 coordinates per point) within
/// `radius`: build a [`NeighbourSearch`] and search the points among themselves.
///
/// Errors as [`NeighbourSearch::new`] and [`NeighbourSearch::neighbours`].
pub fn neighbours(points: &[f64], dim: usize, radius: f64, opts: &NeighbourOptions) -> Result<Csr, SphError> {
    NeighbourSearch::new(points, dim, radius, opts)?.neighbours()
}

#[cfg(test)]
mod tests;
