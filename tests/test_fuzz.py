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
