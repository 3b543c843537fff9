"""A posteriori error estimates and solves to a tolerance."""

from __future__ import annotations

import numpy as np
import pytest

from sphkit.bvp import Method, solve_bvp
from sphkit.studies.effectivity import PROBLEMS, battery_method, effectivity_battery
from sphkit.studies.paper.problems import PROBLEMS as PAPER


@pytest.mark.parametrize("name", ["sin", "exp", "mixed"])
@pytest.mark.parametrize(("degree", "h"), [(3, 2.5), (5, 3.75), (7, 5.0)])
def test_estimate_tracks_the_true_error_on_the_paper_problems(name, degree, h):
    res = solve_bvp(PAPER[name](), Method(n=60, hdx=h, degree=degree), estimate=True)
    assert 1 / 3 <= res.errors["effectivity"] <= 3
    assert res.errors["estimate"] == pytest.approx(np.abs(res.u - res.reference.u).max())
    assert res.reference.built[0].details["degree"] == degree + 2
    assert [r.stage for r in res.built][-1] == "estimate" and "estimate" in res.times


def test_estimate_is_on_without_an_exact_solution_and_off_with_one():
    prob = PAPER["exp"]()
    with_exact = solve_bvp(prob, Method(n=60, hdx=2.5))
    assert "estimate" not in with_exact.errors and with_exact.reference is None
    prob.exact = None
    without = solve_bvp(prob, Method(n=60, hdx=2.5))
    assert without.errors["estimate"] > 0 and "max" not in without.errors
    with pytest.raises(ValueError, match="estimate must be"):
        solve_bvp(prob, Method(n=60), estimate="yes")


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_effectivity_goal_on_the_quick_battery():
    rows = [r for r in effectivity_battery(quick=True) if r["status"] == "ok"]
    assert len(rows) >= 40
    inside = [r for r in rows if 1 / 3 <= r["effectivity"] <= 3]
    assert len(inside) >= 0.9 * len(rows)
    assert all(r["effectivity"] >= 0.1 or r["warned"] for r in rows)


def test_unresolved_layers_keep_the_estimate_honest_or_warn():
    make, _, layout = PROBLEMS["1d layer 5 dx"]
    thin = make(1000)  # a layer 5 spacings wide at n = 1000, solved at n = 20 and 40: under a spacing
    for n in (20, 40):
        res = solve_bvp(thin, battery_method(layout, n, 5), estimate=True)
        assert any("boundary layer under-resolved" in w for w in res.warnings)
        low = any("estimate may be too low" in w for w in res.warnings)
        assert res.errors["effectivity"] >= 1 / 3 or low


@pytest.mark.parametrize("tol", [1e-4, 1e-8])
def test_tolerance_is_met_and_every_attempt_reported(tol):
    res = solve_bvp(PAPER["mixed"](), Method(), tolerance=tol)
    assert res.errors["max"] <= tol and res.errors["estimate"] <= tol
    assert res.attempts and all({"n", "degree", "hdx", "estimate", "time", "error"} <= set(a) for a in res.attempts)
    assert not res.warnings


def test_an_unreachable_tolerance_says_so_and_returns_the_best():
    res = solve_bvp(PAPER["sin"](), Method(), tolerance=1e-15)
    assert any("not reached" in w for w in res.warnings)
    assert res.errors["max"] < 1e-9
    with pytest.raises(ValueError, match="tolerance must be"):
        solve_bvp(PAPER["sin"](), Method(), tolerance=2.0)


def test_tolerance_stops_before_an_attempt_too_large_to_assemble(monkeypatch):
    import sphkit.adapt

    monkeypatch.setattr(sphkit.adapt, "MAX_ENTRIES", 200_000)
    make, _, layout = PROBLEMS["2d dirichlet"]
    res = solve_bvp(make(0), Method(layout=layout), tolerance=1e-12)
    assert any("operator entries (limit 2e+05)" in w for w in res.warnings)
    assert len(res.attempts) >= 1 and res.errors["max"] < 1e-4


@pytest.mark.parametrize("q", [1.0, 2.0, 4.0, 6.0])
def test_observed_order_recovers_the_order_of_model_differences(q):
    from sphkit.estimate import observed_order

    ns = [20, 40, 52]  # differences C (h_k^q - h_{k-1}^q) between successive sets, h = 1/n
    d = [abs(ns[k] ** -q - ns[k - 1] ** -q) for k in (1, 2)]
    assert observed_order(d[0], d[1], ns[1] / ns[0], ns[2] / ns[1]) == pytest.approx(q, rel=1e-6)


def test_richardson_estimate_of_a_finer_solve_tracks_its_error():
    from sphkit.estimate import richardson
    from sphkit.kernels import kernel

    prob = PAPER["exp"]()
    coarse, fine = (solve_bvp(prob, Method(n=n, hdx=2.5, degree=3, layout="jittered", jitter=0.3)) for n in (80, 160))
    difference, l2, ratio = richardson(fine, coarse, kernel("wendland_c4", 1), 3)
    assert ratio == pytest.approx(159 / 79)
    estimate = difference / (ratio**2 - 1)  # degree 3: second order
    assert 1 / 3 <= estimate / fine.errors["max"] <= 3 and 0 < l2 <= difference


def test_richardson_widens_the_fit_where_the_coarser_particles_do_not_determine_it():
    # 3D corners: the coarse neighbours of a fine corner particle sit in one octant of its
    # support, too few for a degree-3 fit at the solve's h (this raised before the fit widened)
    from sphkit.bvp import Condition, Problem
    from sphkit.estimate import richardson
    from sphkit.kernels import kernel

    def u(p):
        return np.prod(np.sin(np.pi * p), axis=1)

    walls = {side: Condition("dirichlet", u) for side in ("left", "right", "bottom", "top", "back", "front")}
    prob = Problem(3, [(0, 1)] * 3, rhs=lambda p: -3 * np.pi**2 * u(p), boundary=walls, exact=u)
    coarse, fine = (solve_bvp(prob, Method(n=n, degree=3, hdx=1.3)) for n in (8, 12))
    difference, _, ratio = richardson(fine, coarse, kernel("wendland_c4", 3), 3)
    # the two solves' difference lies between their errors' difference and sum
    e_c, e_f = coarse.errors["max"], fine.errors["max"]
    assert 0.5 * (e_c - e_f) <= difference <= 1.5 * (e_c + e_f) and ratio == pytest.approx(11 / 7)


def test_tolerance_reports_its_richardson_estimate_and_the_coarser_solve():
    res = solve_bvp(PAPER["sin"](), Method(), tolerance=1e-6)
    last = res.attempts[-1]
    assert res.reference is not None and len(res.reference.points) == res.attempts[-2]["particles"]
    assert res.built[-1].stage == "estimate" and res.built[-1].details["estimator"] == "richardson"
    assert res.errors["estimate"] == last["estimate"] <= 1e-6 and res.attempts[0]["estimate"] == np.inf
    # the second set's order q overestimates an error falling at the nominal order p - 1 by
    # (r^(p-1) - 1) / (r^q - 1): 34x at degree 7, q = 1.5 and r = 2
    from sphkit.adapt import SECOND_SET_ORDER

    r, p = last["ratio"], last["degree"]
    assert 1 / 3 <= res.errors["effectivity"] <= 3 * (r ** (p - 1) - 1) / (r**SECOND_SET_ORDER - 1)


def test_tolerance_says_when_the_error_falls_far_slower_than_the_degree_promises():
    from sphkit.bvp import Condition, Problem

    def u(p):
        return p[:, 0] ** 1.5  # u'' is singular at 0: every degree converges at order 1.5

    ends = {side: Condition("dirichlet", u) for side in ("left", "right")}
    rough = Problem(1, [(0, 1)], rhs=lambda p: 0.75 / np.sqrt(np.maximum(p[:, 0], 1e-300)), boundary=ends, exact=u)
    res = solve_bvp(rough, Method(), tolerance=1e-5)
    assert res.errors["max"] <= 1e-5
    assert any("not smooth at this resolution" in w for w in res.warnings), res.warnings
    smooth = solve_bvp(PAPER["sin"](), Method(), tolerance=1e-5)
    assert not any("not smooth" in w for w in smooth.warnings), smooth.warnings
