"""Hostile arrays and parameters for the public functions: a finite result, or a sphkit error,
ValueError, TypeError or MemoryError, never anything else and never a non-finite result."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import sphkit
from sphkit import geometry

ALLOWED = (ValueError, TypeError, MemoryError, sphkit.SphkitError)
FUZZ = settings(
    max_examples=int(__import__("os").environ.get("SPHKIT_FUZZ", "60")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)

#: numbers a caller might pass by mistake or malice
hostile_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-310, 1e-300, 1e-150, 1e150, 1e300, 1.7e308, -1.0]),
)
hostile_param = st.one_of(hostile_float, st.integers(-3, 3), st.none(), st.text(max_size=3), st.booleans())


def points(dim_max=3, n_max=40):
    return st.integers(1, dim_max).flatmap(
        lambda d: hnp.arrays(
            np.float64,
            st.tuples(st.integers(0, n_max), st.just(d)) if d > 1 else st.tuples(st.integers(0, n_max)),
            elements=st.one_of(st.floats(-1e3, 1e3), hostile_float),
        )
    )


def finite(value) -> bool:
    """Whether every number in a result (arrays, sparse matrices, lists of them) is finite."""
    if sp.issparse(value):
        return bool(np.all(np.isfinite(value.data)))
    if isinstance(value, list | tuple):
        return all(finite(v) for v in value)
    if isinstance(value, np.ndarray):
        return bool(np.all(np.isfinite(value))) if value.dtype.kind in "fc" else True
    return True


def call(fn, *args, **kwargs):
    """`fn(...)`: a finite result, or one of the allowed errors (returned as None)."""
    try:
        out = fn(*args, **kwargs)
    except ALLOWED:
        return None
    assert finite(out), f"{fn.__name__} returned non-finite values"
    return out


@FUZZ
@given(
    name=st.sampled_from(sorted(sphkit.KERNELS)),
    dim=st.sampled_from([1, 2, 3, 0, 4, -1]),
    r=hnp.arrays(np.float64, st.integers(0, 30), elements=st.one_of(st.floats(0, 10), hostile_float)),
    h=hostile_param,
)
def test_kernels(name, dim, r, h):
    k = call(sphkit.kernel, name, dim)
    if k is None:
        return
    for fn in (k.w, k.dw, k.d2w, k.d3w):
        call(fn, r, h)


@FUZZ
@given(pts=points(), radius=hostile_param, periodic=st.one_of(st.none(), hostile_float))
def test_neighbours(pts, radius, periodic):
    nb = call(sphkit.neighbours, pts, radius, periodic=periodic)
    if nb is not None:
        assert finite(nb.distances) and np.all(np.diff(nb.indptr) >= 0)


@FUZZ
@given(
    pts=points(n_max=30),
    h=hostile_param,
    volume=hostile_param,
    form=st.sampled_from([*sphkit.LAPLACIAN_FORMS, "other"]),
    degree=st.sampled_from([1, 2, 3, 5, 13, 2.5]),
    kernel=st.sampled_from(["wendland_c4", "cubic_bspline", "gaussian", "w_eps"]),
)
def test_operators(pts, h, volume, form, degree, kernel):
    dim = 1 if pts.ndim == 1 else pts.shape[1]
    k = sphkit.kernel(kernel, dim)
    call(sphkit.laplacian, pts, volume, k, h, form=form, degree=degree)
    call(sphkit.interpolation, pts, volume, k, h)
    call(sphkit.gradient, pts, volume, k, h)
    call(sphkit.linear_operator, pts, volume, k, h, a=volume, b=h, c=1.0, form=form, degree=degree)


@FUZZ
@given(
    a=hnp.arrays(
        np.float64,
        st.tuples(st.integers(0, 8), st.integers(0, 8)),
        elements=st.one_of(st.floats(-10, 10), hostile_float),
    ),
    b=hnp.arrays(np.float64, st.integers(0, 8), elements=st.one_of(st.floats(-10, 10), hostile_float)),
    solver=st.sampled_from(["auto", "dense_lu", "sparse_lu", "band_lu", "gmres", "cg"]),
)
def test_solves_and_spectra(a, b, solver):
    call(sphkit.solve, a, b, solver=solver)
    call(sphkit.solve, sp.csr_array(a) if a.ndim == 2 else a, b, solver=solver)
    call(sphkit.spectrum, a)
    if a.ndim == 2 and a.shape[0]:
        call(sphkit.spectrum, a, constraints=[0])


@FUZZ
@given(
    kernel=st.sampled_from(["wendland_c4", "cubic_bspline", "bump"]),
    degree=st.sampled_from([1, 2, 3, 5, 7, 0, 13]),
    h=hostile_param,
    dim=st.sampled_from([1, 2, 3, 0]),
)
def test_symbols(kernel, degree, h, dim):
    call(sphkit.stencil_symbol, kernel, degree, h, dim)


@pytest.mark.parametrize("t_end", [float("nan"), float("inf"), -1.0, 0.0, 1e-300])
def test_evolve_refuses_hostile_times(t_end):
    from sphkit.bvp import Condition, Method, Problem

    prob = Problem(
        1, [(0, 1)], rhs=0.0, boundary={s: Condition("dirichlet", 0.0) for s in ("left", "right")}, initial=1.0
    )
    out = call(sphkit.evolve, prob, Method(n=11, hdx=2.0), t_end)
    assert out is None or np.all(np.isfinite(out.u))


def mostly(ordinary, one_in: int = 8):
    """`ordinary` numbers, and one in `one_in` a hostile one."""
    return st.integers(1, one_in).flatmap(lambda k: hostile_float if k == 1 else ordinary)


#: coordinates and lengths of shapes
coordinate = mostly(st.floats(-10, 10))
length = mostly(st.floats(1e-3, 10))


@st.composite
def shapes(draw):
    """A recipe (a function building a domain) of a primitive or a combination of two or three."""

    def primitive(k):
        kind = draw(st.sampled_from(["box", "disc", "annulus", "polygon"]))
        x, y, a, b = draw(coordinate), draw(coordinate), draw(length), draw(length)
        if kind == "box":
            build = lambda: geometry.Box([x, y], [x + a, y + b])  # noqa: E731
        elif kind == "disc":
            build = lambda: geometry.Disc([x, y], a)  # noqa: E731
        elif kind == "annulus":
            build = lambda: geometry.Annulus([x, y], a, a + b)  # noqa: E731
        else:
            n = draw(st.integers(3, 6))
            scale = draw(length)
            turn = np.sort(draw(hnp.arrays(np.float64, n, elements=st.floats(0, 2 * np.pi), unique=True)))
            build = lambda: geometry.Polygon(np.stack([x + scale * np.cos(turn), y + scale * np.sin(turn)], 1))  # noqa: E731
        return lambda: build().rename(**{p: f"{p}{k}" for p in build().parts})

    parts = [primitive(k) for k in range(draw(st.integers(1, 3)))]
    ops = [draw(st.sampled_from(["|", "&", "-"])) for _ in parts[1:]]

    def domain():
        out = parts[0]()
        for op, nxt in zip(ops, parts[1:], strict=True):
            out = {"|": out.__or__, "&": out.__and__, "-": out.__sub__}[op](nxt())
        return out

    return domain


@settings(max_examples=int(__import__("os").environ.get("SPHKIT_FUZZ", "60")), deadline=None)
@given(
    recipe=shapes(),
    fraction=st.one_of(
        st.floats(0.03, 1.0), st.sampled_from([np.nan, np.inf, -1.0, 0.0, -0.0, 5e-324, 1e-300, 1e-150, 1e300])
    ),
)
def test_geometry_constructors(recipe, fraction):
    """A shape from hostile numbers, and particles on it at a fraction of its extent: a domain
    and finite particles with positive volumes, or an allowed error."""
    domain = call(recipe)
    if domain is None:
        return
    try:
        lo, hi = domain.bounds()
    except ALLOWED:
        return
    ps = call(geometry.generate_particles, domain, fraction * float(np.max(hi - lo)))
    if ps is not None:
        assert np.all(np.isfinite(ps.points)) and np.all(ps.volumes > 0)


@FUZZ
@given(
    kind=st.sampled_from(["box", "ball", "shell", "sdf"]),
    center=st.tuples(coordinate, coordinate, coordinate),
    a=length,
    b=length,
    other=st.sampled_from(["", "|", "&", "-"]),
)
def test_geometry_constructors_3d(kind, center, a, b, other):
    """A 3D shape (alone or combined with a unit ball) from hostile numbers: its bounds and a
    finite signed distance at its centre and corners, or an allowed error."""

    def build():
        if kind == "box":
            shape = geometry.Box(center, np.add(center, [a, b, a]))
        elif kind == "ball":
            shape = geometry.Ball(center, a)
        elif kind == "shell":
            shape = geometry.Shell(center, a, a + b)
        else:
            c = np.asarray(center)
            shape = geometry.Implicit(
                lambda p: np.linalg.norm(p - c, axis=1) - a, np.stack([c - 2 * a, c + 2 * a], axis=1)
            )
        if not other:
            return shape
        ball = geometry.Ball([0, 0, 0], 1).rename(outer="unit")
        return {"|": shape.__or__, "&": shape.__and__, "-": shape.__sub__}[other](ball)

    domain = call(build)
    if domain is None:
        return
    lo, hi = domain.bounds()
    probes = np.vstack([0.5 * lo + 0.5 * hi, lo, hi])
    call(domain.distance, probes)
