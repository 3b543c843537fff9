"""Fixed-radius neighbour search: an exact cell-linked list in 1, 2 and 3 dimensions.

:func:`neighbours` returns, for every particle ``i``, every ``j`` with ``|x_i - x_j| <= radius``
(a particle exactly on the support edge is a neighbour), sorted by ``j``, as compressed sparse
row (CSR) arrays. The test is exact in floating point: ``j`` is listed exactly when the computed
distance ``sqrt(sum_a (x_i[a] - x_j[a])**2)`` is ``<= radius``, and that distance is reported.

With ``periodic`` (box lengths per axis), coordinates are reduced into ``[0, L)`` and each
axis difference is folded to its minimum image (``d - L`` if ``d > L/2``, ``d + L`` if
``d < -L/2``, as scipy's cKDTree does); this needs ``radius <= L/2`` on each periodic axis.

The work is done in Rust, in parallel, with the GIL released; results do not depend on the
number of threads. The lists are counted before they are allocated: a request that would not
fit in memory raises MemoryError instead of exhausting the machine.

Memory reuse: when a result's ``indices`` and ``distances`` arrays are freed, sphkit keeps
their buffers (at most one of each, at most 1 GiB each) and the next search whose lists fit
writes into them, which skips the operating system's zeroing of fresh pages (on the
benchmark machine, 262,144 points in 3D: 0.143 s -> 0.122 s). The memory of a dropped result therefore stays
allocated until the next search or :func:`free_cached_memory`. Each reused array is
overwritten in full: nothing of an earlier result shows through.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import _native
from ._validate import particles, periodic_box, positive_scalar
from .errors import InsufficientNeighboursError


class Neighbours:
    """Neighbour lists in CSR form: row ``i`` is ``indices[indptr[i]:indptr[i + 1]]``.

    ``indptr`` (int64, rows + 1), ``indices`` (int64, ascending in each row) and ``distances``
    (float64, each ``<= radius``). Build one with :func:`neighbours`; :meth:`query` searches
    other points (ghost or boundary particles) against the same data. Neighbour lists pickle
    (a spawn pool can take them): the lists travel as arrays and the search is rebuilt from the
    data points.
    """

    __slots__ = ("_search", "_source", "distances", "indices", "indptr")

    def __init__(self, search: _native.NeighbourSearch, source: tuple, indptr, indices, distances):
        self._search = search
        # (data particles, radius, include_self, periodic): what rebuilds the search
        self._source = source
        self.indptr: np.ndarray = indptr
        self.indices: np.ndarray = indices
        self.distances: np.ndarray = distances

    def __reduce__(self):
        data, radius, include_self, periodic = self._source
        points = data.points.reshape(len(data), data.dim)
        return (_unpickle, (points, radius, include_self, periodic, self.indptr, self.indices, self.distances))

    @property
    def radius(self) -> float:
        """The search radius."""
        return self._search.radius

    @property
    def periodic(self) -> list[float] | None:
        """The box lengths per axis (inf on open axes) of a periodic search, or None."""
        return self._source[3]

    @property
    def dim(self) -> int:
        """Spatial dimension of the points, 1, 2 or 3."""
        return self._search.dim

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, data points): rows are the query points, columns the data points."""
        return (len(self.indptr) - 1, len(self._search))

    @property
    def nnz(self) -> int:
        """Total number of neighbour pairs."""
        return len(self.indices)

    def __len__(self) -> int:
        """Number of rows (query points)."""
        return len(self.indptr) - 1

    def __repr__(self) -> str:
        rows, cols = self.shape
        mean = self.nnz / rows if rows else 0.0
        return (
            f"<sphkit.Neighbours: {rows} rows x {cols} points in {self.dim}D, radius {self.radius:g}, "
            f"{self.nnz} pairs ({mean:.1f} per row)>"
        )

    def counts(self) -> np.ndarray:
        """Number of neighbours of each row (int64)."""
        return np.diff(self.indptr)

    def to_scipy(self):
        """The distances as a ``scipy.sparse.csr_array`` (self pairs kept as explicit zeros)."""
        import scipy.sparse

        return scipy.sparse.csr_array((self.distances, self.indices, self.indptr), shape=self.shape)

    def query(self, other) -> Neighbours:
        """Neighbours among the data points of each point of ``other`` (shape (M, dim), or (M,)
        in 1D): row ``i`` lists every data point within the radius of ``other[i]``."""
        queries = particles(other, name="other", dim=self.dim)
        return Neighbours(self._search, self._source, *self._search.query(queries))


def neighbours(points, radius, *, include_self: bool = True, periodic=None) -> Neighbours:
    """Every pair of ``points`` within ``radius`` of each other, as CSR neighbour lists.

    ``points`` has shape (N,) or (N, d) with d <= 3; ``radius`` is finite and > 0, from about
    1.5e-154 to 6.7e153 (squared distances within it must not underflow or overflow float64;
    rescale the coordinates outside that range). Row ``i``
    lists every ``j`` with ``|x_i - x_j| <= radius``, sorted by ``j``, with its distance;
    ``include_self=False`` leaves ``i`` out of its own row. ``periodic`` is None, one box
    length for all axes, or one per axis (None or inf for an open axis): distances are then
    minimum-image ones, which needs ``radius <= L/2`` on every periodic axis.

    Raises TypeError for non-numeric input, ValueError for NaN or infinite coordinates, a bad
    radius or shape, and MemoryError when the lists would not fit in the available memory.
    """
    data = particles(points)
    r = positive_scalar(radius, "radius")
    if not isinstance(include_self, bool | np.bool_):
        raise TypeError(f"include_self must be a bool, got {type(include_self).__name__}")
    box = periodic_box(periodic, data.dim)
    search = _native.NeighbourSearch(data, r, include_self=bool(include_self), periodic=box)
    return Neighbours(search, (data, r, bool(include_self), box), *search.neighbours())


def _unpickle(points, radius, include_self, periodic, indptr, indices, distances) -> Neighbours:
    """A pickled :class:`Neighbours`: its arrays, and its search rebuilt on the same data."""
    data = particles(points)
    search = _native.NeighbourSearch(data, radius, include_self=include_self, periodic=periodic)
    return Neighbours(search, (data, radius, include_self, periodic), indptr, indices, distances)


def free_cached_memory() -> int:
    """Free the buffers of dropped neighbour lists that sphkit keeps for the next search
    (see the module notes), and hand the memory sphkit's allocator keeps for reuse back to the
    system, so that numpy, scipy or PETSc can use it; returns the number of bytes of buffers
    released (0 if none were kept)."""
    return _native.free_cached_memory()


class FitNeighbourhoods:
    """Each target's sources within a radius of its own, for least-squares fits: CSR
    ``indptr``, ``indices`` (ascending in each row) and ``distances`` of every source within
    ``limit[i]`` of target ``i``, ``radius`` (a length per target: where its fit starts) and
    ``limit`` (how far it may widen without another search), from :func:`fit_neighbourhoods`."""

    __slots__ = ("distances", "indices", "indptr", "limit", "radius")

    def __init__(self, indptr, indices, distances, radius, limit):
        self.indptr, self.indices, self.distances = indptr, indices, distances
        self.radius, self.limit = radius, limit

    def within(self, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pattern ``(indptr, indices)`` of the sources within `radius` (per target, at most
        ``limit``)."""
        row = np.repeat(np.arange(len(self.radius)), np.diff(self.indptr))
        keep = self.distances <= radius[row]
        counts = np.bincount(row[keep], minlength=len(self.radius))
        return np.concatenate([[0], np.cumsum(counts)]).astype(np.int64), self.indices[keep].astype(np.int64)


#: a target whose neighbours' centroid sits this far off it (over its radius) is one-sided: at a
#: wall the half ball's centroid is 0.42 of the radius away, at a corner more, inside about 0
ONE_SIDED = 0.2
#: widenings a one-sided target's lists allow beyond its radius (an interior one's: one)
ONE_SIDED_STEPS = 4


def fit_neighbourhoods(
    sources, targets, radius, needed: int, *, widen: float, widenings: int, periodic=None
) -> FitNeighbourhoods:
    """The sources (points, as :func:`neighbours` takes them) within `radius` (one length per
    target) of each of the `targets`, the radius widened by `widen`, up to `widenings` times,
    at the targets where fewer than `needed` lie within it. The lists reach further, for a fit
    that must widen where its neighbours lie too much to one side: one more `widen` inside,
    :data:`ONE_SIDED_STEPS` at a target whose neighbours' centroid is :data:`ONE_SIDED` of the
    radius off it (a wall, a corner). Raises :class:`sphkit.InsufficientNeighboursError` naming
    the first target still short after the last widening."""
    pts = np.asarray(sources, dtype=float)
    dim = 1 if pts.ndim == 1 else pts.shape[1]
    pts = pts.reshape(-1, dim)
    box = periodic_box(periodic, dim)
    src = particles(pts, periodic=box)
    tgt = np.asarray(targets, dtype=float).reshape(-1, dim)
    n = len(tgt)
    radius = np.array(radius, dtype=float)
    # one search reaching every target's radius and the slack beyond it; the searches after it
    # are for the few targets that widen or lie to one side (rows come back in ascending order)
    reach = float(radius.max() * widen)
    indptr, indices, distances = _native.NeighbourSearch(src, reach, periodic=box).query(particles(tgt, periodic=box))
    row = np.repeat(np.arange(n), np.diff(indptr))
    inside = distances <= radius[row]
    counts = np.bincount(row[inside], minlength=n)
    check = np.flatnonzero(counts < needed)
    grown = np.zeros(n, dtype=bool)
    for _ in range(widenings - 1):
        if not check.size:
            break
        radius[check] *= widen
        grown[check] = True
        search = _native.NeighbourSearch(src, float(radius[check].max()), periodic=box)
        c_indptr, _, c_distances = search.query(particles(tgt[check], periodic=box))
        c_row = np.repeat(np.arange(len(check)), np.diff(c_indptr))
        c_counts = np.bincount(c_row[c_distances <= radius[check][c_row]], minlength=len(check))
        check = check[c_counts < needed]
    if check.size:
        radius[check] *= widen
        raise InsufficientNeighboursError(
            f"a fit of {needed} neighbours finds fewer within {radius[check[0]]:.3g} (widened {widenings} times) of "
            f"target {int(check[0])}",
            int(check[0]),
        )
    one_sided = grown | (_centroid_offset(pts, tgt, indptr, indices, inside, counts, box) > ONE_SIDED * radius)
    limit = radius * np.where(one_sided, widen**ONE_SIDED_STEPS, widen)
    far = np.flatnonzero(limit > reach)
    if not far.size:
        keep = distances <= limit[row]
        indptr = np.concatenate([[0], np.cumsum(np.bincount(row[keep], minlength=n))]).astype(np.int64)
        return FitNeighbourhoods(indptr, indices[keep].astype(np.int64), distances[keep], radius, limit)
    # the targets reaching past the first search take their lists from a search of their own
    search = _native.NeighbourSearch(src, float(limit[far].max()), periodic=box)
    f_indptr, f_indices, f_distances = search.query(particles(tgt[far], periodic=box))
    f_row = np.repeat(far, np.diff(f_indptr))
    near = np.ones(n, dtype=bool)
    near[far] = False
    keep = near[row] & (distances <= limit[row])
    f_keep = f_distances <= limit[f_row]
    rows = np.concatenate([row[keep], f_row[f_keep]])
    order = np.argsort(rows, kind="stable")  # each row from one search, in its ascending order
    cols = np.concatenate([indices[keep], f_indices[f_keep]])[order].astype(np.int64)
    dist = np.concatenate([distances[keep], f_distances[f_keep]])[order]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))]).astype(np.int64)
    return FitNeighbourhoods(indptr, cols, dist, radius, limit)


def _centroid_offset(pts, tgt, indptr, indices, inside, counts, box) -> np.ndarray:
    """Per target, how far the centroid of its sources marked `inside` (per pair of the CSR
    lists `indptr`, `indices`) lies from it."""
    n = len(tgt)
    if box is None:
        weights = sp.csr_array((inside.astype(float), indices, indptr), shape=(n, len(pts)))
        offset = weights @ pts - counts[:, None] * tgt
    else:  # minimum images, pair by pair
        row = np.repeat(np.arange(n), np.diff(indptr))
        d = _displacement(pts[indices[inside]], tgt[row[inside]], box)
        offset = np.stack([np.bincount(row[inside], weights=d[:, a], minlength=n) for a in range(tgt.shape[1])], 1)
    return np.linalg.norm(offset, axis=1) / np.maximum(counts, 1)


def _displacement(x: np.ndarray, origin: np.ndarray, box) -> np.ndarray:
    """x - origin, as minimum images on the periodic axes of `box` (None: open)."""
    d = x - origin
    if box is not None:
        for a, length in enumerate(box):
            if np.isfinite(length):
                d[:, a] -= length * np.round(d[:, a] / length)
    return d
