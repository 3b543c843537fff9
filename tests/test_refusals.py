"""Bad input to the public functions is a clear exception naming the argument: complex values,
out-of-range method fields, singular and endless problems."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import sphkit
from sphkit import Method, geometry
from sphkit.particles import make_particles


@pytest.fixture(autouse=True)
def _warnings_are_errors():
    """A numpy ComplexWarning (an imaginary part dropped) fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        yield


@pytest.mark.parametrize("jitter", [-1.0, float("nan"), 1.5])
def test_a_jitter_outside_0_1_is_refused_when_given_or_assigned(jitter):
    with pytest.raises(ValueError, match="jitter must"):
        Method(layout="jittered", jitter=jitter)
    method = Method(layout="jittered")
    with pytest.raises(ValueError, match="jitter must"):
        method.jitter = jitter
    assert method.jitter == 0.1
    with pytest.raises(ValueError, match="jitter must"):
        make_particles([[0.0, 1.0]], 10, layout="jittered", jitter=jitter)


def test_an_assigned_method_field_is_checked_with_the_others():
    method = Method(form="brookshaw")
    with pytest.raises(ValueError, match="damping 'residual' is for form 'corrected'"):
        method.damping = "residual"
    assert method.damping == "auto"
    with pytest.raises(TypeError, match="degree"):
        Method().degree = 3.5


def _complex_cases():
    x = np.linspace(0, 1, 12).reshape(-1, 1)
    v = np.full(12, 1 / 11)
    W = sphkit.kernel("wendland_c4")
    A = sp.diags([np.full(5, 2.0), np.full(4, -1.0), np.full(4, -1.0)], [0, 1, -1]).tocsr()
    return {
        "A": lambda: sphkit.solve(A.astype(complex), np.ones(5)),
        "A ": lambda: sphkit.factorise(A.toarray() + 1j),
        "b": lambda: sphkit.solve(A, np.ones(5) + 1j),
        "b ": lambda: sphkit.factorise(A).solve(np.ones(5) * 1j),
        "points": lambda: sphkit.laplacian(x + 1j, v, W, 0.25),
        "volumes": lambda: sphkit.interpolation(x, v + 0j, W, 0.25),
        "A  ": lambda: sphkit.spectrum(A.astype(complex)),
        "A   ": lambda: sphkit.spectrum(A.toarray() + 1j),
        "b  ": lambda: sphkit.linear_operator(x, v, W, 0.25, b=[1j]),
    }


@pytest.mark.parametrize("name", list(_complex_cases()))
def test_complex_arrays_are_a_type_error_naming_the_argument(name):
    with pytest.raises(TypeError, match=f"^{name.strip()} must be .*real"):
        _complex_cases()[name]()


def test_complex_values_of_a_field_are_a_type_error_naming_it():
    box = [[0.0, 1.0], [0.0, 1.0]]
    sides = {s: sphkit.Condition("dirichlet", 0.0) for s in ("left", "right", "bottom", "top")}
    problem = sphkit.Problem(2, box, rhs=lambda p: p[:, 0] + 1j, boundary=sides)
    with pytest.raises(TypeError, match="rhs must .*real"):
        sphkit.solve_bvp(problem, Method(n=8))
    sides["left"] = sphkit.Condition("dirichlet", lambda p: np.exp(1j * p[:, 1]))
    problem = sphkit.Problem(2, box, rhs=0.0, boundary=sides)
    with pytest.raises(TypeError, match=r"boundary value \(dirichlet\) must .*real"):
        sphkit.solve_bvp(problem, Method(n=8))
    with pytest.raises(TypeError, match="signed-distance function's values must .*real"):
        geometry.Implicit(lambda p: np.hypot(p[:, 0], p[:, 1]) - 1 + 0j, [[-1.5, 1.5], [-1.5, 1.5]])
    with pytest.raises(TypeError, match="spacing's values must .*real"):
        geometry.generate_particles(geometry.Box([0, 0], [1, 1]), lambda p: 0.1 + 0j * p[:, 0])


def _neumann_square(c: float = 0.0, dirichlet: str | None = None):
    def u(p):
        return np.cos(np.pi * p[:, 0]) * np.cos(np.pi * p[:, 1])

    sides = {s: sphkit.Condition("neumann", 0.0) for s in ("left", "right", "bottom", "top")}
    if dirichlet is not None:
        sides[dirichlet] = sphkit.Condition("dirichlet", u)
    return sphkit.Problem(2, [[0, 1], [0, 1]], rhs=lambda p: (c - 2 * np.pi**2) * u(p), boundary=sides, c=c, exact=u)


def test_a_pure_neumann_problem_warns_that_its_solution_is_unique_only_up_to_a_constant():
    with pytest.warns(sphkit.SphkitWarning, match="unique only up to a constant.*Dirichlet, or use c != 0"):
        res = sphkit.solve_bvp(_neumann_square(), Method(n=15, solver="gmres"))
    assert any("unique only up to a constant" in w for w in res.warnings)
    for pinned in (_neumann_square(c=1.0), _neumann_square(dirichlet="left")):
        res = sphkit.solve_bvp(pinned, Method(n=15))
        assert not any("up to a constant" in w for w in res.warnings)


def _heat(a: float = 1.0):
    sides = {s: sphkit.Condition("dirichlet", 0.0) for s in ("left", "right")}
    return sphkit.Problem(1, [[0, 1]], rhs=0.0, boundary=sides, a=a, initial=lambda p: np.sin(np.pi * p[:, 0]))


@pytest.mark.parametrize(
    "a, kwargs, match",
    [
        (1.0, {"t_end": 1.0, "dt": 1e-300}, r"dt = 1e-300 over t_end = 1 is 1e\+300 steps.*use dt >= 1e-07"),
        (1.0, {"t_end": 1e300, "dt": 1.0}, r"dt = 1 over t_end = 1e\+300 is 1e\+300 steps"),
        (1.0, {"t_end": 1e300, "integrator": "rk4"}, r"t_end = 1e\+300 at rk4's step .* an implicit integrator"),
        (1e4, {"t_end": 1.0, "integrator": "ssp_rk3"}, r"t_end = 1 at ssp_rk3's step .*stiff.* use t_end <= 0\.2"),
        (1.0, {"t_end": 1.0, "dt": 1e-8, "integrator": "backward_euler"}, r"1e\+08 steps, more than the 1e\+07"),
    ],
)
def test_a_run_of_more_steps_than_the_limit_is_refused_before_it_starts(a, kwargs, match):
    with pytest.raises(ValueError, match=match):
        sphkit.evolve(_heat(a), Method(n=50), estimate=False, **kwargs)


def test_a_long_implicit_run_at_its_default_step_count_ends():
    res = sphkit.evolve(_heat(), Method(n=20), 1e300, estimate=False)
    assert res.steps == 100 and np.all(np.isfinite(res.u))


def test_complex_numbers_for_fields_times_and_refinements_are_a_type_error_naming_them():
    sides = {s: sphkit.Condition("dirichlet", 0.0) for s in ("left", "right")}
    with pytest.raises(TypeError, match="rhs must be an array of real numbers"):
        sphkit.solve_bvp(sphkit.Problem(1, [[0, 1]], rhs=1j, boundary=sides), Method(n=10))
    with pytest.raises(TypeError, match=r"boundary value \(dirichlet\) must be an array of real numbers"):
        sphkit.solve_bvp(
            sphkit.Problem(1, [[0, 1]], rhs=0.0, boundary={**sides, "left": sphkit.Condition("dirichlet", 2j)}),
            Method(n=10),
        )
    heat = sphkit.Problem(1, [[0, 1]], rhs=0.0, boundary=sides, initial=1j)
    with pytest.raises(TypeError, match="initial must be an array of real numbers"):
        sphkit.evolve(heat, Method(n=10), 0.1, estimate=False)
    heat = sphkit.Problem(1, [[0, 1]], rhs=0.0, boundary=sides, initial=0.0)
    with pytest.raises(TypeError, match="outputs must be an array of real numbers"):
        sphkit.evolve(heat, Method(n=10), 0.1, outputs=[0.05j], estimate=False)
    with pytest.raises(TypeError, match="refine point must be an array of real numbers"):
        geometry.Refinement(0.05, (0.5j, 0.5), 0.5, 0.1)


def test_a_cfl_too_small_for_the_step_limit_names_the_cfl_to_use():
    with pytest.raises(ValueError, match=r"cfl = 1e-09 \(a step of .*\) over t_end = 1 is .* use cfl >= 0\.000"):
        sphkit.evolve(_heat(), Method(n=50), 1.0, cfl=1e-9, integrator="rk4", estimate=False)
