"""Boundary conditions, the boundary stage of a solve: which particles carry which condition,
boundary rows put into a system, and ghost particles folded into an operator.

Two treatments (:data:`TREATMENTS`):

- ``"rows"``: particles on the boundary carry the conditions in their own rows. A Dirichlet row
  is u_i = g_i (:func:`dirichlet_rows`); a Neumann row is the polynomial-reproducing one-sided
  derivative along the outward normal, du/dn(x_i) = g_i (:func:`normal_derivative`,
  :func:`neumann_rows`), or, in a steady solve, the equation collocated there and closed by
  the condition through a ghost point (:func:`closed_neumann_rows`). The rows of a system come
  together in one pass (:func:`system`).
- ``"ghost"``: mirror images of the particles near each straight wall (:func:`mirror_ghosts`),
  odd u_ghost = 2 g - u for Dirichlet, even u_ghost = u + 2 s g for Neumann (s the distance to
  the wall), folded into the operator's columns (:func:`fold_ghosts`). A mirror image of a
  smooth u has a kink in u'' at the wall unless u'' vanishes there, which caps ghosts at second
  order; boundary rows carry the higher orders.

The row operations run in Rust on the operators' CSR arrays; every function takes and returns
``scipy.sparse.csr_array`` and numpy arrays, so the same calls serve :mod:`sphkit.bvp`, the
paper's code and a user's own assembly::

    L = sphkit.laplacian(x, V, kernel, h, degree=7)
    A, b = sphkit.boundary.dirichlet_rows(L, np.exp(x), rows=[0, -1], values=0.0)
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import _native
from ._validate import real_array
from .errors import InsufficientNeighboursError
from .operators import Assembly, check_degree, csr, equation_operator
from .particles import BoundaryNodes

TREATMENTS: tuple[str, ...] = ("rows", "ghost")
KINDS: tuple[str, ...] = ("dirichlet", "neumann")
#: the walls of a box, per axis: (low, high)
SIDES: tuple[tuple[str, str], ...] = (("left", "right"), ("bottom", "top"), ("back", "front"))

Field = Callable[[np.ndarray], np.ndarray]


def evaluate(f, points: np.ndarray, what: str, t: float | None = None) -> np.ndarray:
    """`f` (a function of the (N, d) points, or of the points and the time t, or a number) at
    `points` (and time `t`), one finite value each. A field of time needs `t`: a steady solve
    has none."""
    n = points.shape[0]
    if takes_time(f):
        if t is None:
            raise ValueError(f"{what} depends on the time t: a boundary value problem has none; use sphkit.evolve")
        f = at_time(f, t)
    if callable(f):
        v = real_array(f(points), what)
        if v.shape != (n,):
            if v.shape not in ((), (n, 1)):
                raise ValueError(f"{what} must return one value per point, shape ({n},), got {v.shape}")
            v = np.broadcast_to(v.reshape(-1) if v.ndim else v, (n,)).astype(float)
    else:
        given = real_array(f, what)
        if given.size != 1:
            raise ValueError(
                f"{what} must be a number or a function of the points, got an array of shape {given.shape}"
            )
        value = float(given.reshape(-1)[0])
        if math.isfinite(value):  # one number: one check
            return np.full(n, value)
        v = np.full(n, value)
    if not np.isfinite(v).all():
        bad = int(np.flatnonzero(~np.isfinite(v))[0])
        raise ValueError(f"{what} is not finite at the point {points[bad].tolist()} ({v[bad]})")
    return v


def takes_time(f) -> bool:
    """Whether the field `f` depends on time: a scene expression that uses ``t``, or a callable
    with two positional parameters without defaults, ``f(points, t)``, or one named ``t``."""
    if hasattr(f, "uses_time"):
        return bool(f.uses_time)
    if not callable(f):
        return False
    try:
        return _signature_takes_time(f)
    except TypeError:  # an unhashable callable: not cached
        return _signature_takes_time.__wrapped__(f)


@functools.lru_cache(maxsize=256)
def _signature_takes_time(f) -> bool:
    """:func:`takes_time` from the signature of the callable `f` (cached: a solve asks for
    every field several times)."""
    try:
        params = inspect.signature(f).parameters.values()
    except (TypeError, ValueError):  # a builtin or ufunc without a signature: points only
        return False
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    required = [p for p in params if p.kind in kinds and p.default is inspect.Parameter.empty]
    return len(required) >= 2 or any(p.name == "t" for p in params)


def at_time(f, t: float):
    """The field `f` at time `t` as a field of the points alone (`f` itself when it does not
    depend on time, see :func:`takes_time`)."""
    if not takes_time(f):
        return f
    return lambda points: f(points, t)


@dataclass
class Condition:
    """A boundary condition on one part of the boundary: ``kind`` "dirichlet" (u = g) or
    "neumann" (du/dn = g, n the outward unit normal); ``value`` is g, a function of the (N, d)
    points or a number."""

    kind: str
    value: Field | float = 0.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"boundary kind must be one of {KINDS}, got {self.kind!r}")

    def at(self, points: np.ndarray, t: float | None = None) -> np.ndarray:
        """g at `points` (at time `t`, for a condition that depends on it)."""
        return evaluate(self.value, points, f"boundary value ({self.kind})", t)


@dataclass(frozen=True)
class ClaimedPart:
    """One boundary part and the rows it claims (see :func:`claimed_parts`): the part's `name`
    and `condition`, the particle indices `rows` and their outward unit `normals`."""

    name: str
    condition: Condition
    rows: np.ndarray
    normals: np.ndarray


@dataclass(frozen=True)
class BoundaryRows:
    """The rows of a system that carry boundary conditions.

    ``dirichlet`` (particle indices) with their values; ``neumann`` with the outward unit
    ``normals`` (one row each, shape (k, d)) and their values. Every other row carries the
    equation (:meth:`equations`).
    """

    dirichlet: np.ndarray
    dirichlet_values: np.ndarray
    neumann: np.ndarray
    normals: np.ndarray
    neumann_values: np.ndarray

    def equations(self, n: int) -> np.ndarray:
        """The rows (of `n`) that carry the equation."""
        keep = np.ones(n, dtype=bool)
        keep[self.dirichlet] = False
        keep[self.neumann] = False
        return np.flatnonzero(keep)


def claimed_parts(points: np.ndarray, nodes: BoundaryNodes, conditions: dict[str, Condition]) -> list[ClaimedPart]:
    """The boundary parts of the particles `nodes` marks (:class:`sphkit.particles.BoundaryNodes`:
    particle, part and outward normal per entry) with the rows each claims, Dirichlet parts
    first, ``conditions`` mapping each part name to its condition. A particle on several parts
    (a corner) takes a Dirichlet condition if any of its parts has one, else the first Neumann
    part's, with that part's normal; a particle on two edges of one part (a polygon's vertex
    between two edges with the same label) is one row, with the mean of its edges' normals."""
    missing = [name for name in nodes.parts if name not in conditions]
    if missing:
        raise ValueError(
            f"boundary part {missing[0]!r} has no condition; conditions are given for {sorted(conditions)}"
        )
    present = {nodes.parts[k] for k in np.flatnonzero(np.bincount(nodes.part, minlength=len(nodes.parts)))}
    empty = [name for name in conditions if name not in present]
    if empty:
        raise ValueError(
            f"boundary part {empty[0]!r} has a condition but no particle: it is not part of the particles' boundary "
            f"(parts with particles: {sorted(present)}), or too small for their spacing"
        )
    n = points.shape[0]
    claimed = np.zeros(n, dtype=bool)
    parts = []
    for kind in KINDS:  # Dirichlet parts first
        for k, name in enumerate(nodes.parts):
            cond = conditions[name]
            if cond.kind != kind:
                continue
            entries = np.flatnonzero(nodes.part == k)
            entries = entries[~claimed[nodes.index[entries]]]
            rows, normals = nodes.index[entries], nodes.normals[entries]
            if len(rows) > 1 and not (np.diff(rows) > 0).all():  # a particle listed twice
                rows, normals = _merged(rows, normals)
            claimed[rows] = True
            parts.append(ClaimedPart(name, cond, rows.astype(np.int64), normals))
    return parts


def _merged(rows: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct `rows`, each with the normalised mean of its entries' `normals` (its own
    normal where it is listed once, or where the mean vanishes)."""
    distinct, first, which = np.unique(rows, return_index=True, return_inverse=True)
    mean = np.zeros((len(distinct), normals.shape[1]))
    np.add.at(mean, which, normals)
    length = np.linalg.norm(mean, axis=1, keepdims=True)
    mean /= np.where(length > 1e-12, length, 1.0)
    repeated = (np.bincount(which, minlength=len(distinct)) > 1) & (length[:, 0] > 1e-12)
    return distinct, np.where(repeated[:, None], mean, normals[first])


def boundary_rows(
    points: np.ndarray, nodes: BoundaryNodes, conditions: dict[str, Condition], t: float | None = None
) -> BoundaryRows:
    """The boundary rows of the particles `nodes` marks, from :func:`claimed_parts`, with the
    conditions' values at time `t` when they depend on it."""
    parts = claimed_parts(points, nodes, conditions)
    dim = points.shape[1]

    def join(kind):
        got = [(c.rows, c.normals, c.condition.at(points[c.rows], t)) for c in parts if c.condition.kind == kind]
        if not got:
            return np.empty(0, dtype=np.int64), np.empty((0, dim)), np.empty(0)
        return tuple(np.concatenate(a) for a in zip(*got, strict=True))

    d_rows, _, d_values = join("dirichlet")
    n_rows, normals, n_values = join("neumann")
    return BoundaryRows(d_rows.astype(np.int64), d_values, n_rows.astype(np.int64), normals, n_values)


def _rows(rows, n: int, name: str = "rows") -> np.ndarray:
    """`rows` as int64 indices in 0..n-1 (negative ones count from the end)."""
    r = np.asarray(rows)
    if r.dtype == bool or not np.issubdtype(r.dtype, np.integer):
        raise TypeError(f"{name} must be integer indices, got dtype {r.dtype}")
    r = np.atleast_1d(r).astype(np.int64)
    if r.size and (r.min() < -n or r.max() >= n):
        raise ValueError(f"{name} must be in -{n}..{n - 1}, got values in [{r.min()}, {r.max()}]")
    return np.where(r < 0, r + n, r)


def _matrix(A, name: str = "A") -> sp.csr_array:
    if not sp.issparse(A) or A.ndim != 2:
        raise TypeError(f"{name} must be a scipy.sparse matrix, got {type(A).__name__}")
    return A if A.format == "csr" else sp.csr_array(A)


def _arrays(A: sp.csr_array) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        np.ascontiguousarray(A.indptr, dtype=np.int64),
        np.ascontiguousarray(A.indices, dtype=np.int64),
        np.ascontiguousarray(A.data, dtype=np.float64),
    )


def _values(values, k: int, name: str) -> np.ndarray:
    if np.shape(values) not in ((), (k,)):
        raise ValueError(f"{name} must be one number or one per row ({k}), got shape {np.shape(values)}")
    v = np.broadcast_to(real_array(values, name), (k,))
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite")
    return v


def _rhs(b, n: int) -> np.ndarray:
    v = real_array(b, "b")
    if v.shape != (n,):
        raise ValueError(f"b must have shape ({n},) to match A, got {v.shape}")
    return v.copy()


def dirichlet_rows(A, b, rows, values) -> tuple[sp.csr_array, np.ndarray]:
    """``A`` and ``b`` with the rows ``rows`` replaced by u_i = g_i (``values``: one number or
    one per row). Returns new arrays; the inputs are not changed."""
    A = _matrix(A)
    n = A.shape[0]
    r = _rows(rows, n)
    b = _rhs(b, n)
    b[r] = _values(values, len(r), "values")
    indptr, indices, data = _native.stack_rows(n, A.shape[1], [(r, None)], base=_arrays(A))
    return csr(indptr, indices, data, A.shape), b


def neumann_rows(A, b, rows, N, values) -> tuple[sp.csr_array, np.ndarray]:
    """``A`` and ``b`` with row ``rows[k]`` replaced by row ``k`` of ``N`` (for example
    :func:`normal_derivative` at those rows) and ``b[rows[k]] = values[k]``."""
    A, N = _matrix(A), _matrix(N, "N")
    n = A.shape[0]
    r = _rows(rows, n)
    if N.shape != (len(r), A.shape[1]):
        raise ValueError(
            f"N must have one row per listed row and A's columns: shape ({len(r)}, {A.shape[1]}), got {N.shape}"
        )
    b = _rhs(b, n)
    b[r] = _values(values, len(r), "values")
    indptr, indices, data = _native.stack_rows(n, A.shape[1], [(r, _arrays(N))], base=_arrays(A))
    return csr(indptr, indices, data, A.shape), b


def normal_derivative(asm: Assembly, rows, normals, degree: int) -> sp.csr_array:
    """The polynomial-reproducing derivative along ``normals`` (one unit vector per row, shape
    (k, d)) at the targets ``rows`` of ``asm``: one row each, exact for polynomials of
    ``degree``, one-sided wherever the neighbours are."""
    r = _rows(rows, asm.shape[0])
    nv = real_array(normals, "normals")
    if nv.shape != (len(r), asm.dim):
        raise ValueError(f"normals must have shape ({len(r)}, {asm.dim}), got {nv.shape}")
    lengths = np.linalg.norm(nv, axis=1)
    if np.any(np.abs(lengths - 1) > 1e-9):
        raise ValueError("normals must be unit vectors")
    return asm.reproducing(degree=check_degree(degree, 1), rows=r, directions=nv)


@dataclass(frozen=True)
class ClosedRows:
    """Neumann rows that carry the equation, closed by the condition (:func:`closed_neumann_rows`):
    ``rows`` (one per Neumann particle, on the particles' columns) and ``beta``, so that the
    system's value at row k is ``f_k - beta[k] g_k`` (:meth:`values`)."""

    rows: sp.csr_array
    beta: np.ndarray

    def values(self, rhs: np.ndarray, neumann_values: np.ndarray) -> np.ndarray:
        """The rows' values from the equation's right-hand side and the condition's values there."""
        return rhs - self.beta * neumann_values


def closed_neumann_rows(
    asm: Assembly, source_volumes, rows, normals, distances, coefficients, degree: int
) -> ClosedRows:
    """The equation at each Neumann particle, closed by its condition through a ghost point.

    ``asm`` is the Neumann rows' assembly: targets the particles ``rows`` (of its sources, whose
    volumes are ``source_volumes``), their pattern found or findable. Each row fits, on its
    neighbours and one ghost point ``distances[k]`` outside along its outward unit normal, both
    the equation's operator E (``coefficients``: a lap u + b . grad u + c u) and the normal
    derivative D, each reproducing polynomials of `degree`; the ghost's value, eliminated between
    the two, leaves ``(E_k - beta_k D_k) u = f_k - beta_k g_k`` with ``beta_k = E_kg / D_kg``.

    This is the equation collocated on the boundary (as RBF-FD does it with ghost nodes), with
    each ghost seen by its own row alone, so the system gains no unknown. A one-sided derivative
    row of high degree has tiny diagonals and near-null modes along the boundary that amplify
    its truncation error (docs/boundary.md); the closed row is as well conditioned as the
    interior's.
    """
    r = _rows(rows, len(source_volumes))
    k = len(r)
    nv = real_array(normals, "normals")
    if nv.shape != (k, asm.dim):
        raise ValueError(f"normals must have shape ({k}, {asm.dim}), got {nv.shape}")
    d = real_array(distances, "distances")
    if d.shape != (k,) or not np.all(d > 0):
        raise ValueError(f"distances must be {k} lengths > 0")
    asm.find_neighbours()
    indptr, indices = (np.asarray(a, dtype=np.int64) for a in _pattern_arrays(asm.pattern))
    n = asm.shape[1]
    # each row's own ghost, after its neighbours (the columns stay sorted)
    ghosts = n + np.arange(k, dtype=np.int64)
    pattern = (indptr + np.arange(k + 1, dtype=np.int64), np.insert(indices, indptr[1:], ghosts))
    targets = asm.targets.points.reshape(k, asm.dim)
    sources = np.vstack([asm.sources.points.reshape(n, asm.dim), targets + d[:, None] * nv])
    own_volumes = real_array(source_volumes, "source_volumes")
    volumes = np.concatenate([own_volumes, own_volumes[r]])  # a ghost has its particle's volume
    h = asm.h if asm.target_h is None else asm.target_h
    closed = Assembly(targets, None, asm.kernel, h, sources=sources, source_volumes=volumes, pattern=pattern)
    E, _ = equation_operator(closed, coefficients, "corrected", degree, 0.1)
    D = closed.reproducing(degree=check_degree(degree, 1), directions=nv)
    e_ghost, d_ghost = _column_values(E, ghosts), _column_values(D, ghosts)
    blind = np.abs(d_ghost) <= 1e-8 * np.asarray(abs(D).max(axis=1).todense()).ravel()
    if np.any(blind):
        j = int(np.flatnonzero(blind)[0])
        raise InsufficientNeighboursError(
            f"the normal derivative at Neumann particle {int(r[j])} does not see its ghost point: its neighbours "
            "leave the fit no room along the normal",
            int(r[j]),
        )
    beta = e_ghost / d_ghost
    R = sp.csr_array(sp.csr_array(E - sp.diags_array(beta) @ D)[:, :n])
    R.eliminate_zeros()
    return ClosedRows(R, beta)


def _pattern_arrays(pattern) -> tuple[np.ndarray, np.ndarray]:
    """(indptr, indices) of a pattern kept in Rust or given as arrays."""
    if isinstance(pattern, _native.Pattern):
        return np.array(pattern.indptr), np.array(pattern.indices)
    return pattern[0], pattern[1]


def _column_values(M: sp.csr_array, columns: np.ndarray) -> np.ndarray:
    """``M[k, columns[k]]`` for every row k (zero where the row has no such entry)."""
    return np.asarray(M[np.arange(M.shape[0]), columns]).ravel()


def system(
    n: int, equations: np.ndarray, L, rows: BoundaryRows, N, rhs: np.ndarray, neumann_values: np.ndarray | None = None
) -> tuple[sp.csr_array, np.ndarray]:
    """The system of `n` rows in one pass: row ``equations[k]`` is row k of ``L`` (the equation
    operator at those rows) with ``rhs`` there, the Neumann rows are ``N``'s (None when there
    are none) with the condition's values (or ``neumann_values``: closed rows' own) and the
    Dirichlet rows u_i = g_i."""
    blocks: list[tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray] | None]] = [
        (np.asarray(equations, dtype=np.int64), _arrays(_matrix(L, "L")))
    ]
    if len(rows.neumann):
        blocks.append((rows.neumann, _arrays(_matrix(N, "N"))))
    if len(rows.dirichlet):
        blocks.append((rows.dirichlet, None))
    indptr, indices, data = _native.stack_rows(n, L.shape[1], blocks)
    b = np.zeros(n)
    b[equations] = rhs[equations]
    b[rows.neumann] = rows.neumann_values if neumann_values is None else neumann_values
    b[rows.dirichlet] = rows.dirichlet_values
    return csr(indptr, indices, data, (n, L.shape[1])), b


@dataclass(frozen=True)
class Ghosts:
    """Mirror images: ``points`` (G, d), each the image of real particle ``source[g]`` with the
    value ``sign[g] u[source[g]] + offset[g]``."""

    points: np.ndarray
    source: np.ndarray
    sign: np.ndarray
    offset: np.ndarray

    def __len__(self) -> int:
        return len(self.source)


def mirror_ghosts(points: np.ndarray, domain, conditions: dict[str, Condition], reach: float) -> Ghosts:
    """Mirror images within `reach` of each wall of the box `domain` ([lo, hi] per axis),
    reflected axis by axis (corners twice), with the sign and offset each wall's condition
    gives."""
    dim = points.shape[1]
    pos = np.empty((0, dim))
    src = np.empty(0, dtype=np.int64)
    sign = np.empty(0)
    offset = np.empty(0)
    for axis in range(dim):
        # reflect the real particles and every ghost made so far across this axis's walls
        base_pos = np.vstack([points, pos])
        base_src = np.concatenate([np.arange(len(points)), src])
        base_sign = np.concatenate([np.ones(len(points)), sign])
        base_off = np.concatenate([np.zeros(len(points)), offset])
        new = []
        for hi in (0, 1):
            wall = domain[axis][hi]
            dist = (wall - base_pos[:, axis]) if hi else (base_pos[:, axis] - wall)
            near = (dist >= 0) & (dist < reach)
            if not np.any(near):
                continue
            cond = conditions[SIDES[axis][hi]]
            p = base_pos[near].copy()
            p[:, axis] = 2 * wall - p[:, axis]
            foot = base_pos[near].copy()
            foot[:, axis] = wall
            g = cond.at(foot)
            s, o = (-1.0, 2.0 * g) if cond.kind == "dirichlet" else (1.0, 2.0 * dist[near] * g)
            new.append((p, base_src[near], s * base_sign[near], s * base_off[near] + o))
        for p, sr, sg, of in new:
            pos, src = np.vstack([pos, p]), np.concatenate([src, sr])
            sign, offset = np.concatenate([sign, sg]), np.concatenate([offset, of])
    return Ghosts(pos, src.astype(np.int64), sign, offset)


def fold_ghosts(L, ghosts: Ghosts, n: int) -> tuple[sp.csr_array, np.ndarray]:
    """The operator ``L`` (columns: ``n`` particles, then the ghosts) with the ghost columns
    folded onto their sources, and the shift: the system is ``A u = rhs - shift``."""
    L = _matrix(L, "L")
    (indptr, indices, data), shift = _native.fold_ghosts(
        _arrays(L), L.shape[1], n, ghosts.source, np.ascontiguousarray(ghosts.sign), np.ascontiguousarray(ghosts.offset)
    )
    return csr(indptr, indices, data, (L.shape[0], n)), shift
