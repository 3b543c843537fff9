//! Operator assembly on a 1D lattice of 2e5 particles (cargo bench --bench operators).

use criterion::{criterion_group, criterion_main, Criterion};
use sphkit::kernels::{Kernel, KernelName, KernelSpec};
use sphkit::operators::pairwise::{self, PairwiseForm};
use sphkit::operators::{reproducing, Functional, Neighbourhood, Particles, ReproducingOptions};

fn lattice_neighbours(n: usize, reach: usize) -> (Vec<usize>, Vec<usize>) {
    let mut indptr = vec![0];
    let mut indices = Vec::new();
    for i in 0..n {
        indices.extend(i.saturating_sub(reach)..(i + reach + 1).min(n));
        indptr.push(indices.len());
    }
    (indptr, indices)
}

fn assembly(c: &mut Criterion) {
    let n = 200_000;
    let dx = 1.0 / (n - 1) as f64;
    let points: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
    let volumes = vec![dx; n];
    let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 1).unwrap();
    let h = 2.0 * dx;
    let (indptr, indices) = lattice_neighbours(n, 4);
    let particles = Particles::new(&points, &volumes, 1).unwrap();
    let nbr = Neighbourhood::new(&indptr, &indices, n).unwrap();
    let mut group = c.benchmark_group("assembly_1d_2e5");
    group.sample_size(10);
    group.bench_function("interpolation", |b| {
        b.iter(|| {
            pairwise::assemble(PairwiseForm::Interpolation { shepard: false }, &particles, &particles, &nbr, &kernel, h)
                .unwrap()
        })
    });
    let lap = Functional::laplacian(1, 1.0, 0.0);
    for degree in [3, 7] {
        let opts = ReproducingOptions { degree, ..Default::default() };
        let (ip, ix) = lattice_neighbours(n, if degree == 3 { 4 } else { 10 });
        let nb = Neighbourhood::new(&ip, &ix, n).unwrap();
        let hh = if degree == 3 { h } else { 5.0 * dx };
        group.bench_function(format!("corrected_degree{degree}"), |b| {
            b.iter(|| reproducing::assemble(&particles, &particles, &nb, &kernel, hh, &lap, &opts).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, assembly);
criterion_main!(benches);
