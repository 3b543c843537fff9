"""sphkit.neighbours against a brute-force search and scipy's cKDTree."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse
from hypothesis import given
from hypothesis import strategies as st
from interrupting import interrupt_after_ready
from scipy.spatial import cKDTree

import sphkit


def brute(points, radius, periodic=None, include_self=True, queries=None):
    """All pairs with the documented formula: per-axis differences folded to the minimum image,
    squares summed in axis order, kept when sqrt(r2) <= radius. Returns a dense distance matrix
    with NaN for non-neighbours."""
    x = points if points.ndim == 2 else points[:, None]
    q = x if queries is None else (queries if queries.ndim == 2 else queries[:, None])
    d = x.shape[1]
    box = np.full(d, np.inf) if periodic is None else np.asarray(periodic, dtype=float)
    r2 = np.zeros((len(q), len(x)))
    for a in range(d):
        diff = q[:, a, None] - x[None, :, a]
        if np.isfinite(box[a]):
            diff = np.where(diff > box[a] / 2, diff - box[a], diff)
            diff = np.where(diff < -box[a] / 2, diff + box[a], diff)
        r2 = r2 + diff * diff
    dist = np.sqrt(r2)
    keep = dist <= radius
    if not include_self and queries is None:
        np.fill_diagonal(keep, False)
    return np.where(keep, dist, np.nan)


def as_dense(nb):
    """The neighbour lists as a dense matrix, NaN off the lists (checks CSR invariants on the way)."""
    rows, cols = nb.shape
    assert nb.indptr.dtype == np.int64 and nb.indices.dtype == np.int64 and nb.distances.dtype == np.float64
    assert len(nb.indptr) == rows + 1 and nb.indptr[0] == 0 and nb.indptr[-1] == len(nb.indices)
    out = np.full((rows, cols), np.nan)
    for i in range(rows):
        row = nb.indices[nb.indptr[i] : nb.indptr[i + 1]]
        assert np.all(np.diff(row) > 0), "row not strictly sorted"
        out[i, row] = nb.distances[nb.indptr[i] : nb.indptr[i + 1]]
    return out


def assert_same(got, want):
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_array_equal(np.nan_to_num(got, nan=-1.0), np.nan_to_num(want, nan=-1.0))


# Powers of two keep integer lattices (and their edge distances) exact at any size.
EXACT_SCALES = [1.0, 2.0**-27, 2.0**27]


@st.composite
def point_sets(draw, scales=(1.0, 1e-8, 1e8)):
    """Random, clustered, duplicated and integer-lattice point sets in 1-3 D, at `scales`."""
    dim = draw(st.integers(1, 3))
    n = draw(st.integers(0, 120))
    kind = draw(st.sampled_from(["random", "clustered", "duplicated", "lattice"]))
    scale = draw(st.sampled_from(list(scales)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    box = 8.0
    if kind == "random":
        x = rng.uniform(0, box, (n, dim))
    elif kind == "clustered":
        centres = rng.uniform(0, box, (3, dim))
        x = np.clip(centres[rng.integers(0, 3, n)] + rng.normal(0, 0.3, (n, dim)), 0, np.nextafter(box, 0))
    elif kind == "duplicated":
        base = rng.uniform(0, box, (max(1, n // 4), dim))
        x = base[rng.integers(0, len(base), n)]
    else:
        # Integer lattice: many pairs sit exactly at an integer radius (exact in floating point).
        x = rng.integers(0, int(box), (n, dim)).astype(float)
    radius = draw(st.sampled_from([1.0, 2.0, 3.0, 0.7, 2.5]))
    periodic = draw(st.booleans())
    # 1e-8 and 1e8 make lattice edges inexact: the brute force uses the same formula, so it must
    # still agree exactly; cKDTree rounds differently at the edge, so it gets exact scales only.
    return x * scale, dim, radius * scale, (box * scale if periodic else None)


@given(point_sets(), st.booleans())
def test_matches_brute_force(case, include_self):
    x, dim, radius, box = case
    pts = x[:, 0] if dim == 1 else x
    periodic = None if box is None else [box] * dim
    nb = sphkit.neighbours(pts, radius, include_self=include_self, periodic=periodic)
    assert len(nb) == len(x)
    assert np.all(nb.distances <= radius)
    assert_same(as_dense(nb), brute(x, radius, periodic, include_self))


@given(point_sets(EXACT_SCALES))
def test_matches_ckdtree(case):
    x, _dim, radius, box = case
    tree = cKDTree(x, boxsize=box)
    want = tree.sparse_distance_matrix(tree, radius, output_type="coo_matrix").tocsr()
    nb = sphkit.neighbours(x, radius, periodic=box)
    got = nb.to_scipy()
    # cKDTree drops zero distances (self and duplicates): compare the pattern of nonzeros, and
    # check that every pair cKDTree omits that sphkit lists is at distance 0.
    assert got.shape == want.shape
    a = got.toarray()
    b = want.toarray()
    present_sph = np.zeros(a.shape, bool)
    present_sph[np.repeat(np.arange(len(x)), np.diff(nb.indptr)), nb.indices] = True
    present_kd = np.zeros(b.shape, bool)
    present_kd[want.nonzero()] = True
    assert np.all(present_sph[present_kd])
    assert np.all(a[present_sph & ~present_kd] == 0.0)
    np.testing.assert_allclose(a[present_kd], b[present_kd], rtol=1e-15, atol=0)


@given(point_sets())
def test_query_matches_brute_force(case):
    x, dim, radius, box = case
    rng = np.random.default_rng(len(x))
    lo, hi = (0.0, box) if box is not None else (-2 * radius, 8 * radius + 1)
    q = rng.uniform(lo, hi, (17, dim))
    periodic = None if box is None else [box] * dim
    nb = sphkit.neighbours(x, radius, periodic=periodic)
    got = nb.query(q[:, 0] if dim == 1 else q)
    assert got.shape == (17, len(x))
    assert_same(as_dense(got), brute(x, radius, periodic, queries=q))


def test_lattice_edge_is_included():
    # Unit lattice, radius exactly 1: the four axis neighbours are on the edge and must be listed.
    g = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0), indexing="ij"), -1).reshape(-1, 2)
    nb = sphkit.neighbours(g, 1.0)
    centre = 12  # (2, 2)
    row = nb.indices[nb.indptr[centre] : nb.indptr[centre + 1]]
    assert row.tolist() == [7, 11, 12, 13, 17]
    assert nb.distances[nb.indptr[centre] : nb.indptr[centre + 1]].tolist() == [1.0, 1.0, 0.0, 1.0, 1.0]


def test_periodic_wraps_and_open_axis():
    x = np.array([[0.1, 0.5], [9.9, 0.5], [5.0, 5.0]])
    nb = sphkit.neighbours(x, 0.5, include_self=False, periodic=[10.0, None])
    assert nb.indices.tolist() == [1, 0]
    np.testing.assert_allclose(nb.distances, [0.2, 0.2], rtol=1e-12)
    # Not periodic along y: points 0.5 from each side of y stay apart.
    y = np.array([[1.0, 0.1], [1.0, 9.9]])
    assert sphkit.neighbours(y, 0.5, include_self=False, periodic=[10.0, None]).nnz == 0
    assert sphkit.neighbours(y, 0.5, include_self=False, periodic=10.0).nnz == 2


def test_empty_and_single_point():
    for shape in [(0,), (0, 1), (0, 2), (0, 3)]:
        nb = sphkit.neighbours(np.zeros(shape), 1.0)
        assert len(nb) == 0 and nb.indptr.tolist() == [0] and nb.nnz == 0
        assert nb.to_scipy().shape == (0, 0)
    nb = sphkit.neighbours([[1.0, 2.0, 3.0]], 0.5)
    assert nb.indptr.tolist() == [0, 1] and nb.indices.tolist() == [0] and nb.distances.tolist() == [0.0]
    assert sphkit.neighbours([[1.0, 2.0, 3.0]], 0.5, include_self=False).nnz == 0


def test_to_scipy_keeps_self_as_explicit_zero():
    nb = sphkit.neighbours(np.array([0.0, 0.5, 3.0]), 1.0)
    m = nb.to_scipy()
    assert isinstance(m, scipy.sparse.csr_array)
    assert m.nnz == 5  # 3 self pairs + (0, 1) and (1, 0)
    assert m[0, 1] == 0.5 and m[2, 2] == 0.0
    assert "3 rows" in repr(nb) and "5 pairs" in repr(nb)


def test_thread_count_does_not_change_result():
    # Large enough for many parallel tasks; run in a fresh process with one rayon thread.
    import subprocess
    import sys

    code = (
        "import numpy as np, sphkit;"
        "x = np.random.default_rng(1).uniform(0, 40, (30000, 3));"
        "nb = sphkit.neighbours(x, 1.7);"
        "print(nb.nnz, hash(nb.indices.tobytes()), hash(nb.distances.tobytes()))"
    )
    env = {**__import__("os").environ, "PYTHONHASHSEED": "0"}
    out = [
        subprocess.run(
            [sys.executable, "-c", code],
            env={**env, "RAYON_NUM_THREADS": t},
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for t in ("1", "2")
    ]
    assert out[0] == out[1] and int(out[0].split()[0]) > 30000


@pytest.mark.parametrize(
    "points, radius, kwargs, error, match",
    [
        ([[0.0, np.nan]], 1.0, {}, ValueError, "non-finite"),
        ([[0.0, np.inf]], 1.0, {}, ValueError, "non-finite"),
        ([0.0, 1.0], 0.0, {}, ValueError, "radius"),
        ([0.0, 1.0], -1.0, {}, ValueError, "radius"),
        ([0.0, 1.0], np.nan, {}, ValueError, "radius"),
        ([0.0, 1.0], np.inf, {}, ValueError, "radius"),
        ([0.0, 1.0], "1", {}, TypeError, "radius"),
        (np.zeros((3, 4)), 1.0, {}, ValueError, "points"),
        (np.zeros((2, 2, 2)), 1.0, {}, ValueError, "points"),
        (np.zeros(()), 1.0, {}, ValueError, "points"),
        (["a", "b"], 1.0, {}, TypeError, "points"),
        ([0.0, 1.0], 1.0, {"periodic": [1.0]}, ValueError, "half the box"),
        ([0.0, 1.0], 0.1, {"periodic": [1.0, 1.0]}, ValueError, "periodic"),
        ([0.0, 1.0], 0.1, {"periodic": [np.nan]}, ValueError, "periodic"),
        ([0.0, 1.0], 0.1, {"periodic": [-1.0]}, ValueError, "periodic"),
        ([0.0, 1.0], 0.1, {"periodic": "x"}, TypeError, "periodic"),
        # a square that underflows would let pairs 1.9 radii apart through
        ([0.0, 1.9e-200], 1e-200, {}, ValueError, "its square underflows"),
        # a square that overflows would drop pairs whose squared distance does
        ([[0.0], [1e160]], 1e200, {}, ValueError, "above 6.7e153"),
        ([[0.0, 0.0, 0.0], [1e155, 0.0, 0.0]], 1e156, {}, ValueError, "squared distances within it overflow"),
    ],
)
def test_bad_input(points, radius, kwargs, error, match):
    with pytest.raises(error, match=match):
        sphkit.neighbours(points, radius, **kwargs)


def test_query_bad_shape():
    nb = sphkit.neighbours(np.zeros((3, 2)), 1.0)
    with pytest.raises(ValueError, match="other"):
        nb.query(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        nb.query([[np.nan, 0.0]])


def test_huge_request_is_memory_error():
    # 3 million points in a unit cube with a radius spanning it: ~9e12 pairs, refused up front.
    x = np.random.default_rng(0).uniform(0, 1, (3_000_000, 3))
    with pytest.raises(MemoryError, match="neighbour pairs"):
        sphkit.neighbours(x, 2.0)
    # Half the domain: the per-cell lower bound refuses before any distance is computed.
    with pytest.raises(MemoryError, match="neighbour pairs"):
        sphkit.neighbours(x, 0.5)


def _data_address(a):
    return a.__array_interface__["data"][0]


def test_reused_buffers_are_overwritten_in_full():
    # A dropped result's buffers serve the next search: poison them, drop them, search again
    # (a smaller search, so the reused buffers are larger than its lists): the new lists must
    # equal a fresh brute-force result, nothing of the poison showing through.
    rng = np.random.default_rng(7)
    big, small = rng.uniform(0, 8, (3000, 3)), rng.uniform(0, 8, (2000, 3))
    sphkit.free_cached_memory()
    first = sphkit.neighbours(big, 1.0)
    addresses = (_data_address(first.indices), _data_address(first.distances))
    first.indices[:] = -7
    first.distances[:] = np.nan
    del first
    again = sphkit.neighbours(small, 1.0)
    assert (_data_address(again.indices), _data_address(again.distances)) == addresses  # reused
    np.testing.assert_array_equal(as_dense(again), brute(small, 1.0))


def test_views_keep_their_buffer_out_of_reuse():
    x = np.random.default_rng(8).uniform(0, 8, (2000, 2))
    nb = sphkit.neighbours(x, 0.5)
    view = nb.distances[::3]
    kept = view.copy()
    del nb
    other = sphkit.neighbours(x + 0.25, 0.5)  # would overwrite the buffer if it were reused
    np.testing.assert_array_equal(view, kept)
    assert _data_address(other.distances) != _data_address(view)


def test_free_cached_memory_reports_the_released_bytes():
    x = np.random.default_rng(9).uniform(0, 8, (2000, 3))
    sphkit.free_cached_memory()
    nb = sphkit.neighbours(x, 1.0)
    nnz = nb.nnz
    del nb
    assert sphkit.free_cached_memory() >= 16 * nnz
    assert sphkit.free_cached_memory() == 0


def test_the_memory_guard_respects_the_address_space_limit():
    """Under ulimit -v 3 GB a search whose lists need 6 GB is a MemoryError naming a limit
    below 3 GB (the guard read only the machine's free memory before)."""
    import subprocess
    import sys

    code = (
        "import resource\n"
        "resource.setrlimit(resource.RLIMIT_AS, (3 << 30, resource.RLIM_INFINITY))\n"
        "import numpy as np, sphkit\n"
        "x = np.random.default_rng(0).random((60_000, 3))\n"
        "try:\n"
        "    sphkit.neighbours(x, 0.3)\n"
        "except MemoryError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    limit = float(out.stdout.split("limit ")[1].split(" GB")[0])
    assert "neighbour pairs" in out.stdout and limit < 3.0


def test_a_stray_particle_does_not_slow_the_search_down():
    """One particle at 1e15 beside 100,000 in the unit interval (radius 1e-5): the search takes
    about as long as without it (it was quadratic: the grid's cells grew to hold the whole
    bulk). A generous bound, 10x the time without the stray particle plus half a second, in a
    child process with a timeout."""
    import subprocess
    import sys

    code = (
        "import time, numpy as np, sphkit\n"
        "x = np.random.default_rng(0).random(100_000)\n"
        "y = np.append(x, 1e15)\n"
        "def best(p):\n"
        "    times = []\n"
        "    for _ in range(3):\n"
        "        t = time.perf_counter()\n"
        "        nb = sphkit.neighbours(p, 1e-5)\n"
        "        times.append(time.perf_counter() - t)\n"
        "    return min(times), nb.nnz\n"
        "(alone, n_alone), (stray, n_stray) = best(x), best(y)\n"
        "print(alone, stray, n_stray - n_alone)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    alone, stray, extra = out.stdout.split()
    assert int(extra) == 1  # the stray particle is its own only neighbour
    assert float(stray) <= 10 * float(alone) + 0.5, f"{stray} s with the stray particle, {alone} s without"


def test_ctrl_c_stops_a_long_neighbour_search():
    """1e10 candidate pairs take tens of seconds to count; SIGINT ends the search within the
    50 ms the watcher takes, with KeyboardInterrupt, and the process stays usable."""
    script = """
        import numpy as np, signal, sphkit
        signal.signal(signal.SIGINT, signal.default_int_handler)  # background jobs start with it ignored
        x = np.random.default_rng(0).random((200_000, 3))
        print("ready", flush=True)
        try:
            sphkit.neighbours(x, 0.4)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            print(sphkit.neighbours(x[:100], 0.1).nnz > 0, flush=True)
        except MemoryError:
            print("memory", flush=True)
        """
    out, elapsed = interrupt_after_ready(script)
    assert out == ["interrupted", "True"]
    assert elapsed < 2.0, f"took {elapsed:.2f} s to stop"
