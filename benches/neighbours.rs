//! Criterion benches of the neighbour search: a jittered 3D lattice (32^3 points, about 77
//! neighbours each) and 1D / 2D lattices of similar work, full CSR lists with distances.
//! `cargo bench --bench neighbours`. The Python script bench/neighbours.py compares with peers.

use criterion::{criterion_group, criterion_main, Criterion};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use sphkit::neighbours::{neighbours, NeighbourOptions};
use sphkit::Particles;

/// A jittered unit lattice of `n^dim` points, row-major.
fn lattice(n: usize, dim: usize) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(0);
    let total = n.pow(dim as u32);
    let mut out = Vec::with_capacity(total * dim);
    for i in 0..total {
        let mut rest = i;
        let mut p = [0usize; 3];
        for a in (0..dim).rev() {
            p[a] = rest % n;
            rest /= n;
        }
        for &v in &p[..dim] {
            out.push(v as f64 + rng.random_range(-0.1..0.1));
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("neighbours");
    g.sample_size(10);
    for (dim, n, radius) in [(3usize, 32usize, 2.6), (2, 180, 4.95), (1, 32_768, 38.5)] {
        let coords = lattice(n, dim);
        let pts = Particles::new(&coords, dim).unwrap();
        for cell_reach in 1..=3 {
            let opts = NeighbourOptions { cell_reach: Some(cell_reach), ..Default::default() };
            g.bench_function(format!("{dim}d_{}pts_reach{cell_reach}", pts.len()), |b| {
                b.iter(|| neighbours(&pts, radius, &opts).unwrap().pattern.nnz())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
