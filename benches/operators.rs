//! Operator assembly on a 1D lattice of 2e5 particles, on the neighbour search's pattern
//! (cargo bench --bench operators).

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use sphkit::kernels::{Kernel, KernelName, KernelSpec};
use sphkit::neighbours::{NeighbourOptions, NeighbourSearch};
use sphkit::operators::pairwise::PairwiseForm;
use sphkit::operators::{Assembly, AssemblyOptions, Functional, ReproducingOptions};
use sphkit::Particles;

fn assembly(c: &mut Criterion) {
    let n = 200_000;
    let dx = 1.0 / (n - 1) as f64;
    let points: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
    let volumes = vec![dx; n];
    let particles = Particles::new(&points, 1).unwrap().with_volumes(&volumes).unwrap();
    let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 1).unwrap();
    // the pattern of a support radius of `reach` spacings (a little more, so the lattice's
    // `reach`-th neighbours are in despite rounding)
    let pattern = |reach: f64| {
        let search = NeighbourSearch::new(&particles, (reach + 0.5) * dx, &NeighbourOptions::default()).unwrap();
        Arc::new(search.pattern().unwrap())
    };
    let mut group = c.benchmark_group("assembly_1d_2e5");
    group.sample_size(10);
    let h = 2.0 * dx;
    let p4 = pattern(4.0);
    group.bench_function("interpolation", |b| {
        let form = PairwiseForm::Interpolation { shepard: false };
        let assembly = Assembly::new(&particles, &particles, &p4, &kernel, h).unwrap();
        b.iter(|| assembly.pairwise(form, &AssemblyOptions::default()).unwrap())
    });
    let lap = Functional::laplacian(1, 1.0, 0.0);
    for degree in [3, 7] {
        let opts = ReproducingOptions { degree, ..Default::default() };
        let (p, hh) = if degree == 3 { (p4.clone(), h) } else { (pattern(10.0), 5.0 * dx) };
        group.bench_function(format!("corrected_degree{degree}"), |b| {
            let assembly = Assembly::new(&particles, &particles, &p, &kernel, hh).unwrap();
            b.iter(|| assembly.reproducing(lap, &opts).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, assembly);
criterion_main!(benches);
