"""Operators: Rust assembly against numpy references, exactness, and observed convergence orders."""

import math
from functools import cache

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given
from hypothesis import strategies as st
from interrupting import interrupt_after_ready
from scipy.spatial import cKDTree

import sphkit
from sphkit.bvp import Condition, Method, Problem, solve_bvp
from sphkit.errors import InsufficientNeighboursError
from sphkit.operators import Assembly, Coefficients, equation_operator, widen_until_fit

E_PI = math.exp(math.pi)


@cache
def kern(name, dim):
    return sphkit.kernel(name, dim)


def scattered(dim, n_side, jitter, seed):
    """A jittered lattice on the unit box, corners and walls included."""
    s = np.linspace(0, 1, n_side)
    pts = np.stack([g.ravel() for g in np.meshgrid(*[s] * dim, indexing="ij")], axis=1)
    rng = np.random.default_rng(seed)
    return np.clip(pts + jitter / (n_side - 1) * rng.uniform(-0.5, 0.5, pts.shape), 0, 1)


# ---------------------------------------------------------------- numpy reference assembly


def reference_pairs(points, k, h):
    tree = cKDTree(points)
    pairs = tree.query_pairs(k.support * h * (1 + 1e-12), output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(len(points))])
    j = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(len(points))])
    return i, j


def reference_pairwise(form, points, vol, k, h, eta=0.1):
    i, j = reference_pairs(points, k, h)
    d = points[i] - points[j]
    r = np.linalg.norm(d, axis=1)
    n, dim = points.shape
    safe = np.where(r > 0, r, 1.0)
    if form == "interpolation":
        vals = [vol[j] * k.w(r, h)]
    elif form == "gradient":
        vals = [np.where(r > 0, vol[j] * k.dw(r, h) * d[:, a] / safe, 0.0) for a in range(dim)]
    elif form == "direct":
        lap = np.where(r > 0, k.d2w(r, h) + (dim - 1) * k.dw(r, h) / safe, dim * k.d2w(r, h))
        vals = [vol[j] * lap]
    elif form == "brookshaw":
        off = np.where(i != j, -2 * vol[j] * r * k.dw(r, h) / (r**2 + (eta * h) ** 2), 0.0)
        M = sp.csr_array((off, (i, j)), shape=(n, n))
        return [M - sp.diags_array(M.sum(axis=1))]
    return [sp.csr_array((v, (i, j)), shape=(n, n)) for v in vals]


def reference_reproducing(points, vol, k, h, degree, second, first=(0, 0, 0), value=0.0):
    """GMLS weights by numpy least squares: w = V W P c with (P^T V W P) c = L[P](0)."""
    n, dim = points.shape
    H = k.support * h
    exps = [e for e in np.ndindex(*([degree + 1] * dim)) if sum(e) <= degree]
    tree = cKDTree(points)
    M = np.zeros((n, n))
    for i in range(n):
        nb = np.array(sorted(tree.query_ball_point(points[i], H * (1 + 1e-12))))
        y = (points[nb] - points[i]) / H
        wts = vol[nb] * k.w(np.linalg.norm(points[nb] - points[i], axis=1), h)
        P = np.array([[np.prod(yy ** np.array(e)) for e in exps] for yy in y])
        b = np.zeros(len(exps))
        for m, e in enumerate(exps):
            if sum(e) == 0:
                b[m] = value
            elif sum(e) == 1:
                b[m] = first[int(np.argmax(e))] / H
            elif sum(e) == 2 and max(e) == 2:
                b[m] = 2 * second[int(np.argmax(e))] / H**2
        c = np.linalg.solve(P.T @ (wts[:, None] * P), b)
        M[i, nb] = wts * (P @ c)
    return M


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("form", ["interpolation", "gradient", "direct", "brookshaw"])
def test_pairwise_forms_match_numpy_reference(form, dim):
    pts = scattered(dim, {1: 30, 2: 9, 3: 5}[dim], 0.3, seed=dim)
    vol = np.random.default_rng(0).uniform(0.5, 1.5, len(pts)) / len(pts)
    k, h = kern("cubic_bspline", dim), 1.7 / ({1: 30, 2: 9, 3: 5}[dim] - 1)
    if form == "interpolation":
        got = [sphkit.interpolation(pts, vol, k, h)]
    elif form == "gradient":
        got = sphkit.gradient(pts, vol, k, h)
    else:
        got = [sphkit.laplacian(pts, vol, k, h, form=form)]
    want = reference_pairwise(form, pts, vol, k, h)
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=False):
        np.testing.assert_allclose(g.toarray(), w.toarray(), rtol=1e-12, atol=1e-12 * abs(w).max())


@pytest.mark.parametrize("dim,degree", [(1, 3), (1, 5), (2, 3), (2, 4), (3, 2)])
def test_reproducing_matches_numpy_reference(dim, degree):
    side = {1: 25, 2: 8, 3: 5}[dim]
    pts = scattered(dim, side, 0.3, seed=7)
    vol = np.full(len(pts), 1.0 / len(pts))
    k, h = kern("wendland_c4", dim), (degree + 1) * 0.75 / (side - 1)
    got = sphkit.laplacian(pts, vol, k, h, form="corrected", degree=degree).toarray()
    want = reference_reproducing(pts, vol, k, h, degree, second=(1, 1, 1))
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-8 * np.abs(want).max())


def test_shepard_rows_sum_to_one_and_bonet_lok_is_exact_for_linear_fields():
    pts = scattered(2, 10, 0.4, seed=3)
    vol = np.full(len(pts), 1 / 81)
    k, h = kern("quintic_spline", 2), 1.2 / 9
    S = sphkit.interpolation(pts, vol, k, h, shepard=True)
    np.testing.assert_allclose(S.sum(axis=1), 1.0, rtol=1e-13)
    f = 3 * pts[:, 0] - 2 * pts[:, 1] + 0.5
    gx, gy = sphkit.gradient(pts, vol, k, h, form="corrected")
    np.testing.assert_allclose(gx @ f, 3.0, atol=1e-11)
    np.testing.assert_allclose(gy @ f, -2.0, atol=1e-11)


# ---------------------------------------------------------------- exactness


def random_poly(coeffs, dim, degree):
    exps = [e for e in np.ndindex(*([degree + 1] * dim)) if sum(e) <= degree]
    cs = np.asarray(coeffs[: len(exps)])

    def f(x):
        return sum(c * np.prod(x ** np.array(e), axis=1) for c, e in zip(cs, exps, strict=False))

    def lap(x):
        out = np.zeros(len(x))
        for c, e in zip(cs, exps, strict=False):
            for a in range(dim):
                if e[a] >= 2:
                    e2 = list(e)
                    e2[a] -= 2
                    out += c * e[a] * (e[a] - 1) * np.prod(x ** np.array(e2), axis=1)
        return out

    return f, lap


@pytest.mark.parametrize("dim", [1, 2, 3])
@given(coeffs=st.lists(st.floats(-10, 10), min_size=20, max_size=20), seed=st.integers(0, 2**31))
def test_corrected_is_exact_for_cubics_on_any_layout(dim, coeffs, seed):
    side = {1: 40, 2: 12, 3: 7}[dim]
    pts = scattered(dim, side, 0.8, seed)  # 80% jitter; corners and walls one-sided
    vol = np.full(len(pts), 1.0 / len(pts))
    L = sphkit.laplacian(pts, vol, kern("wendland_c2", dim), 2.0 / (side - 1), form="corrected", degree=3)
    f, lap = random_poly(coeffs, dim, 3)
    scale = 1 + np.abs(coeffs).max() * 20 * (side - 1) ** 2
    np.testing.assert_allclose(L @ f(pts), lap(pts), atol=1e-9 * scale)


def test_too_few_neighbours_is_a_clear_error():
    x = np.linspace(0, 1, 50)
    with pytest.raises(sphkit.InsufficientNeighboursError, match="particle 0.*degree 7.*increase h"):
        sphkit.laplacian(x, np.full(50, 0.02), kern("wendland_c4", 1), 0.02, form="corrected", degree=7)
    assert issubclass(sphkit.InsufficientNeighboursError, ValueError)


# ---------------------------------------------------------------- convergence on problems that are not eigenfunctions


def exp_problem(left="dirichlet", right="dirichlet", shift=0.0):
    """f'' = exp(x) on (0, pi); f = exp(x) - 1 - (e^pi - 1) x / pi + shift(1 - x/pi)... (non-zero ends)."""

    def exact(p):
        x = p[:, 0]
        return np.exp(x) - 1 - (E_PI - 1) * x / np.pi + shift * (1 + x)

    def conds():
        out = {}
        for side, kind, at in (("left", left, 0.0), ("right", right, np.pi)):
            if kind == "dirichlet":
                out[side] = Condition("dirichlet", float(exact(np.array([[at]]))[0]))
            else:  # outward normal derivative
                slope = math.exp(at) - (E_PI - 1) / math.pi + shift
                out[side] = Condition("neumann", slope if side == "right" else -slope)
        return out

    return Problem(1, [(0.0, math.pi)], rhs=lambda p: np.exp(p[:, 0]), boundary=conds(), exact=exact)


def observed_order(problem, method_kw, ns):
    errs = [solve_bvp(problem, Method(n=n, **method_kw)).errors["max"] for n in ns]
    return [math.log(errs[i] / errs[i + 1]) / math.log(ns[i + 1] / ns[i]) for i in range(len(ns) - 1)], errs


def test_widen_until_fit_widens_only_the_rows_asked_and_gives_up_clearly():
    # a fit that holds once every row's h reaches its need; rows 1 and 3 need 4 and 2
    need = np.array([1.0, 4.0, 1.0, 2.0])

    def fit(h):
        short = np.flatnonzero(h < need)
        if len(short):
            raise InsufficientNeighboursError("too few", int(short[0]))
        return h

    def only_the_named(exc, h):
        return np.arange(len(h)) == exc.particle

    h = widen_until_fit(fit, np.ones(4), only_the_named, widen=2.0, widenings=5)
    np.testing.assert_array_equal(h, [1.0, 4.0, 1.0, 2.0])
    assert widen_until_fit(fit, np.ones(4), only_the_named, widen=2.0, widenings=3) is None
    assert widen_until_fit(fit, np.ones(4), lambda exc, h: np.zeros(4, bool), widen=2.0, widenings=5) is None

    def unrelated(h):
        raise InsufficientNeighboursError("not about one particle")

    with pytest.raises(InsufficientNeighboursError, match="not about one particle"):
        widen_until_fit(unrelated, np.ones(4), only_the_named, widen=2.0, widenings=5)


@pytest.mark.parametrize("problem", [exp_problem(), exp_problem(shift=0.7), exp_problem(right="neumann", shift=0.3)])
@pytest.mark.parametrize("layout", ["lattice", "jittered"])
def test_corrected_degree3_is_second_order(problem, layout):
    orders, errs = observed_order(
        problem, dict(kernel="wendland_c4", hdx=2.0, degree=3, layout=layout, jitter=0.1), [100, 200, 400]
    )
    assert min(orders) >= 1.9, (orders, errs)


@pytest.mark.parametrize("degree,expected", [(5, 4.0), (7, 6.0)])
def test_higher_degrees_give_higher_orders(degree, expected):
    ns = [40, 60, 90] if degree == 5 else [60, 90, 135]  # past the pre-asymptotic range, short of round-off
    orders, errs = observed_order(exp_problem(), dict(kernel="wendland_c4", hdx=degree - 2, degree=degree), ns)
    assert abs(orders[-1] - expected) < 0.6, (orders, errs)


def test_degree7_reaches_1e10_at_n250():
    r = solve_bvp(exp_problem(), Method(n=250, kernel="wendland_c4", hdx=5.0, degree=7))
    assert r.errors["max"] <= 1e-10, r.errors  # the goal


def test_ghosts_are_second_order_and_rows_beat_them():
    prob = exp_problem()
    kw = dict(kernel="wendland_c4", hdx=1.5, degree=3)
    orders, errs = observed_order(prob, {**kw, "boundary": "ghost"}, [100, 200, 400])
    assert min(orders) >= 1.8, (orders, errs)
    rows = solve_bvp(prob, Method(n=400, **{**kw, "degree": 5, "hdx": 3.0})).errors["max"]
    assert rows < errs[-1] / 100


def test_poisson_on_the_unit_square_is_second_order():
    def exact(p):
        return np.exp(p[:, 0]) * np.sin(2 * p[:, 1]) + p[:, 0] ** 2

    def rhs(p):
        return -3 * np.exp(p[:, 0]) * np.sin(2 * p[:, 1]) + 2

    bc = {s: Condition("dirichlet", exact) for s in ("left", "right", "bottom", "top")}
    bc["top"] = Condition("neumann", lambda p: 2 * np.exp(p[:, 0]) * np.cos(2 * p[:, 1]))
    prob = Problem(2, [(0.0, 1.0), (0.0, 1.0)], rhs=rhs, boundary=bc, exact=exact)
    orders, errs = observed_order(prob, dict(kernel="wendland_c4", hdx=2.0, degree=3), [16, 32, 64])
    assert min(orders) >= 1.8, (orders, errs)


def test_linear_operator_is_exact_for_cubics_and_builds_only_its_terms():
    x = scattered(1, 60, 0.5, seed=11)
    vol = np.full(len(x), 1 / 59)
    k, h = kern("quintic_spline", 1), 1.5 / 59
    L = sphkit.linear_operator(x, vol, k, h, a=2.0, b=-3.0, c=0.5, form="corrected", degree=3)
    u = 1 + x[:, 0] - 2 * x[:, 0] ** 2 + x[:, 0] ** 3
    du = 1 - 4 * x[:, 0] + 3 * x[:, 0] ** 2
    d2u = -4 + 6 * x[:, 0]
    np.testing.assert_allclose(L @ u, 2 * d2u - 3 * du + 0.5 * u, atol=1e-8 * 59**2)
    # pairwise forms: the sum of the assembled terms, and nothing else
    direct = sphkit.linear_operator(x, vol, k, h, a=2.0, b=-3.0, c=0.5, form="direct")
    parts = 2 * sphkit.laplacian(x, vol, k, h, form="direct") - 3 * sphkit.gradient(x, vol, k, h)[0]
    np.testing.assert_allclose(direct.toarray(), (parts + 0.5 * sp.eye_array(len(x))).toarray(), atol=1e-9)
    only_lap = sphkit.linear_operator(x, vol, k, h, a=1.0, form="brookshaw")
    np.testing.assert_allclose(only_lap.toarray(), sphkit.laplacian(x, vol, k, h, form="brookshaw").toarray())


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("form", ["corrected", "brookshaw"])
def test_a_periodic_operator_equals_the_operator_on_the_tiled_points(dim, form):
    """On a periodic box the operator at a particle is the open-space one on the particles and
    their images in the neighbouring boxes, each image's column folded onto its particle."""
    rng = np.random.default_rng(dim)
    n = {1: 40, 2: 16, 3: 8}[dim]
    box = np.array([1.0, 1.3, 0.9][:dim])
    dx = box / n
    lattice = np.stack(np.meshgrid(*[np.arange(n) for _ in range(dim)], indexing="ij"), -1).reshape(-1, dim)
    points = (lattice + 0.5 + rng.uniform(-0.2, 0.2, lattice.shape)) * dx
    volumes = np.full(len(points), np.prod(dx))
    kernel = sphkit.kernel("wendland_c4", dim)
    h = {1: 1.6, 2: 1.6, 3: 1.3}[dim] * dx.max()  # the reach stays within half the box
    periodic = sphkit.laplacian(points, volumes, kernel, h, form=form, periodic=list(box)).toarray()
    shifts = np.stack(np.meshgrid(*[[0, -1, 1]] * dim, indexing="ij"), -1).reshape(-1, dim) * box
    tiled = np.vstack([points + s for s in shifts])  # the box itself first: the diagonal forms need it
    asm = Assembly(points, None, kernel, h, sources=tiled, source_volumes=np.tile(volumes, len(shifts)))
    rows = equation_operator(asm, Coefficients.of(1.0, 0.0, 0.0, dim), form, 3, 0.1)[0].toarray()
    folded = rows.reshape(len(points), len(shifts), len(points)).sum(axis=1)
    np.testing.assert_allclose(periodic, folded, rtol=0, atol=1e-9 * np.abs(folded).max())
    # a periodic field's Laplacian has no error at the box's faces (an open operator's is O(1) there)
    x = points[:, 0]
    f = np.sin(2 * np.pi * x / box[0])
    lap = -((2 * np.pi / box[0]) ** 2) * f
    if form == "corrected":
        assert np.max(np.abs(periodic @ f - lap)) < 0.2 * np.max(np.abs(lap))


def test_periodic_operators_check_their_box_and_neighbours():
    kernel = sphkit.kernel("wendland_c4", 1)
    x = np.linspace(0, 1, 20, endpoint=False)
    with pytest.raises(ValueError, match="half the box"):
        sphkit.laplacian(x, 0.05, kernel, 0.3, periodic=1.0)
    nb = sphkit.neighbours(x, 0.2)
    with pytest.raises(ValueError, match="neighbours were found with periodic=None"):
        sphkit.laplacian(x, 0.05, kernel, 0.1, periodic=1.0, neighbours=nb)
    nb = sphkit.neighbours(x, 0.2, periodic=1.0)
    assert sphkit.laplacian(x, 0.05, kernel, 0.1, periodic=1.0, neighbours=nb).shape == (20, 20)


def test_particles_on_a_line_in_3d_are_told_their_dimension_not_to_raise_h():
    x = np.zeros((20, 3))
    x[:, 0] = np.linspace(0, 1, 20)
    with pytest.raises(sphkit.InsufficientNeighboursError, match="on one line .* as 1D coordinates"):
        sphkit.laplacian(x, 0.05, sphkit.kernel("wendland_c4", 3), 0.2, degree=3)
    flat = np.random.default_rng(0).random((40, 3))
    flat[:, 2] = 0.5
    with pytest.raises(sphkit.InsufficientNeighboursError, match="in one plane"):
        sphkit.laplacian(flat, 0.05, sphkit.kernel("wendland_c4", 3), 0.5, degree=2)
    # and a genuinely sparse 3D set still gets the usual advice
    with pytest.raises(sphkit.InsufficientNeighboursError, match="increase h"):
        sphkit.laplacian(np.random.default_rng(1).random((30, 3)), 0.05, sphkit.kernel("wendland_c4", 3), 0.05)


# ---------------------------------------------------------------- Ctrl-C


LONG_ASSEMBLY = """
    import numpy as np, signal, sphkit
    signal.signal(signal.SIGINT, signal.default_int_handler)  # background jobs start with it ignored
    n, hf = {n}, {hf}
    g = np.linspace(0, 1, n)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    x += np.random.default_rng(0).uniform(-0.1, 0.1, x.shape) / (n - 1)
    v, k, h = np.full(len(x), (n - 1) ** -3.0), sphkit.kernel("wendland_c4", 3), hf / (n - 1)
    nb = sphkit.neighbours(x, k.support * h) if {given} else None
    print("ready", flush=True)
    try:
        {call}
        print("finished", flush=True)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        small = sphkit.laplacian(x[:500], v[:500], k, 0.2, degree=3)
        print(bool(np.isfinite(small.data).all()), flush=True)
    """


@pytest.mark.parametrize(
    "n, hf, given, call",
    [
        # a degree-5 corrected Laplacian of 125k particles with ~300 neighbours: ~4.5 s on two cores
        (50, 2.2, True, "sphkit.laplacian(x, v, k, h, degree=5, neighbours=nb)"),
        # the Bonet-Lok gradient of 125k particles with ~320 neighbours: ~3 s
        (50, 2.2, True, "sphkit.gradient(x, v, k, h, form='corrected', neighbours=nb)"),
        # the assembly's own neighbour search, then the assembly
        (50, 2.2, False, "sphkit.laplacian(x, v, k, h, degree=5)"),
    ],
    ids=["reproducing", "corrected_gradient", "with_search"],
)
def test_ctrl_c_stops_a_long_assembly(n, hf, given, call):
    """SIGINT ends a long 3D assembly within the 50 ms the watcher takes (plus a row block),
    with KeyboardInterrupt, and the process stays usable."""
    out, elapsed = interrupt_after_ready(LONG_ASSEMBLY.format(n=n, hf=hf, given=given, call=call))
    print(f"stopped {elapsed:.3f} s after SIGINT")
    assert out == ["interrupted", "True"]
    assert elapsed < 2.0, f"took {elapsed:.2f} s to stop"
