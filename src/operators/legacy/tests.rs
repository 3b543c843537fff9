use std::sync::Arc;

use rand::{Rng, SeedableRng};

use super::{bonet_lok as old_bonet_lok, pairwise as old_pairwise, reproducing as old};
use crate::error::SphError;
use crate::kernels::{Kernel, KernelName, KernelSpec};
use crate::operators::pairwise::PairwiseForm;
use crate::operators::{Assembly, AssemblyOptions, Functional, ReproducingOptions, RowFunctionals, Smoothing};
use crate::particles::Particles;
use crate::sparse::{CsrMatrix, Pattern};

/// A jittered lattice of `side^dim` points in [0, 1) and `extra` more beyond it (ghost-like
/// sources), with the pattern of the first `targets` among all by brute force, minimum images
/// when `period` is finite.
struct Layout {
    points: Vec<f64>,
    volumes: Vec<f64>,
    dim: usize,
    targets: usize,
    period: f64,
    pattern: Arc<Pattern>,
}

fn layout(dim: usize, side: usize, radius: f64, period: f64, seed: u64) -> Layout {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let dx = 1.0 / side as f64;
    let n = side.pow(dim as u32);
    let extra = if period.is_finite() { 0 } else { 3 * side };
    let mut points: Vec<f64> = (0..n * dim)
        .map(|k| {
            let lattice = ((k / dim) / side.pow((k % dim) as u32) % side) as f64 * dx;
            (lattice + 0.4 * dx * rng.random_range(-0.5..0.5)).rem_euclid(1.0)
        })
        .collect();
    points.extend((0..extra * dim).map(|_| rng.random_range(-0.2..0.0)));
    let total = n + extra;
    let volumes: Vec<f64> = (0..total).map(|_| rng.random_range(0.7..1.3) * dx.powi(dim as i32)).collect();
    let (mut indptr, mut indices) = (vec![0], Vec::new());
    for i in 0..n {
        indices.extend((0..total).filter(|&j| {
            let r2: f64 = (0..dim)
                .map(|a| {
                    let d = points[j * dim + a] - points[i * dim + a];
                    let d = if period.is_finite() { d - period * (d / period).round() } else { d };
                    d * d
                })
                .sum();
            r2 <= radius * radius
        }));
        indptr.push(indices.len());
    }
    let pattern = Arc::new(Pattern::try_new(total, indptr, indices).unwrap());
    Layout { points, volumes, dim, targets: n, period, pattern }
}

impl Layout {
    fn sources(&self) -> Particles<'_> {
        let p = Particles::new(&self.points, self.dim).unwrap().with_volumes(&self.volumes).unwrap();
        if self.period.is_finite() {
            p.periodic([self.period; 3]).unwrap()
        } else {
            p
        }
    }

    fn targets(&self) -> Particles<'_> {
        let p = Particles::new(&self.points[..self.targets * self.dim], self.dim).unwrap();
        if self.period.is_finite() {
            p.periodic([self.period; 3]).unwrap()
        } else {
            p
        }
    }
}

fn same(a: &[CsrMatrix], b: &[CsrMatrix]) {
    assert_eq!(a.len(), b.len());
    for (a, b) in a.iter().zip(b) {
        same_matrix(a, b);
    }
}

fn same_matrix(a: &CsrMatrix, b: &CsrMatrix) {
    assert_eq!(a.pattern().indptr(), b.pattern().indptr());
    assert_eq!(a.pattern().indices(), b.pattern().indices());
    let (x, y): (Vec<u64>, Vec<u64>) =
        (a.data().iter().map(|v| v.to_bits()).collect(), b.data().iter().map(|v| v.to_bits()).collect());
    assert!(x == y, "values differ");
}

/// Both matrices equal, or both the same error; true for matrices.
fn same_outcome(a: Result<CsrMatrix, SphError>, b: Result<CsrMatrix, SphError>) -> bool {
    match (a, b) {
        (Ok(a), Ok(b)) => {
            same_matrix(&a, &b);
            true
        }
        (Err(a), Err(b)) => {
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
            false
        }
        (a, b) => panic!("{:?} against {:?}", a.map(|_| ()), b.map(|_| ())),
    }
}

fn legacy(f: &Functional) -> old::Functional {
    old::Functional { second: f.second, first: f.first, value: f.value }
}

#[test]
fn every_form_equals_the_entry_point_it_replaces_bit_for_bit() {
    let forms = [
        PairwiseForm::Interpolation { shepard: false },
        PairwiseForm::Interpolation { shepard: true },
        PairwiseForm::Gradient,
        PairwiseForm::DirectLaplacian,
        PairwiseForm::Brookshaw { eta: 0.1 },
    ];
    for (dim, side) in [(1, 60), (2, 14), (3, 6)] {
        for period in [f64::INFINITY, 1.0] {
            let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), dim).unwrap();
            let h = 1.6 / side as f64;
            let l = layout(dim, side, kernel.support() * h, period, dim as u64);
            let (t, s) = (l.targets(), l.sources());
            let assembly = Assembly::new(&t, &s, &l.pattern, &kernel, h).unwrap();
            let options = AssemblyOptions::default();
            for form in forms {
                let old = old_pairwise::assemble(form, &t, &s, &l.pattern, &kernel, h).unwrap();
                same(&assembly.pairwise(form, &options).unwrap(), &old);
            }
            let old = old_bonet_lok::assemble(&t, &s, &l.pattern, &kernel, h).unwrap();
            same(&assembly.bonet_lok_gradient(&options).unwrap(), &old);
        }
    }
    // the reproducing rows on wider supports (degree 7 in 1D: the Chebyshev path; 4 in 2D and
    // 3D: QR), with a functional of every order, at every target and at chosen rows
    let (mut cases, mut matrices) = (0, 0);
    for (dim, side, degrees) in [(1, 80, 1..=7), (2, 14, 1..=4), (3, 7, 1..=4)] {
        let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), dim).unwrap();
        for degree in degrees {
            let h = (1.0 + 0.35 * degree as f64) / side as f64 * if dim == 1 { 1.5 } else { 1.0 };
            let l = layout(dim, side, kernel.support() * h, f64::INFINITY, 10 + degree as u64);
            let (t, s) = (l.targets(), l.sources());
            let second = if degree >= 2 { [1.0, -0.5, 2.0] } else { [0.0; 3] };
            let f = Functional { second, first: [0.3, 1.0, -2.0], value: 0.7 };
            let options = ReproducingOptions { degree, ..Default::default() };
            let old_options = old::ReproducingOptions { degree, ..Default::default() };
            let assembly = Assembly::new(&t, &s, &l.pattern, &kernel, h).unwrap();
            let new = assembly.reproducing(f, &options);
            let was = old::assemble(&t, &s, &l.pattern, &kernel, h, &legacy(&f), &old_options);
            matrices += same_outcome(new, was) as usize;
            let rows: Vec<usize> = (0..l.targets).rev().step_by(3).collect();
            let directions: Vec<Functional> = rows
                .iter()
                .map(|&r| {
                    Functional::directional([1.0, 0.5 - (r % 5) as f64 * 0.2, 0.25].map(|v| v * (r as f64).cos()))
                })
                .collect();
            let old_directions: Vec<old::Functional> = directions.iter().map(legacy).collect();
            let new = assembly.reproducing_rows(&rows, directions.as_slice(), &options);
            let per_row = old::RowFunctionals::PerRow(&old_directions);
            let was = old::assemble_rows(&t, &s, &l.pattern, &rows, &kernel, h, per_row, &old_options);
            matrices += same_outcome(new, was) as usize;
            // one h per target (each within the pattern's reach)
            let hs: Vec<f64> = (0..l.targets).map(|i| h * (0.9 + 0.05 * (i % 3) as f64)).collect();
            let varying = Assembly::new(&t, &s, &l.pattern, &kernel, Smoothing::PerTarget(&hs)).unwrap();
            let new = varying.reproducing(f, &options);
            let old_h = old::Smoothing::PerTarget(&hs);
            let was = old::assemble(&t, &s, &l.pattern, &kernel, old_h, &legacy(&f), &old_options);
            matrices += same_outcome(new, was) as usize;
            let new = varying.reproducing_rows(&rows, RowFunctionals::Same(f), &options);
            let same_f = old::RowFunctionals::Same(legacy(&f));
            let was = old::assemble_rows(&t, &s, &l.pattern, &rows, &kernel, old_h, same_f, &old_options);
            matrices += same_outcome(new, was) as usize;
            cases += 4;
        }
    }
    // an error (the same on both sides) only where a corner row's neighbours fall short
    assert!(matrices * 4 >= cases * 3, "{matrices} of {cases} cases assembled");
}
