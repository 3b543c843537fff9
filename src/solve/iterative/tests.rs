//! Tests of the Krylov solvers and their preconditioners against direct solutions, on the
//! particle operators sphkit assembles and on finite-difference matrices.

use std::sync::Arc;

use super::*;
use crate::error::SphError;
use crate::interrupt::{Interrupt, NEVER};
use crate::kernels::{Kernel, KernelName, KernelSpec};
use crate::neighbours::{NeighbourOptions, NeighbourSearch};
use crate::operators::{Assembly, Functional, ReproducingOptions};
use crate::solve::{solve, SolveMethod, SolveOptions};
use crate::sparse::{stack_rows, CsrMatrix, Pattern, RowBlock, RowSource};
use crate::Particles;

/// Poisson on the unit interval, square or cube with `m` particles per axis, as `sphkit.bvp`
/// builds it: the corrected Laplacian (degree 3, Wendland C4, h = 1.3 dx) in the interior,
/// Dirichlet rows on the walls, each row divided by its largest entry. Right-hand side 1 inside.
fn poisson(m: usize, dim: usize) -> (CsrMatrix, Vec<f64>) {
    let dx = 1.0 / (m - 1) as f64;
    let n = m.pow(dim as u32);
    let mut x = Vec::with_capacity(n * dim);
    let (mut interior, mut wall) = (vec![], vec![]);
    for k in 0..n {
        let (mut rest, mut on_wall) = (k, false);
        for _ in 0..dim {
            let i = rest % m;
            rest /= m;
            x.push(i as f64 * dx);
            on_wall |= i == 0 || i == m - 1;
        }
        if on_wall {
            wall.push(k)
        } else {
            interior.push(k)
        }
    }
    let volumes = vec![dx.powi(dim as i32); n];
    let particles = Particles::new(&x, dim).unwrap().with_volumes(&volumes).unwrap();
    let kernel = Kernel::new(&KernelSpec::new(KernelName::WendlandC4), dim).unwrap();
    let h = 1.3 * dx;
    let search = NeighbourSearch::new(&particles, kernel.support() * h, &NeighbourOptions::default()).unwrap();
    let inner: Vec<f64> = interior.iter().flat_map(|&k| x[k * dim..(k + 1) * dim].to_vec()).collect();
    let targets = Particles::new(&inner, dim).unwrap();
    let pattern = Arc::new(search.query_pattern(&targets).unwrap());
    let laplacian = Functional::laplacian(dim, 1.0, 0.0);
    let options = ReproducingOptions::default();
    let assembly = Assembly::new(&targets, &particles, &pattern, &kernel, h).unwrap();
    let rows = assembly.reproducing(laplacian, &options).unwrap();
    let blocks = [
        RowBlock { rows: &interior, source: RowSource::Listed(&rows) },
        RowBlock { rows: &wall, source: RowSource::Identity },
    ];
    let mut a = stack_rows(n, n, &blocks).unwrap();
    let scale: Vec<f64> = a.row_max_abs().iter().map(|v| 1.0 / v).collect();
    a.scale_rows(&scale);
    let mut b = vec![1.0; n];
    wall.iter().for_each(|&k| b[k] = 0.0);
    b.iter_mut().zip(&scale).for_each(|(b, s)| *b *= s);
    (a, b)
}

/// The 2D 5-point Laplacian on an `m x m` grid (symmetric positive definite).
fn five_point(m: usize) -> CsrMatrix {
    let n = m * m;
    let (mut indptr, mut indices, mut data) = (vec![0], vec![], vec![]);
    for k in 0..n {
        let (i, j) = (k / m, k % m);
        let mut push = |c: usize, v: f64| {
            indices.push(c);
            data.push(v);
        };
        if i > 0 {
            push(k - m, -1.0)
        }
        if j > 0 {
            push(k - 1, -1.0)
        }
        push(k, 4.0);
        if j + 1 < m {
            push(k + 1, -1.0)
        }
        if i + 1 < m {
            push(k + m, -1.0)
        }
        indptr.push(indices.len());
    }
    CsrMatrix::new(Arc::new(Pattern::try_new(n, indptr, indices).unwrap()), data).unwrap()
}

fn direct(a: &CsrMatrix, b: &[f64]) -> Vec<f64> {
    solve(&a.as_square().unwrap(), b, 1, &SolveOptions { method: SolveMethod::SparseLu, ..Default::default() })
        .unwrap()
        .solution
}

fn relative_difference(x: &[f64], y: &[f64]) -> f64 {
    let diff = x.iter().zip(y).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    diff / y.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn options(method: KrylovMethod, preconditioner: PreconditionerKind) -> IterativeOptions {
    IterativeOptions { method, preconditioner, maxiter: 3000, ..Default::default() }
}

#[test]
fn non_symmetric_methods_match_the_direct_solution_in_1d_2d_3d() {
    for (m, dim) in [(200, 1), (30, 2), (10, 3)] {
        let (a, b) = poisson(m, dim);
        let reference = direct(&a, &b);
        let view = a.as_square().unwrap();
        for method in [KrylovMethod::Gmres, KrylovMethod::Bicgstab] {
            for preconditioner in [PreconditionerKind::Amg, PreconditionerKind::Ilu0, PreconditionerKind::Jacobi] {
                if dim == 1 && preconditioner == PreconditionerKind::Jacobi {
                    continue; // restarted GMRES with Jacobi stalls on 1D (a band solve's case anyway)
                }
                let report = solve_iterative(&view, &b, &options(method, preconditioner), &NEVER)
                    .unwrap_or_else(|e| panic!("{dim}D {method:?} {preconditioner:?}: {e}"));
                assert!(report.converged && report.relative_residual <= 1e-10, "{dim}D {method:?} {preconditioner:?}");
                assert_eq!(report.residual_history.len(), report.iterations + 1);
                let diff = relative_difference(&report.solution, &reference);
                assert!(diff < 1e-7, "{dim}D {method:?} {preconditioner:?}: differs from LU by {diff:.2e}");
            }
        }
    }
}

#[test]
fn multigrid_builds_levels_and_cuts_the_iterations() {
    let (a, b) = poisson(60, 2);
    let view = a.as_square().unwrap();
    let amg = solve_iterative(&view, &b, &options(KrylovMethod::Gmres, PreconditionerKind::Amg), &NEVER).unwrap();
    let jacobi = solve_iterative(&view, &b, &options(KrylovMethod::Gmres, PreconditionerKind::Jacobi), &NEVER).unwrap();
    assert!(amg.levels >= 2 && amg.operator_complexity > 1.0, "{} levels", amg.levels);
    assert!(amg.iterations * 4 < jacobi.iterations, "amg {} vs jacobi {}", amg.iterations, jacobi.iterations);
}

#[test]
fn conjugate_gradients_solve_an_spd_matrix() {
    let a = five_point(40);
    let b: Vec<f64> = (0..a.nrows()).map(|k| ((k * 7) % 13) as f64 - 6.0).collect();
    let reference = direct(&a, &b);
    let view = a.as_square().unwrap();
    for preconditioner in [PreconditionerKind::None, PreconditionerKind::Jacobi, PreconditionerKind::Amg] {
        let report = solve_iterative(&view, &b, &options(KrylovMethod::Cg, preconditioner), &NEVER).unwrap();
        assert!(relative_difference(&report.solution, &reference) < 1e-8, "{preconditioner:?}");
    }
    // ILU(0) is not symmetric: CG refuses it rather than converge to nonsense
    let err = IterativeSolver::new(&view, &options(KrylovMethod::Cg, PreconditionerKind::Ilu0), &NEVER).unwrap_err();
    assert!(matches!(err, SphError::InvalidArgument { .. }), "{err}");
}

#[test]
fn results_are_the_same_bits_on_one_and_two_threads() {
    let (a, b) = poisson(90, 2);
    let view = a.as_square().unwrap();
    let run = |threads: usize, method: KrylovMethod| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| solve_iterative(&view, &b, &options(method, PreconditionerKind::Amg), &NEVER).unwrap())
    };
    for method in [KrylovMethod::Gmres, KrylovMethod::Bicgstab] {
        let (one, two) = (run(1, method), run(2, method));
        assert_eq!(one.iterations, two.iterations);
        assert!(one.solution.iter().zip(&two.solution).all(|(x, y)| x.to_bits() == y.to_bits()), "{method:?}");
        assert_eq!(one.residual_history, two.residual_history);
    }
}

#[test]
fn too_few_iterations_is_an_error_with_the_residual_reached() {
    let (a, b) = poisson(40, 2);
    let view = a.as_square().unwrap();
    for method in [KrylovMethod::Gmres, KrylovMethod::Bicgstab] {
        let opts = IterativeOptions { maxiter: 2, ..options(method, PreconditionerKind::Jacobi) };
        match solve_iterative(&view, &b, &opts, &NEVER) {
            Err(SphError::NotConverged { iterations, relative_residual, message }) => {
                assert!(iterations <= 2 && relative_residual > 1e-10, "{method:?}: {iterations} {relative_residual}");
                assert!(message.contains("maxiter"), "{message}");
            }
            other => panic!("{method:?}: expected NotConverged, got {other:?}"),
        }
    }
}

#[test]
fn giving_up_early_stops_a_slow_gmres_at_its_projection() {
    // Jacobi-preconditioned GMRES on a 60^2 Poisson needs hundreds of iterations
    let (a, b) = poisson(60, 2);
    let view = a.as_square().unwrap();
    let slow = IterativeOptions { maxiter: 100, ..options(KrylovMethod::Gmres, PreconditionerKind::Jacobi) };
    let run = |give_up_early| solve_iterative(&view, &b, &IterativeOptions { give_up_early, ..slow.clone() }, &NEVER);
    match (run(false), run(true)) {
        (
            Err(SphError::NotConverged { iterations: all, .. }),
            Err(SphError::NotConverged { iterations: early, message, .. }),
        ) => {
            assert_eq!(all, 100);
            assert_eq!(early, PROJECTION_FROM, "gave up at {early}");
            assert!(message.contains("projected"), "{message}");
        }
        other => panic!("expected two NotConverged, got {other:?}"),
    }
    // a solve that converges in time is not stopped
    let fast =
        IterativeOptions { give_up_early: true, maxiter: 60, ..options(KrylovMethod::Gmres, PreconditionerKind::Amg) };
    assert!(solve_iterative(&view, &b, &fast, &NEVER).unwrap().converged);
}

#[test]
fn a_raised_interrupt_stops_the_solve() {
    let (a, b) = poisson(40, 2);
    let view = a.as_square().unwrap();
    let interrupt = Interrupt::new();
    let mut solver =
        IterativeSolver::new(&view, &options(KrylovMethod::Gmres, PreconditionerKind::Jacobi), &NEVER).unwrap();
    interrupt.raise();
    assert!(matches!(solver.solve(&b, &interrupt), Err(SphError::Interrupted { .. })));
    // the solver is still usable after the interrupt
    assert!(solver.solve(&b, &NEVER).unwrap().converged);
}

#[test]
fn zero_right_hand_side_and_bad_options() {
    let a = five_point(10);
    let view = a.as_square().unwrap();
    let report = solve_iterative(&view, &vec![0.0; 100], &IterativeOptions::default(), &NEVER).unwrap();
    assert!(report.solution.iter().all(|&v| v == 0.0) && report.iterations == 0);
    for bad in [
        IterativeOptions { rtol: 0.0, ..Default::default() },
        IterativeOptions { rtol: f64::NAN, ..Default::default() },
        IterativeOptions { maxiter: 0, ..Default::default() },
        IterativeOptions { restart: 0, ..Default::default() },
    ] {
        let err = solve_iterative(&view, &vec![1.0; 100], &bad, &NEVER).unwrap_err();
        assert!(matches!(err, SphError::InvalidArgument { .. }), "{err}");
    }
    let err = solve_iterative(&view, &[1.0; 3], &IterativeOptions::default(), &NEVER).unwrap_err();
    assert!(matches!(err, SphError::InvalidArgument { .. }), "{err}");
}

#[test]
fn a_zero_diagonal_is_singular_for_the_preconditioners_that_divide_by_it() {
    // the first row's diagonal: Jacobi divides by it and it is ILU(0)'s first pivot
    let mut a = five_point(6);
    assert_eq!(a.pattern().indices()[0], 0);
    a.data_mut()[0] = 0.0;
    let view = a.as_square().unwrap();
    for p in [PreconditionerKind::Jacobi, PreconditionerKind::Ilu0] {
        let err = IterativeSolver::new(&view, &options(KrylovMethod::Gmres, p), &NEVER).unwrap_err();
        assert!(matches!(err, SphError::Singular { .. }), "{p:?}: {err}");
    }
}

#[test]
fn every_multigrid_smoother_converges_and_gives_the_same_bits_on_one_and_two_threads() {
    // 8100 rows: two blocks of rows, so the coloured sweeps run blocks side by side
    let (a, b) = poisson(90, 2);
    let view = a.as_square().unwrap();
    let reference = direct(&a, &b);
    for smoother in [AmgSmoother::GaussSeidel, AmgSmoother::Ilu0] {
        let opts = IterativeOptions {
            amg: AmgOptions { smoother, ..Default::default() },
            ..options(KrylovMethod::Gmres, PreconditionerKind::Amg)
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| solve_iterative(&view, &b, &opts, &NEVER).unwrap())
        };
        let (one, two) = (run(1), run(2));
        assert_eq!(one.smoother, Some(smoother));
        assert!(one.iterations <= 20, "{smoother:?}: {} iterations", one.iterations);
        assert!(one.solution.iter().zip(&two.solution).all(|(x, y)| x.to_bits() == y.to_bits()), "{smoother:?}");
        let worst = one.solution.iter().zip(&reference).map(|(x, r)| (x - r).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-7, "{smoother:?}: {worst}");
    }
}

#[test]
fn the_automatic_smoother_keeps_gauss_seidel_where_it_converges() {
    let (a, b) = poisson(60, 2);
    let view = a.as_square().unwrap();
    let report = solve_iterative(&view, &b, &options(KrylovMethod::Gmres, PreconditionerKind::Amg), &NEVER).unwrap();
    assert_eq!((report.smoother, report.escalated_after), (Some(AmgSmoother::GaussSeidel), None));
    let jacobi = solve_iterative(&view, &b, &options(KrylovMethod::Gmres, PreconditionerKind::Jacobi), &NEVER).unwrap();
    assert_eq!((jacobi.smoother, jacobi.escalated_after), (None, None));
}

#[test]
fn extreme_scales_of_the_matrix_and_the_right_hand_side_solve_like_unit_ones() {
    // The 40 x 40 5-point Laplacian: b of 1e-200 and 1e160 (squared norms out of range) and A
    // of 1e300 and 1e-300 (single-precision multigrid levels out of range) give the solution of
    // the unit system, scaled.
    let a = five_point(40);
    let b: Vec<f64> = (0..a.nrows()).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
    let unit = direct(&a, &b);
    for method in [KrylovMethod::Gmres, KrylovMethod::Bicgstab, KrylovMethod::Cg] {
        for (a_scale, b_scale) in [(1.0, 1e-200), (1.0, 1e160), (1e300, 1.0), (1e-300, 1.0), (1e50, 1e-50)] {
            let mut scaled = a.clone();
            scaled.scale_rows(&vec![a_scale; a.nrows()]);
            let rhs: Vec<f64> = b.iter().map(|v| v * b_scale).collect();
            let report =
                solve_iterative(&scaled.as_square().unwrap(), &rhs, &options(method, PreconditionerKind::Amg), &NEVER)
                    .unwrap_or_else(|e| panic!("{method:?} A * {a_scale:e}, b * {b_scale:e}: {e}"));
            // compared back at unit scale (squares of 1e-200 underflow)
            let got: Vec<f64> = report.solution.iter().map(|v| v / b_scale * a_scale).collect();
            assert!(report.iterations >= 1 && report.relative_residual <= 1e-10, "{method:?} {a_scale:e} {b_scale:e}");
            assert!(relative_difference(&got, &unit) < 1e-8, "{method:?} A * {a_scale:e}, b * {b_scale:e}");
        }
    }
}

#[test]
fn gmres_stops_with_an_error_when_the_preconditioner_returns_nan() {
    // A Krylov vector that is not finite cannot extend the basis: an error, not an index past it.
    #[derive(Debug)]
    struct Nan;
    impl Preconditioner for Nan {
        fn apply(&mut self, _r: &[f64], z: &mut [f64]) {
            z.iter_mut().for_each(|v| *v = f64::NAN);
        }
        fn is_symmetric(&self) -> bool {
            true
        }
    }
    let a = five_point(10);
    let b = vec![1.0; a.nrows()];
    let mut x = vec![0.0; a.nrows()];
    let stop = Stop { rtol: 1e-10, maxiter: 100, norm_b: vector::norm(&b), interrupt: &NEVER, give_up_early: false };
    let result = gmres::gmres(&a.as_square().unwrap(), &mut Nan, &b, &mut x, 40, &stop, &mut Workspace::default());
    assert!(matches!(result, Err(SphError::NotConverged { .. })), "{:?}", result.map(|p| p.iterations));
}

#[test]
fn a_preconditioner_matrix_builds_the_hierarchy_and_gives_the_same_bits_on_one_and_two_threads() {
    // the corrected Laplacian solved, its hierarchy built from the 5-point one (the same lattice,
    // row by row): the Amat/Pmat split, with several V-cycles per application
    let (a, b) = poisson(90, 2);
    let p = five_point(90);
    let (view, p_view) = (a.as_square().unwrap(), p.as_square().unwrap());
    let reference = direct(&a, &b);
    let opts = IterativeOptions {
        amg: AmgOptions { smoother: AmgSmoother::GaussSeidel, sweeps: 2, cycles: 4, ..Default::default() },
        ..options(KrylovMethod::Gmres, PreconditionerKind::Amg)
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut solver = IterativeSolver::with_preconditioner_matrix(&view, Some(&p_view), &opts, &NEVER).unwrap();
            solver.solve(&b, &NEVER).unwrap()
        })
    };
    let (one, two) = (run(1), run(2));
    assert!(one.relative_residual <= 1e-10, "{}", one.relative_residual);
    assert_eq!(one.residual_history, two.residual_history);
    assert!(one.solution.iter().zip(&two.solution).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(relative_difference(&one.solution, &reference) < 1e-8);
    // the matrix itself as its preconditioner matrix is the plain solve, bit for bit
    let plain = solve_iterative(&view, &b, &options(KrylovMethod::Gmres, PreconditionerKind::Amg), &NEVER).unwrap();
    let same = IterativeSolver::with_preconditioner_matrix(
        &view,
        Some(&view),
        &options(KrylovMethod::Gmres, PreconditionerKind::Amg),
        &NEVER,
    )
    .unwrap()
    .solve(&b, &NEVER)
    .unwrap();
    assert_eq!(plain.solution, same.solution);
}

#[test]
fn a_preconditioner_matrix_of_another_order_or_zero_cycles_is_an_invalid_argument() {
    let (a, _) = poisson(30, 2);
    let p = five_point(20);
    let opts = options(KrylovMethod::Gmres, PreconditionerKind::Amg);
    let err = IterativeSolver::with_preconditioner_matrix(
        &a.as_square().unwrap(),
        Some(&p.as_square().unwrap()),
        &opts,
        &NEVER,
    )
    .unwrap_err();
    assert!(matches!(err, SphError::InvalidArgument { argument: "preconditioner_matrix", .. }), "{err}");
    let zero = IterativeOptions { amg: AmgOptions { cycles: 0, ..Default::default() }, ..opts };
    let err = IterativeSolver::new(&a.as_square().unwrap(), &zero, &NEVER).unwrap_err();
    assert!(matches!(err, SphError::InvalidArgument { argument: "cycles", .. }), "{err}");
}
