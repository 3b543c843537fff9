"""When the error estimate cannot be trusted it says so (in ``result.warnings`` and through
Python's warnings), and a failure of one of its own solves says that it came from there."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from test_evolve import heat_1d

import sphkit
from sphkit.bvp import Condition, Method, Problem, solve_bvp


def exponential(eps: float) -> Problem:
    """u = exp(-x/eps) on (0, 1) from u'' = u / eps^2 given as data (no coefficient shows a layer)."""

    def u(p):
        return np.exp(-p[:, 0] / eps)

    boundary = {"left": Condition("dirichlet", 1.0), "right": Condition("dirichlet", float(np.exp(-1 / eps)))}
    return Problem(1, [(0, 1)], rhs=lambda p: u(p) / eps**2, boundary=boundary, exact=u)


def test_a_right_hand_side_the_particles_miss_warns_that_the_estimate_may_be_too_low():
    with pytest.warns(sphkit.SphkitWarning, match="estimate may be too low: the particles do not resolve the right"):
        res = solve_bvp(exponential(1e-3), Method(n=100, hdx=2.0), estimate=True)
    assert res.errors["effectivity"] < 1e-2  # the estimate 4.6e-3 against an error of 0.99
    assert any("do not resolve the right-hand side" in w for w in res.warnings)


@pytest.mark.parametrize("eps, n", [(0.1, 100), (1.0, 30), (0.03, 400)])
def test_a_resolved_right_hand_side_does_not_warn(eps, n):
    with warnings.catch_warnings():
        warnings.simplefilter("error", sphkit.SphkitWarning)
        res = solve_bvp(exponential(eps), Method(n=n), estimate=True)
    assert res.warnings == [] and 1 / 3 <= res.errors["effectivity"] <= 3


def _poisson_2d() -> Problem:
    sides = ("left", "right", "bottom", "top")
    return Problem(
        2,
        [(0, 1)] * 2,
        rhs=lambda p: np.sin(3 * p[:, 0]) + p[:, 1],
        boundary={s: Condition("dirichlet", 0.0) for s in sides},
    )


def test_a_companion_solve_that_does_not_converge_says_it_was_the_estimates():
    # GMRES converges at degree 3 here, not on the degree-5 system of the estimate
    method = Method(n=24, solver="gmres")
    assert solve_bvp(_poisson_2d(), method, estimate=False).iterations > 0
    with pytest.raises(sphkit.ConvergenceError, match="the error estimate's companion solve") as info:
        solve_bvp(_poisson_2d(), method)
    message = str(info.value)
    assert "degree 5" in message and "estimate=False" in message and "sparse_lu" in message
    assert info.value.iterations > 0


def test_evolve_checks_its_estimate_before_the_main_run(monkeypatch):
    def not_reached(*args, **kwargs):
        raise AssertionError("the main run started")

    monkeypatch.setattr(sphkit.evolution, "integrate", not_reached)
    with pytest.raises(ValueError, match="estimate must be"):
        sphkit.evolve(heat_1d(), Method(n=21, hdx=2.0), 0.1, estimate="yes")
    # 6.7e6 steps run; the reference run's half step would take 1.3e7, above MAX_STEPS
    with pytest.raises(
        ValueError, match=r"the error estimate.s reference run \(degree 5.*half the step.*estimate=False"
    ):
        sphkit.evolve(heat_1d(), Method(n=21, hdx=2.0), 1.0, dt=1.5e-7, integrator="backward_euler", estimate=True)
