//! [`advancing_front`]: a domain filled outward from its boundary particles.

use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{NodeField, SeparationGrid};
use crate::error::SphError;
use crate::interrupt::Interrupt;

/// A candidate at exactly its parent's spacing from the parent must pass the separation test
/// despite rounding: the test radius is the spacing shrunk by this factor.
const ROUNDING: f64 = 1.0 - 1e-9;
/// Points processed between interrupt checks.
const CHECK_EVERY: usize = 1 << 14;

/// What an advancing-front fill needs besides its seeds.
#[derive(Debug)]
pub struct Front<'a, const D: usize> {
    /// The box the points stay in (the domain's bounding box, with some room).
    pub lo: [f64; D],
    pub hi: [f64; D],
    /// The wanted spacing (a length, positive) as a field.
    pub spacing: &'a NodeField<D>,
    /// The signed distance to the domain's boundary (negative inside) as a field.
    pub distance: &'a NodeField<D>,
    /// A candidate whose interpolated distance exceeds this is outside the domain and dropped:
    /// the interpolation's error bound (a 1-Lipschitz distance interpolated from nodes one cell
    /// diagonal away errs by at most that diagonal), so no point inside is ever dropped.
    pub margin: f64,
    /// Candidates each point proposes, evenly spread over the circle (2D) or sphere (3D) at its
    /// spacing and turned by a random rotation.
    pub candidates: usize,
    /// The random rotations' seed: the same seed gives the same points.
    pub seed: u64,
    /// The most points to generate before giving up (an error, not a truncated fill).
    pub max_points: usize,
}

/// The points that fill the domain of `front` outward from `seeds` (kept, and not returned):
/// each point, in the order accepted, proposes `front.candidates` candidates at its own
/// spacing r, and a candidate is accepted when it lies in the box, not outside the domain
/// (by `front.margin`), and no accepted point or seed lies closer than r. Every returned
/// point is therefore at least the spacing at its parent away from every other.
pub fn advancing_front<const D: usize>(
    front: &Front<'_, D>,
    seeds: &[[f64; D]],
    interrupt: &Interrupt,
) -> Result<Vec<[f64; D]>, SphError> {
    let smallest = front.spacing.min();
    if !(smallest.is_finite() && smallest > 0.0) {
        return Err(SphError::invalid("spacing", format!("must be positive everywhere, got {smallest:e}")));
    }
    if seeds.is_empty() {
        return Err(SphError::invalid("seeds", "the fill needs at least one seed point"));
    }
    if front.candidates < D {
        return Err(SphError::invalid("candidates", format!("must be at least {D}, got {}", front.candidates)));
    }
    let capacity = seeds.len().saturating_add(front.max_points);
    let mut grid = SeparationGrid::new(front.lo, front.hi, smallest * ROUNDING, front.spacing.max(), capacity)?;
    grid.reserve(capacity)?;
    for s in seeds {
        grid.insert(*s);
    }
    let directions = directions::<D>(front.candidates);
    let mut rng = ChaCha8Rng::seed_from_u64(front.seed);
    let mut i = 0;
    while i < grid.points().len() {
        if i % CHECK_EVERY == 0 {
            interrupt.check("particle generation")?;
        }
        let parent = grid.points()[i];
        let r = front.spacing.at(&parent);
        let turn = rotation::<D>(&mut rng);
        for d in &directions {
            let c: [f64; D] = std::array::from_fn(|a| parent[a] + r * (0..D).map(|b| turn[a][b] * d[b]).sum::<f64>());
            if (0..D).any(|a| !(c[a] >= front.lo[a] && c[a] <= front.hi[a]))
                || front.distance.at(&c) > front.margin
                || !grid.is_clear(&c, r * ROUNDING)
            {
                continue;
            }
            if grid.points().len() - seeds.len() >= front.max_points {
                return Err(SphError::invalid(
                    "spacing",
                    format!("the fill passed {} points, the most allowed: use a larger spacing", front.max_points),
                ));
            }
            grid.insert(c);
        }
        i += 1;
    }
    // the seeds moved out in place: a copy of the fill would need as much memory again
    let mut points = grid.into_points();
    points.drain(..seeds.len());
    Ok(points)
}

/// A uniform number in [0, 1).
fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// `k` unit vectors spread evenly: angles 2 pi j / k in 2D, a Fibonacci sphere in 3D.
fn directions<const D: usize>(k: usize) -> Vec<[f64; D]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..k)
        .map(|j| {
            let mut v = [0.0; D];
            match D {
                1 => v[0] = if j % 2 == 0 { 1.0 } else { -1.0 },
                2 => {
                    let t = std::f64::consts::TAU * j as f64 / k as f64;
                    v[0] = t.cos();
                    v[1] = t.sin();
                }
                _ => {
                    let z = 1.0 - (2.0 * j as f64 + 1.0) / k as f64;
                    let rho = (1.0 - z * z).max(0.0).sqrt();
                    let t = golden * j as f64;
                    v[0] = rho * t.cos();
                    v[1] = rho * t.sin();
                    v[2] = z;
                }
            }
            v
        })
        .collect()
}

/// A random rotation: a turn by a uniform angle in 2D, a uniform unit quaternion in 3D
/// (Shoemake 1992); the identity in 1D.
fn rotation<const D: usize>(rng: &mut ChaCha8Rng) -> [[f64; D]; D] {
    let mut m = [[0.0; D]; D];
    match D {
        1 => m[0][0] = 1.0,
        2 => {
            let (s, c) = (std::f64::consts::TAU * uniform(rng)).sin_cos();
            m[0][0] = c;
            m[0][1] = -s;
            m[1][0] = s;
            m[1][1] = c;
        }
        _ => {
            let (u1, u2, u3) = (uniform(rng), uniform(rng), uniform(rng));
            let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
            let t2 = std::f64::consts::TAU * u2;
            let t3 = std::f64::consts::TAU * u3;
            let (w, x, y, z) = (b * t3.cos(), a * t2.sin(), a * t2.cos(), b * t3.sin());
            let q = [
                [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
                [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
                [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
            ];
            for (a, row) in m.iter_mut().enumerate() {
                row.copy_from_slice(&q[a][..D]);
            }
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interrupt::NEVER;

    /// The unit disc's distance and a 0.05 spacing on an n x n grid over [-1.2, 1.2]^2.
    fn unit_disc(n: usize) -> (NodeField<2>, NodeField<2>, f64) {
        let cell = 2.4 / (n - 1) as f64;
        let lo = [-1.2, -1.2];
        let mut dist = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (x, y) = (lo[0] + cell * i as f64, lo[1] + cell * j as f64);
                dist.push((x * x + y * y).sqrt() - 1.0);
            }
        }
        let d = NodeField::new(lo, cell, [n, n], dist, "distance").unwrap();
        let s = NodeField::new(lo, cell, [n, n], vec![0.05; n * n], "spacing").unwrap();
        (d, s, cell)
    }

    /// The fill of the unit disc from its centre, with `seed` and at most `max_points`.
    fn fill_disc(n: usize, seed: u64, max_points: usize) -> Result<Vec<[f64; 2]>, SphError> {
        let (d, s, cell) = unit_disc(n);
        let front = Front {
            lo: [-1.2, -1.2],
            hi: [1.2, 1.2],
            spacing: &s,
            distance: &d,
            margin: cell * 2f64.sqrt(),
            candidates: 12,
            seed,
            max_points,
        };
        advancing_front(&front, &[[0.0, 0.0]], &NEVER)
    }

    #[test]
    fn fills_a_disc_with_separated_points_deterministically() {
        let a = fill_disc(49, 7, 100_000).unwrap();
        assert_eq!(a, fill_disc(49, 7, 100_000).unwrap());
        assert_ne!(a, fill_disc(49, 8, 100_000).unwrap());
        // about one point per 0.05^2 * (a packing factor near 1), over an area of pi
        let inside = a.iter().filter(|p| p[0] * p[0] + p[1] * p[1] < 1.0).count();
        assert!(inside > 1000 && inside < 1600, "{inside} points inside");
        let mut all = a.clone();
        all.push([0.0, 0.0]);
        for (i, p) in all.iter().enumerate() {
            for q in &all[i + 1..] {
                let r = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
                assert!(r >= 0.05 * ROUNDING, "two points {r} apart");
            }
        }
    }

    #[test]
    fn stops_at_max_points_with_an_error() {
        assert!(fill_disc(25, 0, 100).is_err());
    }

    #[test]
    fn directions_are_unit_vectors() {
        for v in directions::<3>(40) {
            assert!((v.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let m = rotation::<3>(&mut rng);
        for a in 0..3 {
            for b in 0..3 {
                let dot: f64 = (0..3).map(|k| m[a][k] * m[b][k]).sum();
                assert!((dot - if a == b { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }
}
