"""The symbol of an operator's lattice stencil: a von Neumann analysis of one row.

On a lattice of spacing dx every interior row of a Laplacian is the same stencil, weights w_j
at the offsets j (in spacings), and its action on the Fourier mode exp(i j . theta) is the
symbol ``S(theta) = dx^2 sum_j w_j cos(j . theta)`` (the stencil is symmetric, so the sine part
vanishes). The exact Laplacian's is ``-|theta|^2``: a second-derivative stencil must have
S <= 0 at every frequency, or the operator has modes that grow in time (``du/dt = L u``);
where S is about 0 away from theta = 0 (often at the checkerboard theta = pi) the operator
barely sees that mode, which shows as near-null eigenvalues and poorly determined boundary
value solves. The symbol is exact for lattices and cheap (one row); :func:`sphkit.spectrum`
covers any particles, walls included.

With a first-derivative term (``b``, as in ``a lap u + b . grad u + c u``) the stencil is not
symmetric and the symbol is complex, ``sum_j w_j exp(i j . theta)`` in lattice units (dx = 1); the
exact one is ``-a |theta|^2 + i b . theta + c``, and the condition becomes Re S <= max(c, 0), the
fastest growth the equation itself allows. The corrected form spreads ``c u`` over the stencil
(a least-squares value, not the particle's own), so at high frequencies its share of the symbol
is c times that interpolation's symbol; in lattice units c is c dx^2 of the physical problem.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import kernels as _kernels
from ._validate import choice, positive_scalar
from .operators import LAPLACIAN_FORMS, Assembly, Coefficients, equation_operator

#: the most lattice points one row's symbol may need
MAX_LATTICE = 2_000_000
#: frequencies per axis on [0, pi] by dimension
SAMPLES = {1: 1025, 2: 129, 3: 33}


@dataclass(frozen=True)
class Symbol:
    """The symbol ``values`` on the frequency grid ``theta`` (one array of frequencies per
    axis, [0, pi], or [-pi, pi] on every axis after the first for a complex symbol;
    ``values`` has one axis per dimension), its ``largest`` real part away from theta = 0
    (less max(c, 0)) and the frequency ``at`` which it is reached, its value at
    the checkerboard frequency (pi, ..., pi), and the stencil: ``offsets`` (in spacings) and
    ``weights`` (in lattice units, dx = 1)."""

    theta: tuple[np.ndarray, ...]
    values: np.ndarray
    largest: float
    at: tuple[float, ...]
    checkerboard: float
    offsets: np.ndarray
    weights: np.ndarray

    @property
    def weakest(self) -> float:
        """The smallest ``-Re S(theta) / |theta|^2`` over the high frequencies (some
        ``|theta_a| >= pi/2``): 1 for the exact Laplacian; near 0 where the stencil barely sees a mode (a
        near-null eigenvalue), negative where it amplifies one."""
        grid = np.stack(np.meshgrid(*self.theta, indexing="ij"), axis=-1)
        high = np.abs(grid).max(axis=-1) >= np.pi / 2
        return float(np.min(-np.real(self.values[high]) / np.sum(grid[high] ** 2, axis=-1)))

    @property
    def stable(self) -> bool:
        """Whether Re S <= max(c, 0) at every frequency (to round-off: 1e-12 of the largest ``|S|``)."""
        return self.largest <= 1e-12 * float(np.abs(self.values).max())


def stencil_symbol(
    kernel,
    degree: int = 3,
    hdx: float = 1.3,
    dim: int = 1,
    *,
    form: str = "corrected",
    a=1.0,
    b=0.0,
    c=0.0,
    **renamed,
) -> Symbol:
    """The symbol of ``a lap u + b . grad u + c u`` (by default the Laplacian) in `form`
    (degree `degree` for the corrected form) with `kernel` (a :class:`sphkit.Kernel` or a
    kernel name) at h = `hdx` spacings, on the lattice of `dim` dimensions, coefficients in
    lattice units (dx = 1); see the module docs."""
    if "h" in renamed:
        raise TypeError("stencil_symbol(h=...) is now stencil_symbol(hdx=...): h in particle spacings")
    if renamed:
        raise TypeError(f"stencil_symbol() got an unexpected keyword argument {next(iter(renamed))!r}")
    if isinstance(dim, bool) or dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    k = _kernels.kernel(kernel, dim) if isinstance(kernel, str) else kernel
    if not isinstance(k, _kernels.Kernel) or k.dim != dim:
        raise TypeError(f"kernel must be a kernel name or a {dim}D sphkit.Kernel, got {kernel!r}")
    form = choice(form, "form", LAPLACIAN_FORMS)
    h = positive_scalar(hdx, "hdx")  # a length on the unit lattice
    if dim * math.log(2 * k.support * h + 5) > math.log(MAX_LATTICE):
        raise ValueError(
            f"hdx = {h:g} needs a lattice of more than {MAX_LATTICE:.0e} points for its row: use hdx <= 50"
        )
    half = math.ceil(k.support * h) + 2  # every neighbour of the middle particle is interior
    axis = np.arange(-half, half + 1, dtype=float)
    points = np.stack(np.meshgrid(*([axis] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    middle = len(points) // 2
    asm = Assembly(points, np.ones(len(points)), k, h)
    coef = Coefficients.of(a, b, c, dim)
    row, _ = equation_operator(asm, coef, form, degree, 0.1, rows=[middle])
    row = row.tocsr()
    offsets = points[row.indices] - points[middle]
    weights = row.data.copy()
    skew = bool(np.any(coef.b != 0))
    # a symmetric stencil's symbol is even in every theta_a; a skew one is only conjugate-symmetric
    theta = tuple(
        np.linspace(-np.pi if skew and axis else 0.0, np.pi, (2 * SAMPLES[dim] - 1) if skew and axis else SAMPLES[dim])
        for axis in range(dim)
    )
    grid = np.stack(np.meshgrid(*theta, indexing="ij"), axis=-1)
    phase = grid @ offsets.T
    values = (np.exp(1j * phase) @ weights) if skew else (np.cos(phase) @ weights)
    away = np.real(values) - max(coef.c, 0.0)
    origin = tuple(int(np.argmin(np.abs(t))) for t in theta)
    away[origin] = -np.inf
    where = np.unravel_index(int(np.argmax(away)), away.shape)
    corner = complex(np.exp(1j * np.pi * offsets.sum(axis=1)) @ weights).real
    return Symbol(
        theta=theta,
        values=values,
        largest=float(away[where]),
        at=tuple(float(theta[a][i]) for a, i in enumerate(where)),
        checkerboard=corner,
        offsets=offsets,
        weights=weights,
    )


def lattice_symbol(kernel: _kernels.Kernel, degree: int, hdx: float) -> Symbol:
    """:func:`stencil_symbol` of the corrected Laplacian, computed once per kernel, degree and
    hdx (its arrays read-only): for the checks every solve makes."""
    return _cached(kernel.name, kernel.dim, tuple(sorted(kernel._options.items())), int(degree), float(hdx))


@functools.lru_cache(maxsize=256)
def _cached(name: str, dim: int, options: tuple, degree: int, hdx: float) -> Symbol:
    sym = stencil_symbol(_kernels.kernel(name, dim, **dict(options)), degree, hdx, dim)
    for array in (sym.values, sym.offsets, sym.weights, *sym.theta):
        array.flags.writeable = False
    return sym
