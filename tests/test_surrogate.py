"""The preconditioner matrix (the multigrid built from another matrix than the one solved) and
the pipeline's low-order surrogate, which uses it on wide, high-order systems."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import sphkit
from sphkit.boundary import Condition
from sphkit.bvp import Method, Problem, solve_bvp
from sphkit.pipeline.compose import assemble_system
from sphkit.pipeline.surrogate import SURROGATE_CYCLES, SURROGATE_SWEEPS, build_surrogate


def poisson_2d() -> Problem:
    """lap u = f on the unit square, u = sin(pi x) sin(pi y), Dirichlet walls."""
    sides = ("left", "right", "bottom", "top")
    return Problem(
        2,
        [[0.0, 1.0]] * 2,
        lambda p: -2 * np.pi**2 * np.prod(np.sin(np.pi * p), axis=1),
        {s: Condition("dirichlet", 0.0) for s in sides},
        exact=lambda p: np.prod(np.sin(np.pi * p), axis=1),
    )


#: undamped degree 7 at h = 3.5 dx: the lattice symbol crosses zero, its own multigrid stalls
WIDE = Method(n=50, degree=7, hdx=3.5, damping="none")


def equilibrated(system):
    """(A, b, S) with every row divided by the largest entry of A's row, as the solve stage does."""
    A = sp.csr_array(system.A)
    scale = 1.0 / abs(A).max(axis=1).toarray().ravel()
    assert system.surrogate_search is not None  # the plan asked for the surrogate's neighbours
    surrogate = build_surrogate(system.plan, system.placed, system.surrogate_search, A)
    assert surrogate is not None
    D = sp.diags_array(scale)
    return sp.csr_array(D @ A), scale * system.b, sp.csr_array(D @ surrogate.matrix)


@pytest.mark.filterwarnings("ignore::sphkit.SphkitWarning")
def test_the_surrogate_converges_where_the_matrix_own_hierarchy_does_not():
    A, b, S = equilibrated(assemble_system(poisson_2d(), WIDE))
    with pytest.raises(sphkit.ConvergenceError):
        sphkit.solve(A, b, solver="gmres", maxiter=100, smoother="gauss_seidel")
    sol = sphkit.solve(
        A, b, solver="gmres", maxiter=100, smoother="gauss_seidel", preconditioner_matrix=S,
        sweeps=SURROGATE_SWEEPS, cycles=SURROGATE_CYCLES,
    )  # fmt: skip
    assert sol.relative_residual <= 1e-10 and sol.iterations < 100
    lu = sphkit.solve(A, b, solver="sparse_lu")
    assert np.abs(sol.u - lu.u).max() < 1e-6 * np.abs(lu.u).max()


@pytest.mark.filterwarnings("ignore::sphkit.SphkitWarning")
def test_solve_bvp_records_the_surrogate_it_used():
    res = solve_bvp(poisson_2d(), WIDE)
    (record,) = [r for r in res.built if r.stage == "solve"]
    assert res.solver == "gmres"
    assert record.details["surrogate"] == {"degree": 3, "hdx": 1.3, "cycles": SURROGATE_CYCLES, "sweeps": 2}
    assert "degree-3 surrogate" in record.text
    narrow = solve_bvp(poisson_2d(), Method(n=40))
    (record,) = [r for r in narrow.built if r.stage == "solve"]
    assert record.details["surrogate"] is None and "degree" in record.details["surrogate_not_used"]
    assert "surrogate" not in record.text


def laplacian_2d(m: int) -> sp.csr_array:
    T = sp.diags_array([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], offsets=[-1, 0, 1])
    return sp.csr_array(sp.kronsum(T, T))


def test_the_preconditioner_matrix_gives_the_plain_solve_when_it_is_the_matrix():
    A = laplacian_2d(30)
    b = np.ones(A.shape[0])
    plain = sphkit.solve(A, b, solver="gmres")
    same = sphkit.solve(A, b, solver="gmres", preconditioner_matrix=A.toarray())
    assert np.array_equal(plain.u, same.u) and plain.iterations == same.iterations


@pytest.mark.parametrize(
    "P, kwargs, exc, text",
    [
        (laplacian_2d(4), {}, ValueError, r"preconditioner_matrix must have the shape of A, \(25, 25\)"),
        (sp.csr_array(np.ones((25, 24))), {}, ValueError, "preconditioner_matrix must be square"),
        (sp.csr_array(np.full((25, 25), np.nan)), {}, ValueError, "preconditioner_matrix has non-finite"),
        (np.full((25, 25), np.inf), {}, ValueError, "preconditioner_matrix has non-finite"),
        (sp.csr_array(np.eye(25, dtype=complex)), {}, TypeError, "preconditioner_matrix must be an array of real"),
        ("laplacian", {}, TypeError, "preconditioner_matrix must be"),
        (None, {"cycles": 0}, ValueError, "cycles"),
        (None, {"sweeps": 1.5}, TypeError, "sweeps"),
    ],
)
def test_bad_preconditioner_matrices_name_themselves(P, kwargs, exc, text):
    with pytest.raises(exc, match=text):
        sphkit.solve(laplacian_2d(5), np.ones(25), solver="gmres", preconditioner_matrix=P, **kwargs)


def test_the_plan_makes_the_surrogate_search_only_where_it_may_be_used():
    from sphkit.pipeline.plan import plan

    wide, _ = plan(poisson_2d(), WIDE)
    assert wide.request("surrogate") is not None
    narrow, _ = plan(poisson_2d(), Method(n=50, degree=3))
    assert narrow.request("surrogate") is None
    named, _ = plan(poisson_2d(), Method(n=50, degree=7, hdx=3.5, solver="gmres"))
    assert named.request("surrogate") is None
    res = solve_bvp(poisson_2d(), WIDE)
    assert any(r.details.get("purpose") == "surrogate" for r in res.built if r.stage == "neighbours")
