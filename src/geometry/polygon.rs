//! [`polygon_distance`]: the signed distance to a polygon with holes, in parallel.

use rayon::prelude::*;

use crate::error::SphError;

/// Below this many points the distances are computed on the calling thread.
const PARALLEL_POINTS: usize = 1 << 14;

/// The signed distance (negative inside) from each 2D point to the polygon whose edges run
/// from `starts[e]` to `ends[e]`: the nearest edge gives the magnitude, and the even-odd rule
/// over all edges (the outline's and the holes') the sign, so a point in a hole is outside.
pub fn polygon_distance(points: &[[f64; 2]], starts: &[[f64; 2]], ends: &[[f64; 2]]) -> Result<Vec<f64>, SphError> {
    if starts.len() != ends.len() || starts.is_empty() {
        return Err(SphError::invalid("edges", "need one end per start, and at least one edge"));
    }
    let one = |p: &[f64; 2]| -> f64 {
        let mut nearest = f64::INFINITY;
        let mut inside = false;
        for (a, b) in starts.iter().zip(ends) {
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let (px, py) = (p[0] - a[0], p[1] - a[1]);
            let t = ((px * ex + py * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
            let (dx, dy) = (px - t * ex, py - t * ey);
            nearest = nearest.min(dx * dx + dy * dy);
            if (a[1] > p[1]) != (b[1] > p[1]) && p[0] < a[0] + (p[1] - a[1]) * ex / ey {
                inside = !inside;
            }
        }
        if inside {
            -nearest.sqrt()
        } else {
            nearest.sqrt()
        }
    };
    Ok(if points.len() < PARALLEL_POINTS {
        points.iter().map(one).collect()
    } else {
        points.par_iter().map(one).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_square_with_a_hole() {
        let outline = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let hole = [[0.4, 0.4], [0.6, 0.4], [0.6, 0.6], [0.4, 0.6]];
        let mut starts = Vec::new();
        let mut ends = Vec::new();
        for ring in [&outline[..], &hole[..]] {
            for k in 0..ring.len() {
                starts.push(ring[k]);
                ends.push(ring[(k + 1) % ring.len()]);
            }
        }
        let d = polygon_distance(&[[0.1, 0.5], [0.5, 0.5], [1.5, 0.5], [0.3, 0.5]], &starts, &ends).unwrap();
        let expected = [-0.1, 0.1, 0.5, -0.1];
        for (got, want) in d.iter().zip(expected) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }
}
