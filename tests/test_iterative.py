"""Iterative solves (GMRES, BiCGStab, CG with multigrid, ILU(0), Jacobi) against direct ones."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import scipy.sparse as sp
from interrupting import interrupt_after_ready

import sphkit
from sphkit.boundary import Condition
from sphkit.bvp import Method, Problem, solve_bvp
from sphkit.linalg import KRYLOV_SOLVERS, PRECONDITIONERS


def poisson(dim: int, right: str = "dirichlet") -> Problem:
    """lap u = f on the unit interval/square/cube, u = prod sin(pi x_k) (du/dn = -pi sin... on
    the right side when ``right="neumann"``)."""
    sides = [s for axis in (("left", "right"), ("bottom", "top"), ("back", "front"))[:dim] for s in axis]
    boundary = {s: Condition("dirichlet", 0.0) for s in sides}
    if right == "neumann":  # du/dx at x = 1 (outward normal +x) of prod sin(pi x_k)
        boundary["right"] = Condition(
            "neumann", lambda p: -np.pi * np.prod(np.sin(np.pi * p[:, 1:]), axis=1) if dim > 1 else -np.pi
        )
    return Problem(
        dim,
        [[0.0, 1.0]] * dim,
        lambda p: -dim * np.pi**2 * np.prod(np.sin(np.pi * p), axis=1),
        boundary,
        exact=lambda p: np.prod(np.sin(np.pi * p), axis=1),
    )


CASES = [
    # (id, dim, right side, method keywords)
    ("1d-corrected", 1, "dirichlet", dict(n=300, degree=3)),
    ("2d-corrected", 2, "dirichlet", dict(n=40)),
    ("2d-jittered", 2, "dirichlet", dict(n=40, layout="jittered", jitter=0.2)),
    ("2d-brookshaw", 2, "dirichlet", dict(n=40, form="brookshaw")),
    ("2d-neumann-rows", 2, "neumann", dict(n=40, hdx=2.0)),
    ("2d-ghosts", 2, "dirichlet", dict(n=40, boundary="ghost")),
    ("3d-corrected", 3, "dirichlet", dict(n=12)),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("krylov", ["gmres", "bicgstab"])
def test_iterative_solutions_match_the_direct_ones(case, krylov):
    _, dim, right, kw = case
    problem = poisson(dim, right)
    direct = solve_bvp(problem, Method(solver="sparse_lu", **kw))
    iterative = solve_bvp(problem, Method(solver=krylov, **kw))
    scale = np.max(np.abs(direct.u))
    assert np.max(np.abs(iterative.u - direct.u)) < 1e-7 * scale
    (record,) = [r for r in iterative.built if r.stage == "solve"]
    assert record.details["solver"] == krylov and record.details["chosen_by"] == "method.solver"
    assert record.details["iterations"] >= 1 and record.details["relative_residual"] <= 1e-10
    assert np.isnan(iterative.condition)  # not estimated, and not faked


def laplacian_2d(m: int) -> sp.csr_array:
    T = sp.diags_array([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], offsets=[-1, 0, 1])
    eye = sp.eye_array(m)
    return sp.csr_array(sp.kron(T, eye) + sp.kron(eye, T))


def test_solution_reports_iterations_and_residuals():
    A = laplacian_2d(30)
    rng = np.random.default_rng(0)
    b = rng.normal(size=A.shape[0])
    for method in KRYLOV_SOLVERS:
        sol = sphkit.solve(A, b, solver=method, rtol=1e-9)
        assert sol.solver == method and sol.preconditioner == "amg" and sol.converged
        assert sol.levels >= 2
        history = sol.residual_history
        assert history[0] == pytest.approx(1.0) and len(history) == sol.iterations + 1
        assert sol.relative_residual <= 1e-9
        assert np.linalg.norm(A @ sol.u - b) / np.linalg.norm(b) == pytest.approx(sol.relative_residual, rel=1e-6)
        assert np.isnan(sol.condition) and sol.backward_error < 1e-9
        assert set(sol.times) == {"setup", "solve"}


@pytest.mark.parametrize("solver", KRYLOV_SOLVERS)
@pytest.mark.parametrize("matrix_scale, rhs_scale", [(1.0, 1e-200), (1.0, 1e160), (1e300, 1.0)])
def test_krylov_solves_at_extreme_scales(solver, matrix_scale, rhs_scale):
    """A right-hand side of 1e-200 or 1e160 (whose squared norm underflows or overflows) and a
    matrix of 1e300 give the solution the sparse LU gives: the solve runs on the system
    scaled to unit largest entries (A * 1e300 made GMRES read past its Krylov basis, a Rust
    panic; the small and large right-hand sides returned zero after 0 iterations)."""
    A = laplacian_2d(40) * matrix_scale
    b = np.random.default_rng(2).normal(size=A.shape[0]) * rhs_scale
    direct = sphkit.solve(A, b, solver="sparse_lu").u
    sol = sphkit.solve(A, b, solver=solver)
    assert sol.converged and sol.iterations >= 1 and 0 < sol.relative_residual <= 1e-10
    np.testing.assert_allclose(sol.u, direct, rtol=0, atol=1e-8 * np.abs(direct).max())
    assert np.abs(direct).max() > 0


def test_several_right_hand_sides_and_every_preconditioner():
    A = laplacian_2d(20) + sp.diags_array(np.linspace(0, 1, 400))  # not symmetric under scaling
    B = np.random.default_rng(1).normal(size=(400, 3))
    exact = np.linalg.solve(A.toarray(), B)
    for p in PRECONDITIONERS:
        sol = sphkit.solve(A, B, solver="gmres", preconditioner=p)
        assert sol.u.shape == (400, 3) and len(sol.residual_history) == 3
        np.testing.assert_allclose(sol.u, exact, rtol=0, atol=1e-8 * np.abs(exact).max())


def test_unsorted_and_repeated_entries_are_accepted():
    A = laplacian_2d(12).tocoo()
    # every entry split in two halves, in reversed order within each row
    rows, cols, vals = np.r_[A.row, A.row], np.r_[A.col, A.col], np.r_[A.data, A.data] / 2
    order = np.lexsort((-cols, rows))
    indptr = np.r_[0, np.cumsum(np.bincount(rows, minlength=144))]
    messy = sp.csr_array((vals[order], cols[order], indptr), shape=(144, 144))
    assert not messy.has_canonical_format
    b = np.ones(144)
    for p in ("amg", "ilu0"):
        sol = sphkit.solve(messy, b, solver="gmres", preconditioner=p)
        np.testing.assert_allclose(sol.u, sphkit.solve(A, b, solver="sparse_lu").u, atol=1e-9)


def test_no_convergence_raises_convergence_error():
    A = laplacian_2d(40)
    with pytest.raises(sphkit.ConvergenceError, match="maxiter") as info:
        sphkit.solve(A, np.ones(1600), solver="gmres", preconditioner="none", maxiter=3)
    err = info.value
    assert isinstance(err, sphkit.SphkitError)
    assert err.iterations == 3 and 1e-10 < err.relative_residual < 1
    again = pickle.loads(pickle.dumps(err))
    assert (again.iterations, again.relative_residual, str(again)) == (3, err.relative_residual, str(err))


@pytest.mark.parametrize(
    ("kwargs", "exc", "text"),
    [
        (dict(preconditioner="multigrid"), ValueError, "preconditioner"),
        (dict(rtol=0.0), ValueError, "rtol"),
        (dict(rtol=1.5), ValueError, "rtol"),
        (dict(rtol="tight"), TypeError, "rtol"),
        (dict(maxiter=0), ValueError, "maxiter"),
        (dict(maxiter=2.5), TypeError, "maxiter"),
        (dict(restart=True), TypeError, "restart"),
        (dict(solver="cg", preconditioner="ilu0"), ValueError, "symmetric"),
    ],
)
def test_bad_arguments_name_themselves(kwargs, exc, text):
    kwargs = {"solver": "gmres", **kwargs}
    with pytest.raises(exc, match=text):
        sphkit.solve(laplacian_2d(5), np.ones(25), **kwargs)


def test_auto_chooses_by_size_and_records_it():
    from sphkit.linalg import ITERATIVE_MIN_N

    assert sphkit.choose_solver(laplacian_2d(5)) == "dense_lu"
    below = int(np.sqrt(ITERATIVE_MIN_N - 1))
    above = below + 1
    assert sphkit.choose_solver(laplacian_2d(below)) == "sparse_lu"
    assert sphkit.choose_solver(laplacian_2d(above)) == "gmres"
    assert sphkit.choose_solver(sp.diags_array([np.ones(9999), 2 * np.ones(10000)], offsets=[-1, 0])) == "band_lu"
    assert sphkit.solve(laplacian_2d(above), np.ones(above * above)).solver == "gmres"
    res = solve_bvp(poisson(2), Method(n=40))
    (record,) = [r for r in res.built if r.stage == "solve"]
    assert record.details["solver"] == "gmres" and record.details["chosen_by"] == "auto"
    assert record.details["iterations"] > 0 and "iterations" in record.text
    small = solve_bvp(poisson(2), Method(n=12))
    (record,) = [r for r in small.built if r.stage == "solve"]
    assert record.details["solver"] == "sparse_lu" and record.details["chosen_by"] == "auto"


def test_scene_solver_settings():
    from sphkit.scene import scene_from_dict

    base = {
        "problem": {
            "dim": 1,
            "domain": [[0, 1]],
            "rhs": "0",
            "boundary": {"left": {"dirichlet": 0}, "right": {"dirichlet": 1}},
        },
        "particles": {"n": 50},
    }
    scene = scene_from_dict({**base, "solver": {"name": "bicgstab", "preconditioner": "ilu0", "rtol": 1e-12}})
    assert (scene.method.solver, scene.method.preconditioner, scene.method.rtol) == ("bicgstab", "ilu0", 1e-12)
    with pytest.raises(ValueError, match="solver.rtol"):
        scene_from_dict({**base, "solver": {"rtol": 2}})
    with pytest.raises(ValueError, match="solver.preconditioner"):
        scene_from_dict({**base, "solver": {"preconditioner": "magic"}})


def test_ctrl_c_ends_a_long_solve():
    # Jacobi-preconditioned GMRES on a large grid, asked for more than it can reach: runs for
    # minutes unless interrupted
    script = """
        import numpy as np, scipy.sparse as sp, signal, sphkit, sys
        # a shell's background jobs start with SIGINT ignored: restore Python's own handler
        signal.signal(signal.SIGINT, signal.default_int_handler)
        m = 700
        T = sp.diags_array([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], offsets=[-1, 0, 1])
        A = sp.csr_array(sp.kron(T, sp.eye_array(m)) + sp.kron(sp.eye_array(m), T))
        print("ready", flush=True)
        try:
            sphkit.solve(A, np.ones(m * m), solver="gmres", preconditioner="jacobi", rtol=1e-14, maxiter=10**7)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            # the process is still usable
            print(sphkit.solve(A[:100, :100], np.ones(100)).backward_error < 1e-14, flush=True)
        """
    out, elapsed = interrupt_after_ready(script)
    assert out == ["interrupted", "True"]
    assert elapsed < 2.0, f"took {elapsed:.2f} s to stop"


@pytest.mark.parametrize("wait", [0.3, 1.2, 2.4])
def test_ctrl_c_ends_a_2d_boundary_value_solve_in_any_stage(wait):
    # 200^2 particles at degree 7, damped: about 4 s, the signal in the neighbour, operator and
    # solve stages
    script = """
        import numpy as np, signal, sphkit
        from sphkit.boundary import Condition
        from sphkit.bvp import Method, Problem
        signal.signal(signal.SIGINT, signal.default_int_handler)
        u = lambda p: np.sin(2 * p[:, 0]) * np.cos(p[:, 1])
        walls = {s: Condition("dirichlet", u) for s in ("left", "right", "bottom", "top")}
        problem = Problem(2, [(0, 1)] * 2, rhs=lambda p: -5 * u(p), boundary=walls, exact=u)
        print("ready", flush=True)
        try:
            sphkit.solve_bvp(problem, Method(n=200, degree=7, hdx=3.5))
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
        """
    out, elapsed = interrupt_after_ready(script, wait=wait)
    assert out == ["interrupted"]
    assert elapsed < 0.5, f"took {elapsed:.2f} s to stop"


def test_auto_falls_back_to_the_lu_when_the_iteration_fails():
    # strongly indefinite (Helmholtz-like): multigrid-preconditioned GMRES stalls here
    A = sp.csr_array(laplacian_2d(30) - 3.5 * sp.eye_array(900))
    b = np.random.default_rng(2).normal(size=900)
    with pytest.raises(sphkit.ConvergenceError):
        sphkit.solve(A, b, solver="gmres", maxiter=20)
    sol = sphkit.solve(A, b, maxiter=20)
    assert sol.solver == "sparse_lu" and "gmres did not converge" in sol.fallback and sol.fallback_kind == "failed"
    # with auto's own cap, GMRES stops once its rate projects past it, not at the cap
    sol = sphkit.solve(A, b)
    cap = sphkit.linalg.auto_maxiter(900)
    assert sol.solver == "sparse_lu" and "projected" in sol.fallback and sol.fallback_kind == "slow"
    assert int(sol.fallback.split(" after ")[1].split()[0]) < cap, sol.fallback
    np.testing.assert_allclose(sol.u, sphkit.solve(A, b, solver="sparse_lu").u, rtol=1e-10, atol=1e-12)
    assert sphkit.solve(laplacian_2d(30), b).fallback == ""
    # a zero diagonal, which the smoother would divide by: the LU pivots past it
    Z = laplacian_2d(30).tolil()
    Z[0, 0] = 0.0
    Z = sp.csr_array(Z)
    with pytest.raises(sphkit.SingularSystemError, match="zero diagonal"):
        sphkit.solve(Z, b, solver="gmres")
    sol = sphkit.solve(Z, b)
    assert sol.solver == "sparse_lu" and "could not be preconditioned" in sol.fallback


def test_an_ordering_function_runs_only_for_the_sparse_lu():
    A, b = laplacian_2d(30), np.ones(900)
    calls = []

    def ordering():
        calls.append(1)
        return "colamd"

    assert sphkit.solve(A, b, solver="gmres", ordering=ordering).solver == "gmres"
    assert calls == []
    assert sphkit.solve(A, b, solver="sparse_lu", ordering=ordering).ordering == "colamd"
    assert calls == [1]
