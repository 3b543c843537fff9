//! Kernel evaluation throughput on 1e6 distances (cargo bench --bench kernels).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sphkit::interrupt::NEVER;
use sphkit::kernels::{Kernel, KernelSpec, KERNEL_NAMES};

fn eval(c: &mut Criterion) {
    let n = 1_000_000;
    let r: Vec<f64> = (0..n).map(|i| 2.5 * i as f64 / n as f64).collect();
    let mut out = vec![0.0; n];
    let mut group = c.benchmark_group("kernel_eval_1e6");
    group.throughput(Throughput::Elements(n as u64));
    for name in KERNEL_NAMES {
        let k = Kernel::new(&KernelSpec::new(name.parse().unwrap()), 3).unwrap();
        for order in [0, 2] {
            group.bench_with_input(BenchmarkId::new(name, order), &order, |b, &order| {
                b.iter(|| k.eval_many(&r, 1.0, order, &mut out, &NEVER).unwrap())
            });
        }
    }
    group.finish();
}

criterion_group!(benches, eval);
criterion_main!(benches);
