"""Time-dependent problems: integrators' orders, explicit limits, boundary conditions in time."""

from __future__ import annotations

import numpy as np
import pytest

import sphkit
from sphkit import geometry
from sphkit.bvp import Condition, Method, Problem, solve_bvp
from sphkit.scene import run_scene, scene_from_dict


def cubic_problem() -> Problem:
    """u = (1 + sin 3t)(x - x^3) + t x: cubic in x, so the degree-3 operator is exact in space
    and every error is the integrator's."""

    def exact(p, t):
        x = p[:, 0]
        return (1 + np.sin(3 * t)) * (x - x**3) + t * x

    def f(p, t):
        x = p[:, 0]
        return 3 * np.cos(3 * t) * (x - x**3) + x + 6 * x * (1 + np.sin(3 * t))

    return Problem(
        1,
        [(0, 1)],
        rhs=f,
        boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", lambda p, t: t + 0 * p[:, 0])},
        exact=exact,
        initial=lambda p: exact(p, 0.0),
    )


def heat_1d(left="dirichlet") -> Problem:
    """u = exp(-pi^2 t) sin(pi x), or with u'(0) = 0 the mode exp(-pi^2/4 t) cos(pi x / 2)."""
    if left == "dirichlet":

        def exact(p, t):
            return np.exp(-(np.pi**2) * t) * np.sin(np.pi * p[:, 0])
    else:

        def exact(p, t):
            return np.exp(-(np.pi**2) / 4 * t) * np.cos(np.pi * p[:, 0] / 2)

    return Problem(
        1,
        [(0, 1)],
        rhs=0.0,
        boundary={"left": Condition(left, 0.0), "right": Condition("dirichlet", 0.0)},
        exact=exact,
        initial=lambda p: exact(p, 0.0),
    )


def orders(errors) -> np.ndarray:
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


@pytest.mark.parametrize(
    ("name", "order", "steps"),
    [
        ("backward_euler", 1, (10, 20, 40)),
        ("crank_nicolson", 2, (10, 20, 40)),
        ("bdf2", 2, (20, 40, 80)),
        ("forward_euler", 1, (2000, 4000)),
        ("ssp_rk3", 3, (1000, 2000)),
        ("rk4", 4, (600, 1200)),
    ],
)
def test_observed_orders_in_time(name, order, steps):
    prob = cubic_problem()
    n = 11 if name == "rk4" else 21  # rk4's errors reach round-off before its limit allows fewer steps at 21
    errs = [sphkit.evolve(prob, Method(n=n, hdx=2.0), 1.0, dt=1 / s, integrator=name).errors["max"] for s in steps]
    assert orders(errs) == pytest.approx(order, abs=0.25)


def test_observed_order_in_space_is_the_operators():
    # rk4 at 0.5 of its limit: the time error is far below the spatial one
    errs = [
        sphkit.evolve(heat_1d(), Method(n=n, hdx=2.0), 0.1, cfl=0.5, integrator="rk4").errors["max"]
        for n in (21, 41, 81)
    ]
    assert orders(errs) == pytest.approx(2.0, abs=0.2)


def test_neumann_and_time_dependent_walls():
    prob = heat_1d("neumann")
    res = sphkit.evolve(prob, Method(n=41, hdx=2.0), 0.5, integrator="bdf2", dt=0.005)
    assert res.errors["max"] < 5e-4
    # the same through the explicit path: boundary values follow from the Neumann row each stage
    exp = sphkit.evolve(prob, Method(n=41, hdx=2.0), 0.5, integrator="ssp_rk3")
    assert exp.errors["max"] < 5e-4
    assert abs(exp.u[0] - res.u[0]) < 5e-4


def test_explicit_limit_matches_the_spectral_prediction():
    """The measured limit (bisection on long runs from rough data) is within 10% of the
    spectral one; just above it the run grows, just below it stays bounded."""
    rough = np.random.default_rng(1).standard_normal(41)
    rough[[0, -1]] = 0
    prob = heat_1d()
    prob.initial = lambda p: rough
    method = Method(n=41, hdx=2.0)
    predicted = sphkit.evolve(prob, method, 1e-3, integrator="forward_euler").built
    limit = next(r.details["limit"] for r in predicted if r.stage == "spectrum")

    def grows(dt):
        res = sphkit.evolve(prob, method, 600 * dt, dt=dt, integrator="forward_euler", check=False)
        return np.abs(res.u).max() > np.abs(rough).max()

    lo, hi = 0.5 * limit, 2.0 * limit
    assert not grows(lo) and grows(hi)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if grows(mid) else (mid, hi)
    assert lo == pytest.approx(limit, rel=0.10)
    assert not grows(0.97 * limit) and grows(1.05 * limit)


def test_an_explicit_step_above_the_limit_is_refused_before_it_starts():
    with pytest.raises(sphkit.StabilityError, match="exceeds the largest stable step") as info:
        sphkit.evolve(heat_1d(), Method(n=41, hdx=2.0), 0.1, dt=1e-3, integrator="forward_euler")
    assert 0 < info.value.limit < 1e-3
    with pytest.raises(sphkit.StabilityError, match="non-finite"):
        sphkit.evolve(heat_1d(), Method(n=41, hdx=2.0), 2.0, dt=2e-3, integrator="forward_euler", check=False)


def test_outputs_are_kept_at_the_nearest_steps():
    res = sphkit.evolve(heat_1d(), Method(n=21, hdx=2.0), 1.0, dt=0.1, outputs=[0.25, 0.5, 1.0])
    assert res.t == pytest.approx([0.0, 0.2, 0.5, 1.0]) or res.t == pytest.approx([0.0, 0.3, 0.5, 1.0])
    assert res.history.shape == (4, 21) and np.array_equal(res.history[-1], res.u)
    assert res.steps == 10 and res.dt == pytest.approx(0.1)
    # a dt that does not divide t_end is shortened to one that does
    assert sphkit.evolve(heat_1d(), Method(n=21, hdx=2.0), 1.0, dt=0.3).dt == pytest.approx(0.25)


def test_disc_with_a_boundary_value_in_time():
    def exact(p, t):
        return np.exp(-2 * t) * np.sin(p[:, 0]) * np.sin(p[:, 1]) + t

    disc = geometry.Disc([0.0, 0.0], 1.0)
    prob = Problem(
        2,
        disc,
        rhs=1.0,
        boundary={part: Condition("dirichlet", exact) for part in disc.parts},
        exact=exact,
        initial=lambda p: exact(p, 0.0),
    )
    res = sphkit.evolve(prob, Method(spacing=0.1, hdx=2.0), 0.5, dt=0.01, integrator="crank_nicolson")
    assert res.errors["max"] < 2e-3
    assert [r.stage for r in res.built][-3:] == ["system", "spectrum", "integrate"]
    assert set(res.times) >= {"plan", "particles", "neighbours", "operators", "system", "spectrum", "integrate"}


def test_growing_modes_are_warned_about_and_damped_by_default():
    undamped = Method(n=100, hdx=3.0, degree=5, damping="none")
    res = sphkit.evolve(heat_1d(), undamped, 0.01, integrator="bdf2", dt=0.001)
    assert any("growing mode" in w for w in res.warnings)
    assert res.spectrum.rightmost.real > 50  # the issue's +74
    damped = sphkit.evolve(heat_1d(), Method(n=100, hdx=3.0, degree=5), 0.1, integrator="bdf2", dt=0.001)
    assert not damped.warnings and damped.spectrum.rightmost.real == pytest.approx(-(np.pi**2), rel=1e-4)
    assert damped.errors["max"] < 5e-5  # bdf2 at dt = 1e-3 (the spatial error is below 1e-6)
    assert "residual damping" in str(next(r for r in damped.built if r.stage == "operators"))


def test_bad_time_input_is_named():
    prob, m = heat_1d(), Method(n=21, hdx=2.0)
    with pytest.raises(ValueError, match="t_end must be finite"):
        sphkit.evolve(prob, m, -1.0)
    with pytest.raises(ValueError, match="not both"):
        sphkit.evolve(prob, m, 1.0, dt=0.1, cfl=0.5)
    with pytest.raises(ValueError, match="outputs must be times"):
        sphkit.evolve(prob, m, 1.0, outputs=[2.0])
    with pytest.raises(ValueError, match="integrator must be one of"):
        sphkit.evolve(prob, m, 1.0, integrator="euler")
    with pytest.raises(ValueError, match="boundary 'rows'"):
        sphkit.evolve(prob, Method(n=21, hdx=2.0, boundary="ghost"), 1.0)
    no_initial = heat_1d()
    no_initial.initial = None
    with pytest.raises(ValueError, match="problem.initial"):
        sphkit.evolve(no_initial, m, 1.0)
    with pytest.raises(ValueError, match="depends on the time t"):
        solve_bvp(cubic_problem(), m)


TIME_SCENE = {
    "problem": {
        "dim": 1,
        "domain": [[0.0, 1.0]],
        "rhs": "x",
        "initial": "sin(pi*x)",
        "exact": "exp(-pi**2*t)*sin(pi*x) + x*t",
        "boundary": {"left": {"dirichlet": 0.0}, "right": {"dirichlet": "t"}},
    },
    "particles": {"n": 41},
    "kernel": {"hdx": 2.0},
    "time": {"t_end": 0.2, "dt": 0.01, "integrator": "crank_nicolson", "outputs": [0.1, 0.2]},
}


def test_time_scenes_run_and_report():
    report = run_scene(scene_from_dict(TIME_SCENE))
    assert report["integrator"] == "crank_nicolson" and report["steps"] == 20
    assert report["t"] == pytest.approx([0.0, 0.1, 0.2])
    assert report["errors"]["max"] < 2e-3  # the spatial error at n = 41 (7e-4 with rk4)
    assert report["spectrum"]["growing"] == 0 and report["spectrum"]["rightmost"][0] < 0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"time": {"dt": 0.1}}, "time.t_end: missing"),
        ({"time": {"t_end": 1.0, "dt": 0.1, "cfl": 0.5}}, "time.cfl: give"),
        ({"time": {"t_end": 1.0, "integrator": "heun"}}, "time.integrator"),
        ({"time": {"t_end": 1.0, "outputs": [3.0]}}, "time.outputs"),
        ({"time": {"t_end": 1.0, "when": 1}}, "time.when"),
        ({"time": None}, "problem.initial: only for a time-dependent scene"),
    ],
)
def test_time_scene_errors_name_the_key(change, message):
    data = {**TIME_SCENE, **change}
    data = {k: v for k, v in data.items() if v is not None}
    with pytest.raises((ValueError, TypeError), match=message):
        scene_from_dict(data)


def test_t_is_only_for_time_dependent_scenes():
    data = {k: v for k, v in TIME_SCENE.items() if k != "time"}
    data["problem"] = {k: v for k, v in data["problem"].items() if k != "initial"}
    with pytest.raises(ValueError, match="problem.exact: the time t is allowed only"):
        scene_from_dict(data)
    missing = {**TIME_SCENE, "problem": {k: v for k, v in TIME_SCENE["problem"].items() if k != "initial"}}
    with pytest.raises(ValueError, match="problem.initial: missing"):
        scene_from_dict(missing)


@pytest.mark.parametrize("name", ["bdf2", "crank_nicolson", "rk4", "backward_euler"])
def test_time_dependent_runs_estimate_their_error(name):
    res = sphkit.evolve(
        heat_1d(), Method(n=21, hdx=2.0), 0.5, dt=None if name == "rk4" else 0.01, integrator=name, estimate=True
    )
    assert 1 / 3 <= res.errors["effectivity"] <= 3
    assert [r.stage for r in res.built][-1] == "estimate"
    free = heat_1d()
    free.exact = None  # no exact solution: the estimate is on by default
    assert "estimate" in sphkit.evolve(free, Method(n=21, hdx=2.0), 0.1, dt=0.01).errors
    assert "estimate" not in sphkit.evolve(heat_1d(), Method(n=21, hdx=2.0), 0.1, dt=0.01).errors


def test_implicit_steps_with_a_krylov_solver_match_the_factorisation():
    def exact(p, t):
        return np.exp(-2 * np.pi**2 * t) * np.sin(np.pi * p[:, 0]) * np.sin(np.pi * p[:, 1])

    sides = {s: Condition("dirichlet", 0.0) for s in ("left", "right", "bottom", "top")}
    prob = Problem(2, [(0, 1), (0, 1)], rhs=0.0, boundary=sides, exact=exact, initial=lambda p: exact(p, 0.0))
    direct = sphkit.evolve(prob, Method(n=17, hdx=2.0), 0.05, dt=0.005, check=False)
    krylov = sphkit.evolve(prob, Method(n=17, hdx=2.0, solver="gmres", rtol=1e-12), 0.05, dt=0.005, check=False)
    assert np.abs(krylov.u - direct.u).max() < 1e-9
    assert direct.errors["max"] < 0.05  # n = 17: a coarse solve, the point is the agreement above
    record = next(r for r in krylov.built if r.stage == "integrate")
    assert record.details["factorisations"] == 0
    assert record.details["solves"]["gmres"]["steps"] == 10
    assert "gmres on 10 step(s)" in record.text


@pytest.mark.parametrize(
    "exact, takes_t",
    [(lambda p: np.sin(np.pi * p[:, 0]), False), (lambda p, t: np.sin(np.pi * p[:, 0]), True)],
    ids=["points only", "ignores t"],
)
def test_an_exact_solution_without_time_is_warned_about(exact, takes_t):
    """u = exp(-pi^2 t) sin(pi x) decays to 0.37 of its size by t = 0.1: an exact solution that
    is the same at every t compares against the initial condition."""
    from dataclasses import replace

    problem = replace(heat_1d(), exact=exact)
    with pytest.warns(sphkit.SphkitWarning, match="time-independent") as caught:
        res = sphkit.evolve(problem, Method(n=41, hdx=2.0), 0.1, dt=0.005)
    (warning,) = [w for w in res.warnings if "time-independent" in w]
    assert str(caught[0].message) in res.warnings
    assert ("takes no time argument" in warning) is not takes_t
    assert "exact(points, t)" in warning
    # a time-dependent exact solution, or one of a solution that does not change, is not
    right = sphkit.evolve(heat_1d(), Method(n=41, hdx=2.0), 0.1, dt=0.005)
    assert not any("time-independent" in w for w in right.warnings)
    steady = Problem(
        1,
        [(0, 1)],
        rhs=0.0,
        boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 1.0)},
        exact=lambda p: p[:, 0],
        initial=lambda p: p[:, 0],
    )
    res = sphkit.evolve(steady, Method(n=41, hdx=2.0), 0.1, dt=0.005)
    assert not res.warnings and res.errors["max"] < 1e-10


def test_progress_is_reported_during_a_run_and_after_its_last_step(monkeypatch, capsys):
    from sphkit.pipeline import integrate

    calls = []
    monkeypatch.setattr(integrate, "PROGRESS_EVERY", 0.0)  # report after every step
    r = sphkit.evolve(heat_1d(), Method(n=21), 0.05, dt=0.01, progress=lambda *a: calls.append(a), estimate=False)
    assert [c[0] for c in calls] == list(range(1, r.steps + 1))
    assert all(c[1] == r.steps for c in calls)
    assert calls[-1][2] == pytest.approx(0.05)
    sphkit.evolve(heat_1d(), Method(n=21), 0.05, dt=0.01, progress=True, estimate=False)
    lines = capsys.readouterr().err.splitlines()
    assert lines[-1].startswith(f"evolve: step {r.steps} of {r.steps}, t = 0.05")
    with pytest.raises(TypeError, match="progress"):
        sphkit.evolve(heat_1d(), Method(n=21), 0.05, dt=0.01, progress="yes")


def test_ctrl_c_ends_a_long_run():
    from interrupting import interrupt_after_ready

    # an explicit run of a million small steps: minutes unless interrupted
    script = """
        import numpy as np, signal, sphkit
        from sphkit.bvp import Condition, Method, Problem
        signal.signal(signal.SIGINT, signal.default_int_handler)
        walls = {"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)}
        problem = Problem(1, [(0, 1)], rhs=0.0, boundary=walls, initial=lambda p: np.sin(np.pi * p[:, 0]))
        print("ready", flush=True)
        try:
            sphkit.evolve(problem, Method(n=41), 1.0, dt=1e-6, integrator="rk4", estimate=False)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
        """
    out, elapsed = interrupt_after_ready(script, wait=1.5)
    assert out == ["interrupted"]
    assert elapsed < 0.5, f"took {elapsed:.2f} s to stop"
