"""Residual damping: the remedy for the spurious growing and near-null modes of the corrected
Laplacian.

The corrected Laplacian of degree p has, on most kernels and h, a lattice symbol that is
positive at some frequencies (degree 5 and 7 everywhere in 1D; degree 3 in 1D from h = 3 dx;
the splines and the bump at degree 3 in 2D: :func:`sphkit.stencil_symbol`), and on jittered
particles modes the symbol cannot see. Such an operator has eigenvalues with a positive real part
(a time integration grows like exp(lambda t)) or near zero (a boundary value solve is then
poorly determined). The damping added to it is

    S = -R^T diag(gamma / dx_i^2) R,    R = I - P,

with row i of P the value at x_i of the weighted least-squares polynomial of degree p fitted to
the particles within rho = (p + 3) / 2 spacings of x_i (one ring more than the smallest
over-determined lattice stencil: the smaller one leaves jittered modes undamped), weighted by
Wendland C2 over 1.25 rho. R vanishes on every polynomial of degree p on any layout, walls
included, so S u = O(gamma dx^(p - 1)) for smooth u and the operator keeps its order; S is
symmetric negative semidefinite, and on a lattice its symbol is -gamma r(theta)^2 / dx^2 with
r(theta) ~ theta^(p + 1): it acts on the high frequencies only.

``gamma`` comes from the lattice symbols alone (:func:`damping_strength`): twice the largest
ratio s_L(theta) / r(theta)^2 where the Laplacian's symbol s_L is positive, and at least
:data:`GAMMA_FLOOR` (measured on eigenvalues of jittered particles, never on solve errors).

Cost: R^T R reaches p + 3 spacings, so the operator has up to twice the entries when 2 h < p + 3
spacings, and a sparse LU 40-60% more fill (2D, 41^2); one extra least-squares fit per particle.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.sparse as sp

from . import _native
from . import kernels as _kernels
from .errors import InsufficientNeighboursError
from .neighbour_search import FitNeighbourhoods
from .neighbour_search import fit_neighbourhoods as neighbour_fits
from .operators import reproducing_fit, widen_until_fit
from .symbol import lattice_symbol

#: the smallest gamma: below about 0.05, degree 7 at h = 5 dx on 30% jittered particles keeps
#: modes at +25..+35 (1D, n = 100); 0.25 times the safety factor 2 cleared every case measured
GAMMA_FLOOR = 0.25
SAFETY = 2.0
#: the least-squares weight's reach over the fit's radius: every particle in the fit weighs > 0
TAPER = 1.25
#: how many times a row's fit radius may grow, and by what factor each time
WIDENINGS = 12
WIDEN = 1.3
#: DAMPING choices of :class:`sphkit.bvp.Method`
DAMPING: tuple[str, ...] = ("auto", "none", "residual")


def fit_radius(degree: int) -> float:
    """rho, the radius in spacings of the least-squares fits of R: (degree + 3) / 2 (and a
    hundredth more, so that lattice particles at exactly that distance are in)."""
    return (degree + 3) / 2 + 0.01


def residual_matrix(
    points, volumes, degree: int, spacing, *, rows=None, periodic=None, neighbourhoods=None
) -> sp.csr_array:
    """R = I - P (see the module docs) on `points` (with `volumes`, the fits' weights) for
    `spacing` (one length, or one per particle), at every particle or at `rows` only (row k of
    the result is particle ``rows[k]``). A particle whose fit radius holds too few particles to
    determine the fit well (at walls and corners) gets a wider radius, step by step, so
    that every row annihilates the polynomials of `degree`. ``neighbourhoods`` (from
    :func:`fit_neighbourhoods`, for the same rows) are the fits' neighbours when a caller has
    found them (the pipeline's neighbours stage does); otherwise they are found here."""
    pts = np.asarray(points, dtype=float)
    pts = pts.reshape(len(pts), -1)
    n, dim = pts.shape
    targets = np.arange(n) if rows is None else np.asarray(rows, dtype=np.int64)
    vol = np.broadcast_to(np.asarray(volumes, dtype=float), (n,))
    if neighbourhoods is None:
        neighbourhoods = fit_neighbourhoods(pts, degree, spacing, rows=targets, periodic=periodic)
    kernel = _kernels.kernel("wendland_c2", dim)

    def fit(radius):
        pattern = neighbourhoods.within(radius)
        return reproducing_fit(
            pts[targets], pts, vol, kernel, TAPER * radius / kernel.support, pattern, degree, periodic=periodic
        )

    def wider(exc, radius):
        # a degenerate spread: that row and every row with no more neighbours, as far as the
        # neighbourhoods reach
        counts = np.diff(neighbourhoods.within(radius)[0])
        return (counts <= counts[exc.particle]) & (radius * WIDEN <= neighbourhoods.limit * (1 + 1e-12))

    P = widen_until_fit(fit, neighbourhoods.radius, wider, widen=WIDEN, widenings=WIDENINGS)
    if P is not None:
        return _identity_minus(P, targets)
    s = np.broadcast_to(np.asarray(spacing, dtype=float), (n,))[targets]
    raise InsufficientNeighboursError(
        f"residual damping: the degree-{degree} fits need {2 * math.comb(degree + dim, dim)} well-spread particles "
        f"within a radius of at most {(neighbourhoods.limit / s).max():.3g} spacings; lower the degree",
        None,
    )


def fit_neighbourhoods(points, degree: int, spacing, *, rows=None, periodic=None) -> FitNeighbourhoods:
    """The neighbours of the residual's fits at `rows` (every particle by default): within
    :func:`fit_radius` spacings, widened by :data:`WIDEN` up to :data:`WIDENINGS` times where
    fewer than twice the monomials of `degree` lie within it."""
    pts = np.asarray(points, dtype=float)
    pts = pts.reshape(len(pts), -1)
    n, dim = pts.shape
    targets = np.arange(n) if rows is None else np.asarray(rows, dtype=np.int64)
    s = np.broadcast_to(np.asarray(spacing, dtype=float), (n,))[targets]
    needed = 2 * math.comb(degree + dim, dim)
    try:
        return neighbour_fits(
            pts, pts[targets], fit_radius(degree) * s, needed, widen=WIDEN, widenings=WIDENINGS, periodic=periodic
        )
    except InsufficientNeighboursError as exc:
        raise InsufficientNeighboursError(
            f"residual damping: the degree-{degree} fits need {needed} particles within a radius of at most "
            f"{fit_radius(degree) * WIDEN**WIDENINGS:.3g} spacings; lower the degree",
            None if exc.particle is None else int(targets[exc.particle]),
        ) from None
    except MemoryError as exc:
        raise MemoryError(
            f"residual damping: the degree-{degree} fits' neighbour lists do not fit in the memory the process "
            f"has ({exc}); lower the degree, or solve with damping='none'"
        ) from None


def _identity_minus(P: sp.csr_array, targets: np.ndarray) -> sp.csr_array:
    """I - P, row k of I holding 1 at column ``targets[k]``: P's own pattern, which holds every
    row's own particle (the fits' searches include it), in canonical order, as scipy's
    subtraction would give it at a fifth of its cost."""
    own = P.indices == np.repeat(targets, np.diff(P.indptr))
    if np.count_nonzero(own) != len(targets):  # some row lacks its own particle, or holds it twice
        identity = sp.csr_array((np.ones(len(targets)), (np.arange(len(targets)), targets)), shape=P.shape)
        return sp.csr_array(identity - P)
    data = -P.data
    data[own] += 1.0
    R = sp.csr_array((data, P.indices.copy(), P.indptr.copy()), shape=P.shape)
    R.sort_indices()
    return R


def damping_strength(kernel, degree: int, hdx: float) -> float:
    """gamma for the corrected Laplacian of `degree` with `kernel` at h = `hdx` spacings:
    SAFETY x max(GAMMA_FLOOR, the largest s_L / r^2 where s_L > 0) on the lattice (computed
    once per kernel, degree and hdx)."""
    return _strength(kernel.name, kernel.dim, tuple(sorted(kernel._options.items())), int(degree), float(hdx))


@functools.lru_cache(maxsize=256)
def _strength(name: str, dim: int, options: tuple, degree: int, hdx: float) -> float:
    kernel = _kernels.kernel(name, dim, **dict(options))
    sym = lattice_symbol(kernel, degree, hdx)
    half = math.ceil(TAPER * fit_radius(degree)) + 2
    axis = np.arange(-half, half + 1, dtype=float)
    lattice = np.stack(np.meshgrid(*([axis] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    middle = len(lattice) // 2
    R = residual_matrix(lattice, 1.0, degree, 1.0, rows=[middle]).tocsr()
    grid = np.stack(np.meshgrid(*sym.theta, indexing="ij"), axis=-1)
    r = np.cos(grid @ (lattice[R.indices] - lattice[middle]).T) @ R.data
    positive = sym.values > 1e-12 * np.abs(sym.values).max()
    ratio = float(np.max(sym.values[positive] / np.maximum(r[positive] ** 2, 1e-300))) if positive.any() else 0.0
    return SAFETY * max(GAMMA_FLOOR, ratio)


def residual_damping(
    points,
    volumes,
    kernel,
    hdx: float,
    degree: int,
    spacing,
    *,
    gamma: float | None = None,
    periodic=None,
    neighbourhoods=None,
    rows=None,
    added_to: sp.csr_array | None = None,
    scale: float = 1.0,
) -> sp.csr_array:
    """S = -R^T diag(gamma / dx_i^2) R for the corrected Laplacian of `degree` with `kernel` at
    h = `hdx` spacings (module docs; `gamma` by :func:`damping_strength` unless given); add it
    to the Laplacian's rows (times its coefficient a). ``neighbourhoods``: as for
    :func:`residual_matrix`.

    With `rows`, S's rows `rows` only (row k is particle ``rows[k]``). With `added_to` (a
    matrix with one row per row of the result and at least as many columns as particles),
    ``added_to + scale * S`` is returned, summed in one pass without S held apart: the same
    entries as that sum, at a fraction of its peak memory."""
    if gamma is None:
        gamma = damping_strength(kernel, degree, hdx)
    R = residual_matrix(points, volumes, degree, spacing, periodic=periodic, neighbourhoods=neighbourhoods)
    n = R.shape[1]
    s = np.broadcast_to(np.asarray(spacing, dtype=float), (R.shape[0],))
    selected = None if rows is None else np.asarray(rows, dtype=np.int64)
    nrows = n if selected is None else len(selected)
    base = {}
    shape = (nrows, n)
    if added_to is not None:
        A = sp.csr_array(added_to)
        if A.shape[0] != nrows or A.shape[1] < n:
            raise ValueError(f"added_to must be {nrows} x (at least {n}), got {A.shape[0]} x {A.shape[1]}")
        base = {"base": (A.indptr.astype(np.int64), A.indices.astype(np.int64), A.data), "base_ncols": A.shape[1]}
        shape = A.shape
    indptr, indices, data = _native.weighted_gram(
        n,
        R.indptr.astype(np.int64),
        R.indices.astype(np.int64),
        R.data,
        -gamma / s**2,
        rows=selected,
        scale=float(scale),
        **base,
    )
    return sp.csr_array((data, indices, indptr), shape=shape)
