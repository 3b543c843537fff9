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

/// The points' coordinates in a row, in the points' own memory (no copy: a fill's points may
/// take most of what the process has).
pub fn points_into_flat<const D: usize>(points: Vec<[f64; D]>) -> Vec<f64> {
    let mut points = std::mem::ManuallyDrop::new(points);
    let (ptr, len, capacity) = (points.as_mut_ptr(), points.len(), points.capacity());
    // SAFETY: [f64; D] is D f64s with f64's alignment, so the allocation of `capacity` points
    // is exactly that of `capacity * D` f64s, and its first `len * D` are initialised; the
    // original vector is never dropped.
    unsafe { Vec::from_raw_parts(ptr.cast::<f64>(), len * D, capacity * D) }
}

#[cfg(test)]
mod tests {
    #[test]
    fn points_and_their_flat_coordinates_round_trip() {
        let flat: Vec<f64> = (0..12).map(f64::from).collect();
        let points = super::points_from_flat::<3>(&flat);
        assert_eq!(points[1], [3.0, 4.0, 5.0]);
        let mut grown = points.clone();
        grown.reserve(100); // a capacity beyond the length is carried over too
        assert_eq!(super::points_into_flat(grown), flat);
        assert!(super::points_into_flat::<2>(Vec::new()).is_empty());
    }
}
