//! The cell list against a brute-force search, on seeded random point sets.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::*;

/// The search of row-major `points` among themselves (validated here, as every caller must).
fn neighbours(points: &[f64], dim: usize, radius: f64, opts: &NeighbourOptions) -> Result<Neighbours, SphError> {
    super::neighbours(&Particles::new(points, dim)?, radius, opts)
}

/// All pairs, the same distance formula: the reference.
fn brute(points: &[f64], queries: &[f64], dim: usize, radius: f64, box_len: &[f64], skip_self: bool) -> Neighbours {
    let t = geometry::r2_threshold(radius);
    let wrap = |x: f64, l: f64| {
        if l.is_finite() && !(0.0..l).contains(&x) {
            x - l * (x / l).floor()
        } else {
            x
        }
    };
    let mut indptr = vec![0usize];
    let (mut indices, mut distances) = (Vec::new(), Vec::new());
    for (i, q) in queries.chunks(dim).enumerate() {
        for (j, p) in points.chunks(dim).enumerate() {
            if skip_self && i == j {
                continue;
            }
            let mut r2 = 0.0;
            for a in 0..dim {
                let l = box_len[a];
                let mut d = wrap(q[a], l) - wrap(p[a], l);
                if d > 0.5 * l {
                    d -= l;
                } else if d < -0.5 * l {
                    d += l;
                }
                r2 += d * d;
            }
            if r2 <= t {
                indices.push(j);
                distances.push(r2.sqrt());
            }
        }
        indptr.push(indices.len());
    }
    Neighbours { pattern: Pattern::try_new(points.len() / dim, indptr, indices).unwrap(), distances }
}

fn random_points(rng: &mut StdRng, n: usize, dim: usize, scale: f64, lattice: bool) -> Vec<f64> {
    (0..n * dim)
        .map(|_| if lattice { rng.random_range(0..6) as f64 * scale } else { rng.random::<f64>() * 6.0 * scale })
        .collect()
}

fn check(points: &[f64], dim: usize, radius: f64, opts: &NeighbourOptions) {
    let box_len: Vec<f64> = opts.periodic.clone().unwrap_or(vec![f64::INFINITY; dim]);
    let got = neighbours(points, dim, radius, opts).unwrap();
    let want = brute(points, points, dim, radius, &box_len, !opts.include_self);
    assert_eq!(got, want, "dim {dim} radius {radius} opts {opts:?}");
    let search = NeighbourSearch::new(&Particles::new(points, dim).unwrap(), radius, opts).unwrap();
    assert_eq!(search.pattern().unwrap(), want.pattern, "pattern only: dim {dim} radius {radius} opts {opts:?}");
}

#[test]
fn matches_brute_force_open_and_periodic() {
    let mut rng = StdRng::seed_from_u64(7);
    for dim in 1..=3 {
        for &lattice in &[false, true] {
            for &scale in &[1.0, 1e-8, 1e8] {
                for &n in &[0usize, 1, 2, 50, 300] {
                    let pts = random_points(&mut rng, n, dim, scale, lattice);
                    for &r in &[0.5, 1.0, 2.0, 2.9] {
                        for &include_self in &[true, false] {
                            for cell_reach in 1..=3 {
                                let radius = r * scale;
                                let mut opts = NeighbourOptions {
                                    include_self,
                                    cell_reach: Some(cell_reach),
                                    ..Default::default()
                                };
                                check(&pts, dim, radius, &opts);
                                // Box of 6 * scale: points of the lattice sit on 0..5, so wrapping pairs exist.
                                opts.periodic = Some(vec![6.0 * scale; dim]);
                                check(&pts, dim, radius, &opts);
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn query_matches_brute_force() {
    let mut rng = StdRng::seed_from_u64(11);
    for dim in 1..=3 {
        let pts = random_points(&mut rng, 200, dim, 1.0, false);
        // Queries partly outside the data's bounding box.
        let q: Vec<f64> = (0..80 * dim).map(|_| rng.random::<f64>() * 10.0 - 2.0).collect();
        for periodic in [None, Some(vec![6.0; dim])] {
            let opts = NeighbourOptions { periodic: periodic.clone(), ..Default::default() };
            let s = NeighbourSearch::new(&Particles::new(&pts, dim).unwrap(), 1.3, &opts).unwrap();
            let box_len = periodic.unwrap_or(vec![f64::INFINITY; dim]);
            let q = Particles::new(&q, dim).unwrap();
            let want = brute(&pts, q.points(), dim, 1.3, &box_len, false);
            assert_eq!(s.query(&q).unwrap(), want);
            assert_eq!(s.query_pattern(&q).unwrap(), want.pattern);
        }
    }
}

#[test]
fn sparse_grid_for_spread_points() {
    // Two clusters 1e12 apart with a tiny radius: far too many cells for a dense table.
    let mut rng = StdRng::seed_from_u64(3);
    let mut pts: Vec<f64> = (0..300).map(|_| rng.random::<f64>()).collect();
    pts.extend((0..300).map(|_| 1e12 + rng.random::<f64>()));
    for dim in 1..=3 {
        let p = &pts[..(600 / dim) * dim];
        check(p, dim, 0.05, &NeighbourOptions::default());
    }
}

/// The fullest cell of the search's cell list and its cells per axis.
fn cell_shape(s: &NeighbourSearch) -> (usize, Vec<i64>) {
    match &s.inner {
        AnySearch::D1(s) => (s.cells.fullest_cell(), s.cells.geom.cells_per_axis().to_vec()),
        AnySearch::D2(s) => (s.cells.fullest_cell(), s.cells.geom.cells_per_axis().to_vec()),
        AnySearch::D3(s) => (s.cells.fullest_cell(), s.cells.geom.cells_per_axis().to_vec()),
    }
}

#[test]
fn an_outlier_leaves_the_cells_of_the_bulk_alone() {
    // Points in the unit cube and one stray particle far away: the bulk keeps cells of the
    // radius's size (the fullest cell as without the stray one), and the cells per axis stay
    // within a few per particle, however far the stray particle is.
    let mut rng = StdRng::seed_from_u64(17);
    for dim in 1..=3 {
        let n = [20_000, 40_000, 40_000][dim - 1];
        let radius = [1e-4, 0.01, 0.05][dim - 1];
        let bulk: Vec<f64> = (0..n * dim).map(|_| rng.random::<f64>()).collect();
        let alone = NeighbourSearch::new(&Particles::new(&bulk, dim).unwrap(), radius, &Default::default()).unwrap();
        let (fullest, _) = cell_shape(&alone);
        for far in [1e15, -1e15, 1e300, f64::MAX] {
            let mut pts = bulk.clone();
            pts.extend(std::iter::repeat_n(far, dim));
            let s = NeighbourSearch::new(&Particles::new(&pts, dim).unwrap(), radius, &Default::default()).unwrap();
            let (with_stray, cells) = cell_shape(&s);
            assert!(
                with_stray <= 2 * fullest,
                "dim {dim}, stray at {far:e}: {with_stray} in a cell, {fullest} without it"
            );
            assert!(cells.iter().all(|&c| c as usize <= 6 * (n + 1)), "dim {dim}, stray at {far:e}: {cells:?} cells");
        }
    }
}

#[test]
fn points_far_apart_match_brute_force() {
    // Clusters and single points spread over the whole float64 range, on axes cut into runs:
    // the lists are those of the brute-force search, also for queries between and beside the
    // clusters.
    let mut rng = StdRng::seed_from_u64(19);
    for dim in 1..=3 {
        let mut pts = random_points(&mut rng, 200, dim, 1.0, false);
        for centre in [1e12, -1e15, 3e15, 1e200] {
            // a grid of 1/8 is exact near 1e15 (whose ulp is 1/8)
            pts.extend((0..60 * dim).map(|_| centre + rng.random_range(0..48) as f64 / 8.0));
        }
        for far in [1e300, -1e300, f64::MAX, -f64::MAX, 7.0, 9.5] {
            pts.extend((0..dim).map(|a| if a == 0 { far } else { 1.0 }));
        }
        let n = pts.len() / dim;
        let mut queries: Vec<f64> = Vec::new();
        for k in 0..n {
            // each point, moved by up to a radius and a half along every axis
            queries.extend((0..dim).map(|a| pts[k * dim + a] + (rng.random::<f64>() - 0.5) * 3.0));
        }
        queries.extend([0.5e12 + 3.0, -0.5e15, 1e15, 0.0].iter().flat_map(|&x| std::iter::repeat_n(x, dim)));
        for &r in &[0.5, 1.0, 2.0] {
            for cell_reach in 1..=3 {
                for include_self in [true, false] {
                    let opts = NeighbourOptions { include_self, cell_reach: Some(cell_reach), ..Default::default() };
                    check(&pts, dim, r, &opts);
                }
                let opts = NeighbourOptions { cell_reach: Some(cell_reach), ..Default::default() };
                let s = NeighbourSearch::new(&Particles::new(&pts, dim).unwrap(), r, &opts).unwrap();
                let q = Particles::new(&queries, dim).unwrap();
                let want = brute(&pts, q.points(), dim, r, &vec![f64::INFINITY; dim], false);
                assert_eq!(s.query(&q).unwrap(), want, "dim {dim} radius {r} cell_reach {cell_reach}");
            }
        }
    }
}

#[test]
fn bad_input_is_an_error() {
    let o = NeighbourOptions::default();
    assert!(matches!(neighbours(&[0.0, 1.0], 4, 1.0, &o), Err(SphError::InvalidArgument { argument: "points", .. })));
    assert!(matches!(
        neighbours(&[0.0, f64::NAN], 1, 1.0, &o),
        Err(SphError::InvalidArgument { argument: "points", .. })
    ));
    assert!(matches!(
        neighbours(&[0.0, 1.0, 2.0], 2, 1.0, &o),
        Err(SphError::InvalidArgument { argument: "points", .. })
    ));
    for r in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(neighbours(&[0.0], 1, r, &o), Err(SphError::InvalidArgument { argument: "radius", .. })));
    }
    // a radius whose square overflows would miss neighbours whose squared distance does
    for (points, dim, r) in [(&[0.0, 1e160][..], 1, 1e200), (&[0.0, 0.0, 0.0, 1e155, 0.0, 0.0][..], 3, 1e156)] {
        assert!(matches!(neighbours(points, dim, r, &o), Err(SphError::InvalidArgument { argument: "radius", .. })));
    }
    // at the largest radius, pairs as far apart as it are found on all three axes at once
    const { assert!((3.0 * MAX_RADIUS * MAX_RADIUS).is_finite()) };
    let d = MAX_RADIUS / 3f64.sqrt() * (1.0 - 1e-12);
    let found = neighbours(&[0.0, 0.0, 0.0, d, d, -d], 3, MAX_RADIUS, &o).unwrap();
    assert_eq!(found.pattern.nnz(), 4);
    let p = NeighbourOptions { periodic: Some(vec![1.0]), ..Default::default() };
    assert!(matches!(neighbours(&[0.0], 1, 0.6, &p), Err(SphError::InvalidArgument { argument: "periodic", .. })));
    let p = NeighbourOptions { periodic: Some(vec![1.0, 1.0]), ..Default::default() };
    assert!(matches!(neighbours(&[0.0], 1, 0.1, &p), Err(SphError::InvalidArgument { argument: "periodic", .. })));
}

#[test]
fn memory_cap_is_checked_before_allocating() {
    // 20k points in a unit square, radius spanning it: 4e8 pairs; the lower bound alone refuses.
    let mut rng = StdRng::seed_from_u64(5);
    let pts: Vec<f64> = (0..40_000).map(|_| rng.random::<f64>()).collect();
    let o = NeighbourOptions { max_bytes: Some(1 << 30), ..Default::default() };
    assert!(matches!(neighbours(&pts, 2, 2.0, &o), Err(SphError::OutOfMemory { .. })));
    // The exact count also refuses when the lists would only just exceed the cap.
    let full = neighbours(&pts[..2000], 2, 0.1, &NeighbourOptions::default()).unwrap();
    let need = full.pattern.nnz() as u128 * bytes_per_pair(true);
    let o = NeighbourOptions { max_bytes: Some(need - 1), ..Default::default() };
    assert!(matches!(neighbours(&pts[..2000], 2, 0.1, &o), Err(SphError::OutOfMemory { .. })));
    let o = NeighbourOptions { max_bytes: Some(need), ..Default::default() };
    assert_eq!(neighbours(&pts[..2000], 2, 0.1, &o).unwrap(), full);
}

#[test]
fn same_result_whatever_the_thread_count() {
    let mut rng = StdRng::seed_from_u64(9);
    let pts: Vec<f64> = (0..3 * 20_000).map(|_| rng.random::<f64>() * 30.0).collect();
    let o = NeighbourOptions::default();
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let a = one.install(|| neighbours(&pts, 3, 1.5, &o).unwrap());
    let b = neighbours(&pts, 3, 1.5, &o).unwrap();
    assert!(a.pattern.nnz() > 20_000);
    assert_eq!(a, b);
}

#[test]
fn baseline_and_avx2_paths_agree() {
    use std::sync::atomic::Ordering;
    let mut rng = StdRng::seed_from_u64(11);
    for dim in 1..=3 {
        // Enough points per cell that cells are gathered and masked.
        let n = [4000, 6000, 8000][dim - 1];
        let pts: Vec<f64> = (0..n * dim).map(|_| rng.random::<f64>() * 20.0).collect();
        let opts = NeighbourOptions::default();
        let fast = neighbours(&pts, dim, 2.6, &opts).unwrap();
        crate::simd::FORCE_BASELINE.store(true, Ordering::Relaxed);
        let base = neighbours(&pts, dim, 2.6, &opts);
        crate::simd::FORCE_BASELINE.store(false, Ordering::Relaxed);
        assert_eq!(fast, base.unwrap(), "dim {dim}");
    }
}

#[test]
fn bitmap_and_radix_gathers_agree() {
    use rand::seq::SliceRandom;
    // 2D, about ten points per cell. In cell-major order the candidates of a cell have indices
    // in a narrow span (sorted through the bitmap); shuffled, they span the whole set (sorted
    // by the radix sort). Relabelled, the two searches must give the same lists.
    let mut rng = StdRng::seed_from_u64(5);
    let n = 100_000;
    let mut pts: Vec<[f64; 2]> = (0..n).map(|_| [rng.random::<f64>() * 100.0, rng.random::<f64>() * 100.0]).collect();
    pts.sort_by(|a, b| (a[0].floor(), a[1].floor()).partial_cmp(&(b[0].floor(), b[1].floor())).unwrap());
    let mut perm: Vec<usize> = (0..n).collect();
    perm.shuffle(&mut rng);
    let sorted: Vec<f64> = pts.iter().flatten().copied().collect();
    let shuffled: Vec<f64> = perm.iter().flat_map(|&i| pts[i]).collect();
    let opts = NeighbourOptions::default();
    let a = neighbours(&sorted, 2, 1.0, &opts).unwrap();
    let b = neighbours(&shuffled, 2, 1.0, &opts).unwrap();
    assert_eq!(a.pattern.nnz(), b.pattern.nnz());
    assert!(a.pattern.nnz() > 20 * n);
    for (k, &i) in perm.iter().enumerate() {
        let span = b.pattern.span(k);
        let mut row: Vec<(usize, f64)> = span.map(|t| (perm[b.pattern.indices()[t]], b.distances[t])).collect();
        row.sort_by_key(|&(j, _)| j);
        let want: Vec<(usize, f64)> = a.pattern.span(i).map(|t| (a.pattern.indices()[t], a.distances[t])).collect();
        assert_eq!(row, want, "point {i}");
    }
}

#[test]
fn a_pooled_search_reuses_the_buffers_it_was_given() {
    let mut rng = StdRng::seed_from_u64(13);
    let pts: Vec<f64> = (0..2 * 5000).map(|_| rng.random::<f64>() * 50.0).collect();
    let p = Particles::new(&pts, 2).unwrap();
    let search = NeighbourSearch::new(&p, 2.0, &NeighbourOptions::default()).unwrap();
    let want = search.neighbours().unwrap();
    let pool = BufferPool::new();
    let (indices, distances) = (vec![usize::MAX; 2 * want.pattern.nnz()], vec![f64::NAN; 2 * want.pattern.nnz()]);
    let (at_i, at_d) = (indices.as_ptr(), distances.as_ptr());
    pool.give(indices);
    pool.give(distances);
    let (pattern, dist) = search.search_pooled(None, true, Some(&pool), &crate::interrupt::NEVER).unwrap();
    // The poisoned buffers were taken and overwritten in full.
    assert_eq!((pattern.indices().as_ptr(), dist.as_ref().unwrap().as_ptr()), (at_i, at_d));
    assert_eq!(Neighbours { pattern, distances: dist.unwrap() }, want);
    assert_eq!(pool.release(), 0);
}
