"""Residual damping: consistent, symmetric negative semidefinite, and it removes growing modes."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import sphkit
from sphkit.bvp import Condition, Method, Problem, solve_bvp
from sphkit.damping import GAMMA_FLOOR, SAFETY, damping_strength, residual_damping, residual_matrix
from sphkit.evolution import discretise
from sphkit.particles import make_particles


def jittered_square(n=14, jitter=0.3):
    ps = make_particles([(0, 1), (0, 1)], n, layout="jittered", jitter=jitter, seed=3)
    return ps.points, ps.volumes, ps.spacing


@pytest.mark.parametrize("degree", [3, 5])
def test_residual_annihilates_the_polynomials_of_its_degree_walls_included(degree):
    pts, vol, dx = jittered_square()
    R = residual_matrix(pts, vol, degree, dx)
    rng = np.random.default_rng(0)
    for _ in range(3):  # a random polynomial of the degree
        coef = rng.standard_normal((degree + 1, degree + 1))
        u = sum(coef[i, j] * pts[:, 0] ** i * pts[:, 1] ** j for i in range(degree + 1) for j in range(degree + 1 - i))
        assert np.abs(R @ u).max() < 1e-9 * np.abs(u).max()
    # and not a higher one: it is a residual, not zero
    u = pts[:, 0] ** (degree + 1)
    assert np.abs(R @ u).max() > 1e-6


def test_damping_is_symmetric_negative_semidefinite():
    pts, vol, dx = jittered_square()
    S = residual_damping(pts, vol, sphkit.kernel("wendland_c4", 2), 2.5, 5, dx).toarray()
    assert np.abs(S - S.T).max() < 1e-12 * np.abs(S).max()
    assert np.linalg.eigvalsh(S).max() < 1e-9 * np.abs(S).max()


def test_damping_added_to_an_operator_at_some_rows_is_that_sum():
    pts, vol, dx = jittered_square()
    k = sphkit.kernel("wendland_c4", 2)
    n = len(pts)
    S = residual_damping(pts, vol, k, 2.5, 5, dx)
    rows = np.array([n - 1, 3, 40, 3, 0])
    # an operator on the rows with a column past the particles (a ghost's)
    rng = np.random.default_rng(4)
    L = sp.random_array((len(rows), n + 1), density=0.05, format="csr", rng=rng)
    summed = residual_damping(pts, vol, k, 2.5, 5, dx, rows=rows, added_to=L, scale=-0.7)
    S_rows = sp.hstack([S[rows], sp.csr_array((len(rows), 1))])
    assert summed.shape == L.shape
    # the same entries, rounded in the same order (the scaled Gram entry plus the operator's)
    assert np.array_equal(summed.toarray(), (L + (-0.7) * S_rows).toarray())
    assert np.array_equal(residual_damping(pts, vol, k, 2.5, 5, dx, rows=rows).toarray(), S[rows].toarray())
    with pytest.raises(ValueError, match="added_to"):
        residual_damping(pts, vol, k, 2.5, 5, dx, rows=rows, added_to=L[:2])


def test_strength_follows_the_symbol_rule():
    k = sphkit.kernel("wendland_c4", 1)
    floor = SAFETY * GAMMA_FLOOR
    assert damping_strength(k, 3, 2.0) == pytest.approx(floor)  # a stable symbol: the floor
    # bump's symbol is far above 0: gamma grows past the floor
    assert damping_strength(sphkit.kernel("bump", 2), 3, 1.3) > floor


@pytest.mark.parametrize(("degree", "h", "jitter"), [(5, 3.0, 0.0), (5, 3.0, 0.3), (7, 5.0, 0.3), (3, 3.5, 0.0)])
def test_damping_moves_every_eigenvalue_left_in_1d(degree, h, jitter):
    heat = Problem(
        1, [(0, 1)], rhs=0.0, boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)}
    )
    layout = {"layout": "jittered", "jitter": jitter, "seed": 1} if jitter else {}
    spectra = {}
    for damping in ("none", "residual"):
        semi, _ = discretise(heat, Method(n=100, hdx=h, degree=degree, damping=damping, **layout))
        spectra[damping] = sphkit.spectrum(semi.S, constraints=semi.boundary)
    assert spectra["none"].rightmost.real > 0  # the growing modes
    assert len(spectra["residual"].growing) == 0
    assert spectra["residual"].rightmost.real == pytest.approx(-(np.pi**2), rel=1e-2)


def test_auto_damps_steady_solves_only_where_the_symbol_is_positive():
    def u(p):
        return np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) + p[:, 0] * p[:, 1]

    sides = {s: Condition("dirichlet", u) for s in ("left", "right", "bottom", "top")}
    prob = Problem(
        2, [(0, 1), (0, 1)], rhs=lambda p: -5 * np.sin(2 * p[:, 0]) * np.cos(p[:, 1]), boundary=sides, exact=u
    )
    spline = {m: solve_bvp(prob, Method(n=21, kernel="cubic_bspline", hdx=3.0, damping=m)) for m in ("none", "auto")}
    assert spline["auto"].built[0].details["damping"] == "residual"
    assert any("amplifies a mode" in w for w in spline["none"].warnings)
    assert spline["auto"].errors["max"] < 0.5 * spline["none"].errors["max"]
    wendland = solve_bvp(prob, Method(n=21, kernel="wendland_c4", hdx=2.0))
    assert wendland.built[0].details["damping"] == "none" and not wendland.warnings
    forced = solve_bvp(prob, Method(n=21, kernel="wendland_c4", hdx=2.0, damping="residual"))
    assert forced.errors["max"] < 2 * wendland.errors["max"]  # the order is kept: no worse than 2x
    with pytest.raises(ValueError, match="damping 'residual' is for form 'corrected'"):
        Method(form="brookshaw", damping="residual")
    with pytest.raises(ValueError, match="damping must be one of"):
        Method(damping="hyper")


def test_auto_leaves_a_1d_dirichlet_lattice_undamped_and_damps_where_the_study_found_it_helps():
    """docs/damping_study.md: on a 1D lattice with Dirichlet rows the damped and undamped errors
    agree (the solve then runs undamped, in half the time); a Neumann end, jittered particles or
    ghosts gain from it. Wendland C4 at degree 7, h = 5 dx: its lattice symbol is positive."""
    from sphkit.studies.paper.problems import exp_problem, mixed_problem

    assert not sphkit.stencil_symbol("wendland_c4", degree=7, hdx=5.0, dim=1).stable

    def damping(problem, **kw):
        method = Method(n=60, kernel="wendland_c4", hdx=5.0, degree=7, **kw)
        return solve_bvp(problem, method, estimate=False).built[0].details["damping"]

    assert damping(exp_problem()) == "none"
    assert damping(mixed_problem()) == "residual"
    assert damping(exp_problem(), layout="jittered") == "residual"
    assert damping(exp_problem(), boundary="ghost") == "residual"
    undamped = solve_bvp(exp_problem(), Method(n=60, kernel="wendland_c4", hdx=5.0, degree=7), estimate=False)
    damped = solve_bvp(exp_problem(), Method(n=60, kernel="wendland_c4", hdx=5.0, degree=7, damping="residual"))
    assert 0.5 < damped.errors["max"] / undamped.errors["max"] < 2


def test_damping_too_large_for_the_process_is_a_memory_error():
    """Under ulimit -v 2 GB a 2D set whose damping needs more is refused with MemoryError (its
    product used to run in scipy and fill the machine; it runs in Rust now, allocations
    fallible), and one that fits is the product scipy computes."""
    import subprocess
    import sys

    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, resource.RLIM_INFINITY))\n"
        "import numpy as np, scipy.sparse as sp, sphkit\n"
        "from sphkit.damping import residual_damping, residual_matrix\n"
        "for n in (40, 400):\n"
        "    g = np.linspace(0, 1, n)\n"
        "    pts = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)\n"
        "    try:\n"
        "        S = residual_damping(pts, g[1] ** 2, sphkit.kernel('wendland_c4', 2), 3.75, 7, g[1], gamma=1.0)\n"
        "    except MemoryError as e:\n"
        "        print('MemoryError', e)\n"
        "        continue\n"
        "    R = residual_matrix(pts, g[1] ** 2, 7, g[1])\n"
        "    print(abs(S + R.T @ R / g[1] ** 2).max() < 1e-9 * abs(S).max())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "True" and lines[1].startswith("MemoryError") and "memory" in lines[1], out.stdout


def test_weighted_gram_refuses_base_ncols_without_a_base():
    from sphkit import _native

    identity = (np.arange(4, dtype=np.int64), np.arange(3, dtype=np.int64), np.ones(3))
    with pytest.raises(ValueError, match="base_ncols"):
        _native.weighted_gram(3, *identity, np.ones(3), base_ncols=3)
