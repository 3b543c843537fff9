//! The whole chain in Rust, as `sphkit.bvp` runs it for small 1D problems: neighbour search,
//! assembly of the degree-7 corrected Laplacian (Wendland C4, h = 5 dx), Dirichlet rows, the
//! solve; on u'' = e^x over (0, pi), n = 60, 250 and 1000 (cargo bench --bench pipeline).
//! No conversion between the stages: the pattern passes by reference, the system by view. Each
//! run stays on the calling thread (a one-thread pool of it), as the Python binding runs calls
//! on fewer than `PARALLEL_MIN_ROWS` rows: handing them to the thread pool costs more.

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use sphkit::kernels::{Kernel, KernelName, KernelSpec};
use sphkit::neighbours::{NeighbourOptions, NeighbourSearch};
use sphkit::operators::{Assembly, Functional, ReproducingOptions};
use sphkit::solve::{solve, SolveOptions};
use sphkit::sparse::RowSource;
use sphkit::Particles;

fn chain(c: &mut Criterion) {
    let mut group = c.benchmark_group("exp_problem_degree7");
    let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), 1).unwrap();
    let functional = Functional::laplacian(1, 1.0, 0.0);
    let options = ReproducingOptions { degree: 7, ..Default::default() };
    let solve_options = SolveOptions { equilibrate: true, ..Default::default() };
    let serial = rayon::ThreadPoolBuilder::new().num_threads(1).use_current_thread().build().unwrap();
    for n in [60usize, 250, 1000] {
        let dx = std::f64::consts::PI / (n - 1) as f64;
        let x: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
        let volumes = vec![dx; n];
        let h = 5.0 * dx;
        group.bench_function(format!("n{n}"), |b| {
            b.iter(|| {
                serial.install(|| {
                    let particles = Particles::new(&x, 1).unwrap().with_volumes(&volumes).unwrap();
                    let search =
                        NeighbourSearch::new(&particles, kernel.support() * h, &NeighbourOptions::default()).unwrap();
                    let pattern = Arc::new(search.pattern().unwrap());
                    let assembly = Assembly::new(&particles, &particles, &pattern, &kernel, h).unwrap();
                    let l = assembly.reproducing(functional, &options).unwrap();
                    let a = l.with_rows(&[0, n - 1], RowSource::Identity).unwrap();
                    let mut rhs: Vec<f64> = x.iter().map(|x| x.exp()).collect();
                    rhs[0] = 0.0;
                    rhs[n - 1] = 0.0;
                    solve(&a.as_square().unwrap(), &rhs, 1, &solve_options).unwrap().solution
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, chain);
criterion_main!(benches);
