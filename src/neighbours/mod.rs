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
//! Particles are binned into cells of width at least `radius / cell_reach` (`cell_reach` cells searched on
//! each side: [`default_cell_reach`] per dimension, chosen by measurement, see `docs/neighbours.md`)
//! and sorted by cell, so that one row of cells along the last axis is one contiguous slice of
//! particles. The dimension is a const generic, so the 1D search runs 1D loops. The CSR lists are
//! built in two parallel passes over the rows (count, then fill: `build.rs`) with no allocation
//! per row; the total is checked against the available memory before the lists are allocated.
//! Rows come back in the caller's order and do not depend on the number of threads.
//!
//! The result is a [`Pattern`] (the lists), with the distances when asked for
//! ([`NeighbourSearch::neighbours`]); the operators are assembled on the pattern alone
//! ([`NeighbourSearch::pattern`]), which skips the distances' square roots and memory.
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
//! use sphkit::Particles;
//! // Four points on a line, spacing 1: with radius 1 each sees itself and its lattice neighbours.
//! let points = Particles::new(&[0.0, 1.0, 2.0, 3.0], 1).unwrap();
//! let found = neighbours(&points, 1.0, &NeighbourOptions::default()).unwrap();
//! assert_eq!(found.pattern.indptr(), &[0, 2, 5, 8, 10]);
//! assert_eq!(found.pattern.row(0), &[0, 1]);
//! assert_eq!(&found.distances[..2], &[0.0, 1.0]);
//! ```

mod build;
mod cell_list;
mod count;
mod fill;
mod gather;
mod geometry;
mod masks;
pub mod pool;
mod queries;
mod radix;
mod screen;
mod sink;

use crate::interrupt::{Interrupt, NEVER};
use build::{Limit, Request};
use cell_list::CellList;
use geometry::Geometry;
use rayon::prelude::*;

pub use build::bytes_per_pair;
pub use pool::BufferPool;

use crate::error::SphError;
use crate::memory::try_vec;
use crate::particles::Particles;
use crate::sparse::Pattern;

/// Cells searched on each side of a query's cell in `dim` dimensions (cell width radius /
/// `cell_reach`). Chosen by measurement on jittered lattices with about 77 neighbours per particle
/// (docs/neighbours.md): 1 in every dimension (in 1D `cell_reach` 2 is about 5% slower).
pub fn default_cell_reach(dim: usize) -> usize {
    let _ = dim;
    1
}

/// The largest radius a search takes, about `sqrt(f64::MAX) / 2`: within it the squared
/// distance of any pair of neighbours (summed over at most three axes) is finite, so the test on
/// squared distances decides every pair exactly. Beyond it a neighbour's squared distance can
/// overflow to infinity and the pair would be missed.
pub const MAX_RADIUS: f64 = 6.7e153;

/// Options of a neighbour search.
#[derive(Clone, Debug, PartialEq)]
pub struct NeighbourOptions {
    /// Whether row `i` lists `i` itself (at distance 0). Only for searches of the data itself.
    pub include_self: bool,
    /// Box length per axis (`dim` entries; `f64::INFINITY` for an open axis), or `None`.
    pub periodic: Option<Vec<f64>>,
    /// Cap on the bytes of output ([`bytes_per_pair`] per pair); `None` uses the memory the
    /// system reports available (or no cap where it cannot tell; allocation failure is still an
    /// error).
    pub max_bytes: Option<u128>,
    /// Cells searched on each side (cell width radius / cell_reach); `None` for [`default_cell_reach`].
    pub cell_reach: Option<usize>,
}

impl Default for NeighbourOptions {
    fn default() -> Self {
        NeighbourOptions { include_self: true, periodic: None, max_bytes: None, cell_reach: None }
    }
}

/// Neighbour lists with their distances: row `i` of `pattern` lists the neighbours of query
/// `i` in ascending order, and `distances` holds `|x_i - x_j|` (minimum image when periodic,
/// each `<= radius`) entry by entry.
#[derive(Clone, Debug, PartialEq)]
pub struct Neighbours {
    pub pattern: Pattern,
    pub distances: Vec<f64>,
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
/// ([`NeighbourSearch::neighbours`], [`NeighbourSearch::pattern`]) or other points
/// ([`NeighbourSearch::query`], [`NeighbourSearch::query_pattern`]).
#[derive(Clone, Debug)]
pub struct NeighbourSearch {
    inner: AnySearch,
    dim: usize,
    radius: f64,
    opts: NeighbourOptions,
}

/// Run `f` on the (validated) `points` as fixed-size arrays: the particles' memory itself for
/// an open box, a copy wrapped into the box when periodic.
fn with_points<const D: usize, R>(
    points: &Particles,
    box_len: &[f64; D],
    f: impl FnOnce(&[[f64; D]]) -> Result<R, SphError>,
) -> Result<R, SphError> {
    let (arrays, rest) = points.points().as_chunks::<D>();
    debug_assert!(rest.is_empty() && points.dim() == D);
    if box_len.iter().all(|l| l.is_infinite()) {
        return f(arrays);
    }
    let mut wrapped = try_vec::<[f64; D]>(arrays.len(), "the points")?;
    arrays.par_iter().map(|p| std::array::from_fn(|a| wrap(p[a], box_len[a]))).collect_into_vec(&mut wrapped);
    f(&wrapped)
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

fn build_search<const D: usize>(
    points: &Particles,
    radius: f64,
    box_len: [f64; D],
    cell_reach: usize,
) -> Result<Search<D>, SphError> {
    let cells = with_points::<D, _>(points, &box_len, |pts| {
        CellList::build(Geometry::new(pts, radius, box_len, cell_reach)?, pts)
    })?;
    Ok(Search { cells })
}

impl NeighbourSearch {
    /// Build the cell list over `points` for searches within `radius`.
    ///
    /// Errors (all [`SphError::InvalidArgument`]): `radius` not finite and > 0, below
    /// sqrt(f64::MIN_POSITIVE) or above [`MAX_RADIUS`]; `periodic`
    /// with other than `dim` entries, an entry not > 0 (NaN included), or `radius > L/2` on a
    /// periodic axis; `cell_reach` outside 1..=8.
    pub fn new(points: &Particles, radius: f64, opts: &NeighbourOptions) -> Result<NeighbourSearch, SphError> {
        let dim = points.dim();
        if !(radius.is_finite() && radius > 0.0) {
            return Err(SphError::invalid("radius", format!("must be finite and > 0, got {radius}")));
        }
        if radius * radius < f64::MIN_POSITIVE {
            // below this, squared distances underflow to zero and far pairs would pass the test
            return Err(SphError::invalid(
                "radius",
                format!(
                    "{radius:e} is below {:.2e}: its square underflows in float64, so distances that small cannot be \
                     compared; rescale the coordinates (divide them by the radius)",
                    f64::MIN_POSITIVE.sqrt()
                ),
            ));
        }
        if radius > MAX_RADIUS {
            // above this, squared distances of neighbours can overflow and those pairs would be missed
            return Err(SphError::invalid(
                "radius",
                format!(
                    "{radius:e} is above {MAX_RADIUS:e}: squared distances within it overflow float64, so such \
                     distances cannot be compared; rescale the coordinates (divide them by the radius)"
                ),
            ));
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
        let cell_reach = opts.cell_reach.unwrap_or_else(|| default_cell_reach(dim));
        if cell_reach == 0 || cell_reach > 8 {
            return Err(SphError::invalid("cell_reach", format!("must be in 1..=8, got {cell_reach}")));
        }
        let inner = match dim {
            1 => AnySearch::D1(build_search::<1>(points, radius, [box_len[0]], cell_reach)?),
            2 => AnySearch::D2(build_search::<2>(points, radius, [box_len[0], box_len[1]], cell_reach)?),
            _ => AnySearch::D3(build_search::<3>(points, radius, box_len, cell_reach)?),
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

    /// Neighbour lists of the data points among themselves (`include_self` as built), with
    /// their distances.
    ///
    /// [`SphError::OutOfMemory`] if the lists would exceed the memory limit: a cheap lower bound
    /// is checked before any distance is computed, the exact count before allocating.
    pub fn neighbours(&self) -> Result<Neighbours, SphError> {
        let (pattern, distances) = self.search_pooled(None, true, None, &NEVER)?;
        Ok(Neighbours { pattern, distances: distances.unwrap_or_default() })
    }

    /// The neighbour lists of the data points among themselves, without distances.
    ///
    /// Errors as [`NeighbourSearch::neighbours`].
    pub fn pattern(&self) -> Result<Pattern, SphError> {
        Ok(self.search_pooled(None, false, None, &NEVER)?.0)
    }

    /// Neighbour lists of other points (ghost or boundary particles) among the data points,
    /// with distances: row `i` lists every data point within the radius of `other`'s point `i`,
    /// minimum image when periodic. `include_self` does not apply.
    ///
    /// Errors: `InvalidArgument` (argument `other`) when its dimension differs; as
    /// [`NeighbourSearch::neighbours`].
    pub fn query(&self, other: &Particles) -> Result<Neighbours, SphError> {
        let (pattern, distances) = self.search_pooled(Some(other), true, None, &NEVER)?;
        Ok(Neighbours { pattern, distances: distances.unwrap_or_default() })
    }

    /// [`NeighbourSearch::query`] without distances.
    pub fn query_pattern(&self, other: &Particles) -> Result<Pattern, SphError> {
        Ok(self.search_pooled(Some(other), false, None, &NEVER)?.0)
    }

    /// The general search: of `other` (or the data itself when `None`), with distances if
    /// `distances`, output buffers taken from `pool` when one fits (for callers that give the
    /// buffers of dropped results back to it); `interrupt`, when raised, ends it early.
    ///
    /// Errors as [`NeighbourSearch::query`]; `Interrupted` once `interrupt` is raised.
    pub fn search_pooled(
        &self,
        other: Option<&Particles>,
        distances: bool,
        pool: Option<&BufferPool>,
        interrupt: &Interrupt,
    ) -> Result<(Pattern, Option<Vec<f64>>), SphError> {
        if let Some(o) = other {
            if o.dim() != self.dim {
                return Err(SphError::invalid(
                    "other",
                    format!("has {} coordinates per point, the data {}", o.dim(), self.dim),
                ));
            }
        }
        let request = Request {
            skip_self: other.is_none() && !self.opts.include_self,
            distances,
            limit: self.opts.max_bytes.map_or(Limit::Available, Limit::Bytes),
            pool,
            interrupt,
        };
        match &self.inner {
            AnySearch::D1(s) => s.run(other, &request),
            AnySearch::D2(s) => s.run(other, &request),
            AnySearch::D3(s) => s.run(other, &request),
        }
    }
}

impl<const D: usize> Search<D> {
    fn run(&self, other: Option<&Particles>, request: &Request<'_>) -> Result<(Pattern, Option<Vec<f64>>), SphError> {
        match other {
            Some(o) => {
                with_points::<D, _>(o, &self.cells.geom.box_len, |q| build::build(&self.cells, Some(q), request))
            }
            None => {
                self.check_lower_bound(request)?;
                build::build(&self.cells, None, request)
            }
        }
    }

    /// Refuse a self-search early, before any distance is computed, when even a lower bound of
    /// its pairs exceeds the memory limit. The bound is refined on a grid whose cells fit in the
    /// radius (a cheap binning) only when the candidates could exceed the limit.
    fn check_lower_bound(&self, request: &Request<'_>) -> Result<(), SphError> {
        let per_pair = bytes_per_pair(request.distances);
        let n = self.cells.len() as u128;
        let self_pairs = if request.skip_self { n } else { 0 };
        let mut lower = self.cells.pair_lower_bound() - self_pairs;
        let candidates = |limit: u128| {
            self.cells.candidate_upper_bound(limit / per_pair + self_pairs).saturating_sub(self_pairs) * per_pair
        };
        let worst = n * n * per_pair;
        let Some(limit) = request.limit.exceeded_by(worst) else { return Ok(()) };
        if lower * per_pair <= limit && candidates(limit) > limit && !self.cells.geom.cell_within_radius() {
            let points = self.cells.points_in_cell_order()?;
            let g = self.cells.geom.fine(&points)?;
            lower = CellList::build(g, &points)?.pair_lower_bound() - self_pairs;
        }
        if lower * per_pair > limit {
            return Err(build::too_many_pairs(lower, request.distances, limit, true));
        }
        Ok(())
    }
}

/// Neighbour lists of `points` within `radius`, with distances: build a [`NeighbourSearch`]
/// and search the points among themselves.
///
/// Errors as [`NeighbourSearch::new`] and [`NeighbourSearch::neighbours`].
pub fn neighbours(points: &Particles, radius: f64, opts: &NeighbourOptions) -> Result<Neighbours, SphError> {
    NeighbourSearch::new(points, radius, opts)?.neighbours()
}

#[cfg(test)]
mod tests;
