//! A geometric nested-dissection ordering from particle positions, for the sparse LU's columns.
//!
//! Recursive bisection: cut the box of a set of particles across its widest axis at the median
//! coordinate (or halfway to the next larger coordinate, whichever leaves the smaller
//! separator); the particles within `radius` of the cut form the separator, which no coupling
//! of length `<= 2 radius` crosses; order the two halves recursively, then the separator. Leaves
//! (at most [`LEAF_SIZE`] particles, or boxes too thin to split) keep their natural order.
//! Eliminating separators last confines the fill of each half to itself: in 2D the factor of an
//! `N`-particle operator then has `O(N log N)` entries instead of COLAMD's measured `N^1.5`.
//!
//! The result depends only on the points and `radius` (leaves and separators are sorted by
//! index and the median is a value, not a position), so it is the same whatever the thread count.

use crate::error::SphError;
use crate::memory::try_vec;
use crate::particles::Particles;

/// Sets this small or smaller are not split (ordered by index).
pub const LEAF_SIZE: usize = 64;

/// Sets at least this large split their two halves on two rayon tasks.
const PARALLEL_MIN: usize = 16_384;

/// The elimination order of the particles: `perm[k]` is the particle (matrix column)
/// eliminated `k`-th.
///
/// `radius` is half the width of each separator slab. Pass the distance within which two
/// particles are coupled in `A` (the stencil radius): the slab, `2 radius` wide, then separates
/// the pattern of `A^T A`, which bounds the fill of an LU with partial pivoting.
///
/// Errors: `InvalidArgument` (argument `radius`) unless it is finite and `> 0`; `OutOfMemory`.
pub fn nested_dissection(points: &Particles, radius: f64) -> Result<Vec<usize>, SphError> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(SphError::invalid("radius", format!("must be finite and > 0, got {radius}")));
    }
    let n = points.len();
    let mut perm = try_vec(n, "a permutation of the particles")?;
    perm.extend(0..n);
    dissect(&mut perm, &Points { coords: points.points(), dim: points.dim() }, radius);
    Ok(perm)
}

struct Points<'a> {
    coords: &'a [f64],
    dim: usize,
}

impl Points<'_> {
    fn at(&self, i: usize, axis: usize) -> f64 {
        self.coords[i * self.dim + axis]
    }
}

/// Reorders `ids` in place into elimination order.
fn dissect(ids: &mut [usize], points: &Points<'_>, radius: f64) {
    let n = ids.len();
    if n <= LEAF_SIZE {
        ids.sort_unstable();
        return;
    }
    let axis = widest_axis(ids, points);
    let mut coords: Vec<f64> = ids.iter().map(|&i| points.at(i, axis)).collect();
    let (_, &mut median, above) = coords.select_nth_unstable_by(n / 2, f64::total_cmp);
    // On a lattice the slab around a cut through a row of particles and the slab around a cut
    // between two rows hold different numbers of rows (radius 1 dx: 3 or 2; 2.6 dx: 5 or 6):
    // take the cut with the smaller separator.
    let next = above.iter().copied().filter(|&x| x > median).fold(f64::INFINITY, f64::min);
    let in_slab = |cut: f64| ids.iter().filter(|&&i| (points.at(i, axis) - cut).abs() <= radius).count();
    let between = 0.5 * (median + next);
    let cut = if next.is_finite() && in_slab(between) < in_slab(median) { between } else { median };
    // One signed distance per particle decides its part (0 left, 1 right, 2 separator), so the
    // three parts are complements whatever the rounding.
    let part: Vec<u8> = ids
        .iter()
        .map(|&i| {
            let d = points.at(i, axis) - cut;
            if d < -radius {
                0
            } else if d > radius {
                1
            } else {
                2
            }
        })
        .collect();
    let n_left = part.iter().filter(|&&p| p == 0).count();
    let n_right = part.iter().filter(|&&p| p == 1).count();
    let n_sep = n - n_left - n_right;
    // A box thinner than its separator (or all points on the cut) is not worth splitting.
    if n_left == 0 || n_right == 0 || 2 * n_sep > n {
        ids.sort_unstable();
        return;
    }
    // left | right | separator, each in input order
    let mut split = Vec::with_capacity(n);
    for want in 0..3 {
        split.extend(ids.iter().zip(&part).filter(|(_, &p)| p == want).map(|(&i, _)| i));
    }
    ids.copy_from_slice(&split);
    drop((split, part, coords));
    let (left, rest) = ids.split_at_mut(n_left);
    let (right, separator) = rest.split_at_mut(n_right);
    separator.sort_unstable();
    if n >= PARALLEL_MIN {
        rayon::join(|| dissect(left, points, radius), || dissect(right, points, radius));
    } else {
        dissect(left, points, radius);
        dissect(right, points, radius);
    }
}

fn widest_axis(ids: &[usize], points: &Points<'_>) -> usize {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &i in ids {
        for a in 0..points.dim {
            let x = points.at(i, a);
            lo[a] = lo[a].min(x);
            hi[a] = hi[a].max(x);
        }
    }
    (0..points.dim).fold(0, |best, a| if hi[a] - lo[a] > hi[best] - lo[best] { a } else { best })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ordering of row-major `points` (validated here, as every caller must).
    fn nested_dissection(points: &[f64], dim: usize, radius: f64) -> Result<Vec<usize>, SphError> {
        super::nested_dissection(&Particles::new(points, dim)?, radius)
    }

    fn is_permutation(p: &[usize]) -> bool {
        let mut seen = vec![false; p.len()];
        p.iter().all(|&i| i < p.len() && !std::mem::replace(&mut seen[i], true))
    }

    fn grid(m: usize) -> Vec<f64> {
        (0..m * m).flat_map(|k| [(k % m) as f64, (k / m) as f64]).collect()
    }

    #[test]
    fn small_inputs() {
        assert_eq!(nested_dissection(&[], 2, 1.0).unwrap(), Vec::<usize>::new());
        assert_eq!(nested_dissection(&[0.5, 0.5], 2, 1.0).unwrap(), vec![0]);
        // duplicates: nothing to split, natural order
        let same = vec![1.0; 3 * 500];
        assert_eq!(nested_dissection(&same, 3, 0.1).unwrap(), (0..500).collect::<Vec<_>>());
    }

    #[test]
    fn bad_input_is_rejected() {
        assert!(matches!(
            nested_dissection(&[0.0; 4], 4, 1.0),
            Err(SphError::InvalidArgument { argument: "points", .. })
        ));
        assert!(matches!(
            nested_dissection(&[0.0; 3], 2, 1.0),
            Err(SphError::InvalidArgument { argument: "points", .. })
        ));
        assert!(matches!(
            nested_dissection(&[0.0; 2], 2, 0.0),
            Err(SphError::InvalidArgument { argument: "radius", .. })
        ));
        match nested_dissection(&[0.0, 1.0, f64::NAN, 2.0], 2, 1.0) {
            Err(SphError::InvalidArgument { argument: "points", message }) => assert!(message.contains("particle 1")),
            other => panic!("{other:?}"),
        }
    }

    /// The top separator is eliminated last and splits the rest: no pair of particles closer
    /// than 2 radius lies on opposite sides of it.
    #[test]
    fn separators_separate() {
        let m = 100;
        let pts = grid(m);
        let radius = 1.5;
        let perm = nested_dissection(&pts, 2, radius).unwrap();
        assert!(is_permutation(&perm));
        // the top cut is at x = 50 (the median of 0..100 with ties; x = 50.5 would hold 4 rows,
        // 49..=52, in its slab), separator |x - 50| <= 1.5
        let sep: Vec<usize> = perm.iter().copied().filter(|&i| (pts[2 * i] - 50.0).abs() <= radius).collect();
        assert_eq!(sep.len(), 3 * m);
        let tail = &perm[perm.len() - sep.len()..];
        let mut sorted_sep = sep.clone();
        sorted_sep.sort_unstable();
        assert_eq!(tail, sorted_sep.as_slice());
        // everything before the tail is left of the slab first, then right of it
        let head = &perm[..perm.len() - sep.len()];
        let first_right = head.iter().position(|&i| pts[2 * i] > 50.0).unwrap();
        assert!(head[..first_right].iter().all(|&i| pts[2 * i] < 50.0 - radius));
        assert!(head[first_right..].iter().all(|&i| pts[2 * i] > 50.0 + radius));
    }

    /// With radius 1 the slab around a row holds 3 rows, the slab between two rows 2: the median
    /// is x = 50, the next value 51, so the top separator is the rows 50 and 51 (cut at 50.5).
    #[test]
    fn the_cut_between_rows_is_taken_when_its_separator_is_smaller() {
        let m = 100;
        let pts = grid(m);
        let perm = nested_dissection(&pts, 2, 1.0).unwrap();
        let tail: Vec<f64> = perm[perm.len() - 2 * m..].iter().map(|&i| pts[2 * i]).collect();
        assert!(tail.iter().all(|&x| x == 50.0 || x == 51.0), "{:?}", &tail[..4]);
        assert_eq!(tail.iter().filter(|&&x| x == 50.0).count(), m);
    }

    /// Lattice coordinates at exactly the separator's edge once split a set inconsistently
    /// (`x < cut - r` and `|x - cut| <= r` disagreed after rounding).
    #[test]
    fn points_on_the_separator_edge_are_assigned_once() {
        for (m, reach) in [(250usize, 4.0), (121, 2.6), (500, 4.0), (97, 3.0)] {
            let dx = 1.0 / (m - 1) as f64;
            let pts: Vec<f64> = (0..m * m).flat_map(|k| [(k % m) as f64 * dx, (k / m) as f64 * dx]).collect();
            assert!(is_permutation(&nested_dissection(&pts, 2, reach * dx).unwrap()), "m = {m}");
        }
    }

    #[test]
    fn deterministic_and_independent_of_input_order_of_threads() {
        let pts: Vec<f64> = (0..3 * 40_000).map(|k| ((k as f64) * 0.618_033_988_7).fract()).collect();
        let a = nested_dissection(&pts, 3, 0.02).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let b = pool.install(|| nested_dissection(&pts, 3, 0.02).unwrap());
        assert_eq!(a, b);
        assert!(is_permutation(&a));
        let line: Vec<f64> = (0..1000).map(|i| i as f64).collect();
        assert!(is_permutation(&nested_dissection(&line, 1, 2.0).unwrap()));
    }
}
