//! [`polygon_distance`]: the signed distance to a polygon with holes, in parallel.

use rayon::prelude::*;

use crate::error::SphError;
use crate::interrupt::Interrupt;
use crate::memory::try_filled;

/// Below this many points the distances are computed on the calling thread.
const PARALLEL_POINTS: usize = 1 << 14;

/// The signed distance (negative inside) from each 2D point to the polygon whose edges run
/// from `starts[e]` to `ends[e]`: the nearest edge gives the magnitude, and the even-odd rule
/// over all edges (the outline's and the holes') the sign, so a point in a hole is outside.
/// Stops with [`SphError::Interrupted`] between blocks of points once `interrupt` is raised.
pub fn polygon_distance(
    points: &[[f64; 2]],
    starts: &[[f64; 2]],
    ends: &[[f64; 2]],
    interrupt: &Interrupt,
) -> Result<Vec<f64>, SphError> {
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
    let mut out = try_filled(points.len(), 0.0, "the polygon distances")?;
    // blocks of points short enough that Ctrl-C is seen within milliseconds of any polygon
    let block = (BLOCK_WORK / starts.len()).clamp(1, PARALLEL_POINTS);
    let fill = |(o, p): (&mut [f64], &[[f64; 2]])| {
        if !interrupt.is_raised() {
            o.iter_mut().zip(p).for_each(|(d, p)| *d = one(p));
        }
    };
    if points.len() < PARALLEL_POINTS {
        out.chunks_mut(block).zip(points.chunks(block)).for_each(fill);
    } else {
        out.par_chunks_mut(block).zip(points.par_chunks(block)).for_each(fill);
    }
    interrupt.check("the polygon distances")?;
    Ok(out)
}

/// Point-edge pairs per block of [`polygon_distance`] (about a millisecond of one core).
const BLOCK_WORK: usize = 1 << 20;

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
        let d = polygon_distance(
            &[[0.1, 0.5], [0.5, 0.5], [1.5, 0.5], [0.3, 0.5]],
            &starts,
            &ends,
            &crate::interrupt::NEVER,
        )
        .unwrap();
        let expected = [-0.1, 0.1, 0.5, -0.1];
        for (got, want) in d.iter().zip(expected) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }
}
