"""Column orderings of the sparse LU (``ordering=``) and ``sphkit.nested_dissection``."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import sphkit
from sphkit.particles import make_particles


def dominant(n: int, density: float, seed: int) -> sp.csr_array:
    """A random strictly diagonally dominant sparse matrix (well conditioned)."""
    rng = np.random.default_rng(seed)
    off = sp.csr_array(
        sp.random_array((n, n), density=density, rng=rng, data_sampler=lambda size: rng.uniform(-1, 1, size))
    )
    off.setdiag(0)
    off.eliminate_zeros()
    rows = np.asarray(abs(off).sum(axis=1)).ravel()
    return sp.csr_array(off + sp.diags_array(rows + rng.uniform(0.5, 2.0, n)))


def grid_operator(m: int, seed: int = 0) -> tuple[sp.csr_array, np.ndarray]:
    """A non-symmetric operator on an m x m grid coupling every pair within 1.5 spacings."""
    pts = np.stack(np.meshgrid(np.arange(m), np.arange(m), indexing="ij"), axis=-1).reshape(-1, 2).astype(float)
    nb = sphkit.neighbours(pts, 1.5)
    rng = np.random.default_rng(seed)
    A = sp.csr_array((rng.uniform(-1, 1, nb.indices.size), nb.indices, nb.indptr), shape=(m * m, m * m))
    A.setdiag(0)
    return sp.csr_array(A + sp.diags_array(np.asarray(abs(A).sum(axis=1)).ravel() + 1.0)), pts


def is_permutation(p, n) -> bool:
    return p.dtype == np.int64 and p.shape == (n,) and np.array_equal(np.sort(p), np.arange(n))


@given(
    n=st.integers(65, 200),
    density=st.floats(0.0, 0.05),
    seed=st.integers(0, 2**32 - 1),
    ordering=st.sampled_from(["auto", "colamd", "natural", "random"]),
    kernel=st.sampled_from(["auto", "simplicial", "supernodal"]),
)
def test_every_ordering_matches_spsolve(n, density, seed, ordering, kernel):
    A = dominant(n, density, seed)
    b = np.random.default_rng(seed).normal(size=n)
    order = np.random.default_rng(seed + 1).permutation(n) if ordering == "random" else ordering
    f = sphkit.factorise(A, solver="sparse_lu", lu_kernel=kernel, ordering=order)
    expected = spla.spsolve(sp.csc_array(A), b)
    np.testing.assert_allclose(f.solve(b), expected, rtol=1e-10, atol=1e-12)
    assert f.ordering == ("given permutation" if ordering == "random" else ordering.replace("auto", f.ordering))
    sol = sphkit.solve(A, b, solver="sparse_lu", ordering=order)
    np.testing.assert_allclose(sol.u, expected, rtol=1e-10, atol=1e-12)
    assert sol.backward_error < 1e-14
    assert sol.condition <= np.linalg.cond(A.toarray(), 1) * (1 + 1e-8)


@pytest.mark.parametrize("dtype", [np.int32, np.uint64, np.int8])
def test_any_integer_dtype_is_a_permutation(dtype):
    A = dominant(100, 0.05, 2)
    perm = np.random.default_rng(2).permutation(100).astype(dtype)
    b = np.ones(100)
    np.testing.assert_allclose(sphkit.solve(A, b, ordering=perm).u, spla.spsolve(sp.csc_array(A), b), rtol=1e-12)


def test_auto_is_natural_on_a_band_and_colamd_otherwise():
    band = sp.csr_array(sp.diags_array([np.ones(999), 4 * np.ones(1000), np.ones(999)], offsets=[-1, 0, 1]))
    assert sphkit.factorise(band).solver == "band_lu"  # auto: a band is a band LU's
    assert sphkit.factorise(band, solver="sparse_lu").ordering == "natural"
    assert sphkit.solve(band, np.ones(1000), solver="sparse_lu").ordering == "natural"
    assert sphkit.factorise(dominant(300, 0.02, 1)).ordering == "colamd"
    assert sphkit.solve(np.eye(3), np.ones(3)).ordering == ""  # dense LU: no column ordering


def test_the_ordering_reported_names_the_choice_it_came_from():
    A = dominant(200, 0.03, 5)
    b = np.ones(200)
    perm = np.random.default_rng(5).permutation(200)
    for order in (perm, lambda: perm):
        assert sphkit.solve(A, b, solver="sparse_lu", ordering=order).ordering == "given permutation"
    assert sphkit.factorise(A, solver="sparse_lu", ordering=perm).ordering == "given permutation"
    for name in ("amd", "colamd", "natural"):  # a name given is the name reported
        assert sphkit.solve(A, b, solver="sparse_lu", ordering=name).ordering == name
    assert sphkit.solve(A, b, solver="sparse_lu").ordering in sphkit.linalg.ORDERINGS  # auto's choice
    assert (
        "given permutation" in sphkit.Solution.__doc__ and "given permutation" in sphkit.Factorisation.ordering.__doc__
    )


def test_nested_dissection_ordering_on_a_grid_operator():
    A, pts = grid_operator(60)
    b = np.cos(np.arange(A.shape[0]))
    perm = sphkit.nested_dissection(pts, 1.5)
    assert is_permutation(perm, A.shape[0])
    f = sphkit.factorise(A, ordering=perm)
    assert f.ordering == "given permutation"
    expected = spla.spsolve(sp.csc_array(A), b)
    np.testing.assert_allclose(f.solve(b), expected, rtol=1e-10, atol=1e-12)
    # the condition estimate works on any ordering: same matrix, same estimate up to rounding
    assert f.condition() == pytest.approx(sphkit.factorise(A, ordering="colamd").condition(), rel=1e-6)


@pytest.mark.parametrize("kernel", ["simplicial", "supernodal"])
def test_refactorise_keeps_a_custom_ordering(kernel):
    A, pts = grid_operator(30, seed=3)
    f = sphkit.factorise(A, solver="sparse_lu", lu_kernel=kernel, ordering=sphkit.nested_dissection(pts, 1.5))
    A2 = A.copy()
    rng = np.random.default_rng(4)
    A2.data = A2.data * np.repeat(rng.uniform(0.5, 2.0, A.shape[0]), np.diff(A.indptr))  # new rows, same pattern
    f.refactorise(A2)
    b = np.ones(A.shape[0])
    np.testing.assert_allclose(f.solve(b), spla.spsolve(sp.csc_array(A2), b), rtol=1e-10)
    assert f.ordering == "given permutation"
    assert f.lu_kernel == kernel


@pytest.mark.parametrize(
    "ordering, match",
    [
        (np.arange(9), "one entry per column"),
        (np.arange(11), "one entry per column"),
        (np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 8]), "appears twice"),
        (np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 10]), r"0\.\.9"),
        (np.array([-1, 1, 2, 3, 4, 5, 6, 7, 8, 9]), r"0\.\.9"),
        (np.arange(10, dtype=float), "array of integers"),
        (np.arange(10).astype(bool), "array of integers"),
        (np.arange(10).reshape(2, 5), "1-D"),
        (None, "array of integers"),
        ("metis", "unknown ordering"),
    ],
)
@pytest.mark.parametrize("call", ["solve", "factorise"])
def test_invalid_orderings_are_value_errors_naming_ordering(ordering, match, call):
    A = dominant(10, 0.2, 0)
    with pytest.raises(ValueError, match=match) as info:
        if call == "solve":
            sphkit.solve(A, np.ones(10), ordering=ordering)
        else:
            sphkit.factorise(A, ordering=ordering)
    assert "ordering" in str(info.value)


def test_native_checks_permutations_too():
    from sphkit import _native

    A = sp.csr_array(sp.eye_array(3))
    matrix = (A.indptr.astype(np.int64), A.indices.astype(np.int64), A.data)
    for bad in ([0, 0, 1], [0, 1, 3], [0, 1], [0, -1, 2]):
        with pytest.raises(ValueError, match="ordering"):
            _native.Factorisation(3, matrix, "sparse_lu", _native.LuOptions(permutation=np.array(bad, dtype=np.int64)))


@given(
    pts=hnp.arrays(
        np.float64,
        st.tuples(st.integers(0, 400), st.integers(1, 3)),
        elements=st.floats(-10, 10, allow_nan=False).map(lambda v: round(v, 1)),  # many duplicates and ties
    ),
    radius=st.floats(0.01, 3.0),
)
def test_nested_dissection_is_a_deterministic_permutation(pts, radius):
    perm = sphkit.nested_dissection(pts, radius)
    assert is_permutation(perm, len(pts))
    np.testing.assert_array_equal(perm, sphkit.nested_dissection(pts, radius))


@pytest.mark.parametrize("m, dim", [(0, 1), (1, 1), (1, 2), (1, 3), (5, 2), (2000, 1), (70, 2), (20, 3)])
def test_nested_dissection_sizes_and_dimensions(m, dim):
    pts = np.random.default_rng(m).uniform(size=(m**dim if dim > 1 else m, dim))
    perm = sphkit.nested_dissection(pts, 0.02)
    assert is_permutation(perm, len(pts))
    if len(pts) <= 64:
        np.testing.assert_array_equal(perm, np.arange(len(pts)))  # a leaf keeps its natural order


def test_nested_dissection_separator_comes_last():
    # 1D: 1000 points 0..999 with radius 2: the median is 500; a cut there would put 498..502
    # in the separator, a cut at 500.5 (halfway to the next point) only 499..502, so that one
    perm = sphkit.nested_dissection(np.arange(1000.0), 2.0)
    np.testing.assert_array_equal(perm[-4:], [499, 500, 501, 502])
    first_right = int(np.argmax(perm[:-4] > 500))
    assert np.all(perm[:first_right] < 499) and np.all(perm[first_right:-4] > 502)
    # radius 2.5: around 500 the separator is 498..502 (5), around 500.5 it is 498..503 (6)
    np.testing.assert_array_equal(sphkit.nested_dissection(np.arange(1000.0), 2.5)[-5:], [498, 499, 500, 501, 502])


def test_nested_dissection_on_lattice_edges():
    # lattice coordinates exactly on a separator's edge (h = 2 dx, support 2 h): once a panic
    for m in (250, 121):
        ps = make_particles([[0.0, 1.0], [0.0, 1.0]], m, nodes="boundary")
        assert is_permutation(sphkit.nested_dissection(ps.points, 4.0 * ps.spacing), m * m)


def test_nested_dissection_duplicates_keep_natural_order():
    np.testing.assert_array_equal(sphkit.nested_dissection(np.ones((500, 2)), 0.1), np.arange(500))


@pytest.mark.parametrize(
    "points, radius, error, match",
    [
        (np.array([[0.0, 1.0], [np.nan, 0.0]]), 1.0, ValueError, "points.*particle 1"),
        (np.array([[0.0, np.inf]]), 1.0, ValueError, "points"),
        (np.zeros((3, 4)), 1.0, ValueError, "points"),
        (np.zeros((2, 2, 2)), 1.0, ValueError, "points"),
        (np.zeros((3, 2)), 0.0, ValueError, "radius"),
        (np.zeros((3, 2)), np.nan, ValueError, "radius"),
        (np.zeros((3, 2)), "1", TypeError, "radius"),
        (np.array([["a", "b"]]), 1.0, TypeError, "points"),
    ],
)
def test_nested_dissection_bad_input(points, radius, error, match):
    with pytest.raises(error, match=match):
        sphkit.nested_dissection(points, radius)


# --- the orderings sphkit.bvp picks ------------------------------------------------------------


def _poisson(dim):
    from sphkit.bvp import Condition, Problem

    sides = ["left", "right", "bottom", "top", "back", "front"][: 2 * dim]
    return Problem(
        dim,
        [[0.0, 1.0]] * dim,
        lambda p: -dim * np.pi**2 * np.prod(np.sin(np.pi * p), axis=1),
        {s: Condition("dirichlet", 0.0) for s in sides},
        exact=lambda p: np.prod(np.sin(np.pi * p), axis=1),
    )


def _system(problem, method):
    """The system the pipeline's stages build, before the solve."""
    from sphkit.pipeline.boundary import apply_boundary
    from sphkit.pipeline.neighbours import find_neighbours
    from sphkit.pipeline.operators import assemble_operators
    from sphkit.pipeline.particles import place_particles
    from sphkit.pipeline.plan import plan

    p, _ = plan(problem, method)
    placed, _ = place_particles(p)
    nb, _ = find_neighbours(p, placed)
    ops, _ = assemble_operators(p, placed, nb)
    return apply_boundary(p, placed, ops)[0]


@pytest.mark.parametrize(
    "dim, n, layout, method, ordering",
    [
        (1, 200, "lattice", "band_lu", ""),
        (2, 40, "jittered", "sparse_lu", "nested dissection"),
        (3, 12, "lattice", "sparse_lu", "nested dissection"),
        (1, 50, "lattice", "dense_lu", ""),
    ],
)
def test_bvp_orders_from_the_particles_and_says_so(dim, n, layout, method, ordering):
    from sphkit.bvp import Method, solve_bvp

    solver = "sparse_lu" if method == "sparse_lu" else "auto"  # auto goes iterative from 500 unknowns
    res = solve_bvp(_poisson(dim), Method(n=n, layout=layout, kernel="cubic_bspline", hdx=1.3, solver=solver))
    (factorisation,) = [r for r in res.built if r.stage == "solve" and "solver" in r.details]
    assert factorisation.details["solver"] == method
    assert factorisation.details["ordering"] == ("given permutation" if ordering else "")
    assert ordering in factorisation.text
    # the same system under another column ordering (COLAMD, or natural in 1D) gives the same answer
    import sphkit

    system = _system(_poisson(dim), Method(n=n, layout=layout, kernel="cubic_bspline", hdx=1.3))
    other = sphkit.solve(*system, solver="sparse_lu", ordering="colamd" if dim > 1 else "natural", equilibrate=True)
    assert other.ordering != factorisation.details["ordering"] or dim == 1
    np.testing.assert_allclose(other.u, res.u, rtol=0, atol=1e-9 * np.abs(res.u).max())


def test_bvp_unsorted_1d_particles_are_ordered_by_position():
    from sphkit.bvp import Method, solve_bvp

    ps = make_particles([[0.0, 1.0]], 300, nodes="boundary")
    order = np.random.default_rng(0).permutation(300)
    ps.points, ps.volumes, ps.on_wall = ps.points[order], ps.volumes[order], ps.on_wall[order]
    res = solve_bvp(_poisson(1), Method(n=300, hdx=1.3), particles=ps)
    (factorisation,) = [r for r in res.built if r.stage == "solve" and "solver" in r.details]
    assert (factorisation.details["solver"], factorisation.details["ordering"]) == ("sparse_lu", "given permutation")
    assert factorisation.text == "factorisation: sparse_lu, ordering by position"
    assert res.errors["max"] < 1e-4
