//! Particle generation on a domain: point sets with a guaranteed minimum separation.
//!
//! The domain itself (its shape, its boundary parts and normals) is described by the caller;
//! the core sees it only through fields sampled on a regular background grid ([`NodeField`]):
//! the signed distance to the boundary and the wanted spacing. Two generators share one
//! incremental cell list ([`SeparationGrid`]):
//!
//! - [`advancing_front`]: fills a domain outward from seed points (its boundary particles),
//!   each accepted point proposing candidates at its own spacing, as Slak & Kosec (SIAM J. Sci.
//!   Comput. 2019) do. Deterministic for a seed.
//! - [`thin`]: keeps, in the given order, each point no closer than its spacing to one kept
//!   before it (boundary particles from a dense sample of a curved surface).

mod field;
mod front;
mod polygon;
mod separation;
mod thin;

pub use field::NodeField;
pub use front::{advancing_front, Front};
pub use polygon::polygon_distance;
pub use separation::SeparationGrid;
pub use thin::thin;

/// Points of dimension `D` from a row-major slice of `n * D` coordinates.
pub fn points_from_flat<const D: usize>(flat: &[f64]) -> Vec<[f64; D]> {
    flat.chunks_exact(D).map(|c| std::array::from_fn(|a| c[a])).collect()
}
