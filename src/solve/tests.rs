//! Tests of the solve layer against known solutions and dense references.

use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use faer::Mat;
use rand::{Rng, SeedableRng};

use super::*;
use crate::sparse::SquareView;

/// An owned CSR matrix for tests.
struct Owned {
    n: usize,
    indptr: Vec<usize>,
    indices: Vec<usize>,
    data: Vec<f64>,
}

impl Owned {
    fn from_rows(n: usize, rows: impl Fn(usize) -> Vec<(usize, f64)>) -> Owned {
        let mut indptr = vec![0];
        let (mut indices, mut data) = (vec![], vec![]);
        for i in 0..n {
            for (j, v) in rows(i) {
                indices.push(j);
                data.push(v);
            }
            indptr.push(indices.len());
        }
        Owned { n, indptr, indices, data }
    }
    fn csr(&self) -> SquareView<'_> {
        SquareView::try_new(self.n, &self.indptr, &self.indices, &self.data).unwrap()
    }
    fn dense(&self) -> Mat<f64> {
        let mut m = Mat::<f64>::zeros(self.n, self.n);
        for i in 0..self.n {
            for p in self.indptr[i]..self.indptr[i + 1] {
                m[(i, self.indices[p])] += self.data[p];
            }
        }
        m
    }
}

/// The 1D Dirichlet Laplacian tridiag(-1, 2, -1).
fn laplacian(n: usize) -> Owned {
    Owned::from_rows(n, |i| {
        let mut row = vec![(i, 2.0)];
        if i > 0 {
            row.push((i - 1, -1.0));
        }
        if i + 1 < n {
            row.push((i + 1, -1.0));
        }
        row
    })
}

/// A random non-symmetric, strictly diagonally dominant sparse matrix.
fn random_dominant(n: usize, per_row: usize, seed: u64) -> Owned {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let rows: Vec<Vec<(usize, f64)>> = (0..n)
        .map(|i| {
            let mut row: Vec<(usize, f64)> =
                (0..per_row).map(|_| (rng.random_range(0..n), rng.random_range(-1.0..1.0))).collect();
            let off: f64 = row.iter().map(|(_, v)| f64::abs(*v)).sum();
            row.push((i, off + rng.random_range(0.5..2.0)));
            row
        })
        .collect();
    Owned::from_rows(n, |i| rows[i].clone())
}

fn options(method: SolveMethod) -> SolveOptions {
    SolveOptions { method, ..SolveOptions::default() }
}

fn exact_condition_1(m: &Mat<f64>) -> f64 {
    let norm =
        |m: &Mat<f64>| (0..m.ncols()).map(|j| (0..m.nrows()).map(|i| m[(i, j)].abs()).sum::<f64>()).fold(0.0, f64::max);
    norm(m) * norm(&m.partial_piv_lu().inverse())
}

const ALL: [SolveMethod; 4] = [SolveMethod::SparseLu, SolveMethod::BandLu, SolveMethod::DenseLu, SolveMethod::Auto];

#[test]
fn laplacian_recovers_a_known_solution_with_every_method() {
    let n = 300;
    let a = laplacian(n);
    let x_true: Vec<f64> = (0..n).map(|i| (i as f64 * 0.1).sin() + 1.0).collect();
    let mut b = vec![0.0; n];
    a.csr().matvec(&x_true, &mut b);
    for method in
        [SolveMethod::SparseLu, SolveMethod::BandLu, SolveMethod::DenseLu, SolveMethod::Cholesky, SolveMethod::Auto]
    {
        let r = solve(&a.csr(), &b, 1, &options(method)).unwrap();
        let err = r.solution.iter().zip(&x_true).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        // kappa ~ 4 n^2 / pi^2 ~ 4e4: the forward error is at most kappa * eps-ish.
        assert!(err < 1e-9, "{method:?}: error {err}");
        assert!(r.backward_error < 1e-14, "{method:?}: residual {}", r.backward_error);
        // a tridiagonal matrix is a band
        let expected = if method == SolveMethod::Auto { SolveMethod::BandLu } else { method };
        assert_eq!(r.method, expected);
        // kappa_1 of tridiag(-1,2,-1): ||A||_1 = 4, ||A^-1||_1 = max row sum of the Green's function.
        let exact = exact_condition_1(&a.dense());
        assert!(r.condition <= exact * (1.0 + 1e-8) && r.condition >= exact / 3.0);
    }
}

#[test]
fn small_systems_match_a_dense_reference_and_condition_is_tight() {
    for (seed, n) in [(1u64, 1usize), (2, 2), (3, 7), (4, 40), (5, 250)] {
        let a = random_dominant(n, 4, seed);
        let b: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let dense = a.dense();
        let reference = dense.partial_piv_lu().solve(Mat::<f64>::from_fn(n, 1, |i, _| b[i]));
        let exact = exact_condition_1(&dense);
        for method in ALL {
            let r = solve(&a.csr(), &b, 1, &options(method)).unwrap();
            for i in 0..n {
                assert!((r.solution[i] - reference[(i, 0)]).abs() <= 1e-12 * (1.0 + reference[(i, 0)].abs()));
            }
            assert!(r.condition <= exact * (1.0 + 1e-8), "{method:?} n={n}: estimate above exact");
            assert!(r.condition >= exact / 10.0, "{method:?} n={n}: estimate too low");
        }
    }
}

#[test]
fn several_right_hand_sides_and_transpose() {
    let n = 50;
    let a = random_dominant(n, 3, 9);
    let f = Factorisation::new(&a.csr(), SolveMethod::SparseLu).unwrap();
    let b: Vec<f64> = (0..3 * n).map(|p| (p as f64).cos()).collect();
    let x = f.solve(&b, 3).unwrap();
    assert!(f.backward_error(&x, &b, 3) < 1e-14);
    let xt = f.solve_transpose(&b[..n], 1).unwrap();
    let dense = a.dense();
    for i in 0..n {
        let s: f64 = (0..n).map(|j| dense[(j, i)] * xt[j]).sum();
        assert!((s - b[i]).abs() < 1e-12);
    }
}

#[test]
fn refactorise_reuses_the_pattern() {
    let n = 400;
    let mut a = random_dominant(n, 5, 11);
    let mut f = Factorisation::new(&a.csr(), SolveMethod::SparseLu).unwrap();
    a.data.iter_mut().enumerate().for_each(|(p, v)| *v *= 1.0 + 0.1 * (p % 3) as f64);
    f.refactorise(&a.csr()).unwrap();
    let b = vec![1.0; n];
    let x = f.solve(&b, 1).unwrap();
    let mut ax = vec![0.0; n];
    a.csr().matvec(&x, &mut ax);
    assert!(ax.iter().all(|v| (v - 1.0).abs() < 1e-12));
    let other = random_dominant(n, 5, 12);
    assert!(matches!(f.refactorise(&other.csr()), Err(SphError::InvalidArgument { argument: "matrix", .. })));
}

#[test]
fn singular_systems_are_errors_not_nan() {
    let n = 20;
    // a zero row (structurally singular)
    let zero_row = Owned::from_rows(n, |i| if i == 5 { vec![] } else { vec![(i, 1.0), ((i + 1) % n, 0.5)] });
    // two equal rows (numerically singular)
    let duplicate = Owned::from_rows(n, |i| if i == 3 { laplacian(n).csr_row(2) } else { laplacian(n).csr_row(i) });
    // the pure Neumann Laplacian (rows sum to zero)
    let neumann = Owned::from_rows(n, |i| {
        let mut row = laplacian(n).csr_row(i);
        if i == 0 || i == n - 1 {
            row[0].1 = 1.0;
        }
        row
    });
    for (name, a) in [("zero row", &zero_row), ("duplicate", &duplicate), ("neumann", &neumann)] {
        for method in [SolveMethod::SparseLu, SolveMethod::DenseLu] {
            let r = solve(&a.csr(), &vec![1.0; n], 1, &options(method));
            match r {
                Err(SphError::Singular { message }) => {
                    assert!(message.contains("boundary conditions"), "{message}")
                }
                other => panic!("{name} {method:?}: expected Singular, got {other:?}"),
            }
        }
    }
    // Cholesky on the singular semi-definite Neumann matrix fails too, with a clear message.
    let r = solve(&neumann.csr(), &vec![1.0; n], 1, &options(SolveMethod::Cholesky));
    assert!(matches!(r, Err(SphError::InvalidArgument { .. }) | Err(SphError::Singular { .. })), "{r:?}");
}

#[test]
fn cholesky_rejects_non_spd() {
    let n = 10;
    let indefinite = Owned::from_rows(n, |i| {
        let mut row = laplacian(n).csr_row(i);
        row[0].1 = if i == 4 { -2.0 } else { 2.0 };
        row
    });
    match solve(&indefinite.csr(), &vec![1.0; n], 1, &options(SolveMethod::Cholesky)) {
        Err(SphError::InvalidArgument { argument: "method", message }) => {
            assert!(message.contains("positive definite"))
        }
        other => panic!("{other:?}"),
    }
    let nonsymmetric = random_dominant(n, 3, 5);
    match solve(&nonsymmetric.csr(), &vec![1.0; n], 1, &options(SolveMethod::Cholesky)) {
        Err(SphError::InvalidArgument { argument: "method", message }) => assert!(message.contains("symmetric")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_right_hand_sides_are_rejected() {
    let a = laplacian(5);
    assert!(matches!(
        solve(&a.csr(), &[1.0; 4], 1, &SolveOptions::default()),
        Err(SphError::InvalidArgument { argument: "rhs", .. })
    ));
    let mut b = vec![1.0; 5];
    b[2] = f64::INFINITY;
    assert!(matches!(
        solve(&a.csr(), &b, 1, &SolveOptions::default()),
        Err(SphError::InvalidArgument { argument: "rhs", .. })
    ));
    assert!("lu".parse::<SolveMethod>().is_err());
    for name in SolveMethod::NAMES {
        assert_eq!(name.parse::<SolveMethod>().unwrap().as_str(), name);
    }
}

#[test]
fn zero_rhs_gives_zero_solution_and_zero_residual() {
    let a = laplacian(8);
    let r = solve(&a.csr(), &[0.0; 8], 1, &SolveOptions::default()).unwrap();
    assert!(r.solution.iter().all(|&v| v == 0.0));
    assert_eq!(r.backward_error, 0.0);
}

impl Owned {
    fn csr_row(&self, i: usize) -> Vec<(usize, f64)> {
        (self.indptr[i]..self.indptr[i + 1]).map(|p| (self.indices[p], self.data[p])).collect()
    }
}

fn orderings(n: usize, seed: u64) -> Vec<ColumnOrdering> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut perm: Vec<usize> = (0..n).collect();
    for k in (1..n).rev() {
        perm.swap(k, rng.random_range(0..=k));
    }
    vec![ColumnOrdering::Auto, ColumnOrdering::Colamd, ColumnOrdering::Natural, ColumnOrdering::given(perm, n).unwrap()]
}

#[test]
fn every_ordering_and_kernel_matches_a_dense_reference() {
    for (seed, n) in [(21u64, 65usize), (22, 300)] {
        let a = random_dominant(n, 6, seed);
        let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let reference = a.dense().partial_piv_lu().solve(Mat::<f64>::from_fn(n, 1, |i, _| b[i]));
        for ordering in orderings(n, seed) {
            for kernel in [LuKernel::Auto, LuKernel::Simplicial, LuKernel::Supernodal] {
                let opts = SolveOptions {
                    method: SolveMethod::SparseLu,
                    lu_kernel: kernel,
                    ordering: ordering.clone(),
                    ..Default::default()
                };
                let r = solve(&a.csr(), &b, 1, &opts).unwrap();
                for i in 0..n {
                    let d = (r.solution[i] - reference[(i, 0)]).abs();
                    assert!(
                        d <= 1e-12 * (1.0 + reference[(i, 0)].abs()),
                        "{ordering:?} {kernel:?}: row {i} off by {d}"
                    );
                }
                let exact = exact_condition_1(&a.dense());
                assert!(r.condition <= exact * (1.0 + 1e-8) && r.condition >= exact / 10.0);
                let used = r.ordering.unwrap();
                match &ordering {
                    ColumnOrdering::Auto => assert_eq!(used, ColumnOrdering::Colamd), // random: not banded
                    other => assert_eq!(&used, other),
                }
            }
        }
    }
}

#[test]
fn auto_ordering_is_natural_on_a_band() {
    let a = laplacian(500);
    let f = Factorisation::new(&a.csr(), SolveMethod::SparseLu).unwrap();
    assert_eq!(f.ordering(), Some(&ColumnOrdering::Natural));
    let dense = Factorisation::new(&a.csr(), SolveMethod::DenseLu).unwrap();
    assert_eq!(dense.ordering(), None);
}

#[test]
fn refactorise_keeps_a_given_ordering() {
    let n = 400;
    let mut a = random_dominant(n, 5, 31);
    let given = orderings(n, 31).pop().unwrap();
    for kernel in [LuKernel::Simplicial, LuKernel::Supernodal] {
        let mut f = Factorisation::with_ordering(&a.csr(), SolveMethod::SparseLu, kernel, &given).unwrap();
        a.data.iter_mut().enumerate().for_each(|(p, v)| *v *= 1.0 + 0.2 * (p % 5) as f64);
        f.refactorise(&a.csr()).unwrap();
        assert_eq!(f.ordering(), Some(&given));
        assert_eq!(f.is_supernodal(), Some(kernel == LuKernel::Supernodal));
        let x = f.solve(&vec![1.0; n], 1).unwrap();
        let mut ax = vec![0.0; n];
        a.csr().matvec(&x, &mut ax);
        assert!(ax.iter().all(|v| (v - 1.0).abs() < 1e-12));
    }
}

#[test]
fn a_given_ordering_of_the_wrong_size_is_rejected() {
    let a = laplacian(100);
    let bad = ColumnOrdering::Given((0..99).collect());
    let r = Factorisation::with_ordering(&a.csr(), SolveMethod::SparseLu, LuKernel::Auto, &bad);
    assert!(matches!(r, Err(SphError::InvalidArgument { argument: "ordering", .. })), "{r:?}");
    // checked for every method, so a wrong argument never passes silently
    let r = Factorisation::with_ordering(&a.csr(), SolveMethod::DenseLu, LuKernel::Auto, &bad);
    assert!(matches!(r, Err(SphError::InvalidArgument { argument: "ordering", .. })));
}

#[test]
fn nested_dissection_ordering_solves_the_2d_laplacian() {
    // 5-point Laplacian on an m x m grid, solved with the nested-dissection ordering of the grid
    let m = 60;
    let n = m * m;
    let a = Owned::from_rows(n, |k| {
        let (i, j) = (k % m, k / m);
        let mut row = vec![(k, 4.0)];
        if i > 0 {
            row.push((k - 1, -1.0));
        }
        if i + 1 < m {
            row.push((k + 1, -1.0));
        }
        if j > 0 {
            row.push((k - m, -1.0));
        }
        if j + 1 < m {
            row.push((k + m, -1.0));
        }
        row
    });
    let points: Vec<f64> = (0..n).flat_map(|k| [(k % m) as f64, (k / m) as f64]).collect();
    let perm = nested_dissection(&crate::Particles::new(&points, 2).unwrap(), 1.0).unwrap();
    let x_true: Vec<f64> = (0..n).map(|k| (k as f64 * 0.01).cos()).collect();
    let mut b = vec![0.0; n];
    a.csr().matvec(&x_true, &mut b);
    let opts = SolveOptions {
        method: SolveMethod::SparseLu,
        ordering: ColumnOrdering::given(perm, n).unwrap(),
        ..Default::default()
    };
    let r = solve(&a.csr(), &b, 1, &opts).unwrap();
    let err = r.solution.iter().zip(&x_true).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(err < 1e-10, "error {err}");
}

#[test]
#[ignore]
fn timing_breakdown_band() {
    let n = 1_000_000;
    let a = Owned::from_rows(n, |i| {
        let lo = i.saturating_sub(5);
        let hi = (i + 5).min(n - 1);
        (lo..=hi).map(|j| (j, if i == j { 11.0 } else { ((i * 7 + j * 3) % 13) as f64 / 13.0 - 0.5 })).collect()
    });
    let t = std::time::Instant::now();
    let csc = super::csc::CscMatrix::from_csr(&a.csr(), None);
    eprintln!("csr->csc {:?}", t.elapsed());
    for ordering in [ColumnOrdering::Colamd, ColumnOrdering::Natural] {
        for kernel in [LuKernel::Auto, LuKernel::Simplicial] {
            let t = std::time::Instant::now();
            let lu = SparseLu::factorise(csc.as_faer(), kernel, &ordering).unwrap();
            eprintln!("{ordering:?} {kernel:?}: ordering + analysis + numeric {:?}", t.elapsed());
            let mut lu = lu;
            let t = std::time::Instant::now();
            lu.refactorise(csc.as_faer()).unwrap();
            eprintln!("{ordering:?} {kernel:?}: numeric alone {:?}", t.elapsed());
        }
        let t = std::time::Instant::now();
        let _ = ordering.permutation(csc.as_faer().symbolic()).unwrap();
        eprintln!("{ordering:?}: ordering alone {:?}", t.elapsed());
    }
}
