"""SPH particle operators assembled in Rust, returned as ``scipy.sparse.csr_array``.

Every function takes particle positions (shape (N,) in 1D or (N, d)), volumes V = m/rho
(shape (N,)), a kernel from :func:`sphkit.kernel` and the smoothing length ``h``, and returns
matrices acting on nodal values. Neighbours are all particles within ``kernel.support * h``.

Laplacian forms:

- ``"direct"``: sum_j V_j f_j lap W_ij, the paper's operator (W'' in 1D). Its rows do not sum to
  zero near boundaries, nor anywhere for kernels with an edge jump (w_eps): it is not consistent.
- ``"brookshaw"``: 2 sum_j V_j (f_i - f_j) (x_ij . grad W_ij) / (r_ij^2 + eta^2), eta = 0.1 h.
  Rows sum to zero; first-order accurate at best near boundaries and on irregular particles.
- ``"corrected"``: weights exact for every polynomial of degree <= ``degree`` (default 3) on any
  layout, boundary rows included: order ``degree - 1`` (2, 4, 6 for degree 3, 5, 7).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import _native
from ._validate import positive_scalar, real_array
from .kernels import Kernel

LAPLACIAN_FORMS = ("direct", "brookshaw", "corrected")
GRADIENT_FORMS = ("plain", "corrected")


def as_points(points, name: str = "points") -> np.ndarray:
    """Positions as a C-contiguous (N, d) float64 array, d in 1..3."""
    arr = real_array(points, name)
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1)
    if arr.ndim != 2 or not 1 <= arr.shape[1] <= 3:
        raise ValueError(f"{name} must have shape (N,) or (N, d) with d <= 3, got {np.shape(points)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite coordinates")
    return arr


def _volumes(volumes, n: int) -> np.ndarray:
    vol = real_array(volumes, "volumes")
    if vol.ndim == 0:
        vol = np.full(n, float(vol))
    if vol.shape != (n,):
        raise ValueError(f"volumes must have shape ({n},), got {vol.shape}")
    if not np.all(np.isfinite(vol) & (vol > 0)):
        raise ValueError("volumes must be finite and > 0")
    return vol


def _check_kernel(kernel, dim: int) -> Kernel:
    if not isinstance(kernel, Kernel):
        raise TypeError(f"kernel must be a sphkit.Kernel (from sphkit.kernel), got {type(kernel).__name__}")
    if kernel.dim != dim:
        raise ValueError(f"kernel is {kernel.dim}D but the points are {dim}D")
    return kernel


def neighbour_csr(targets: np.ndarray, sources: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(indptr, indices) of every source within `radius` of each target, sorted by index
    (the Rust cell list; targets that are the sources themselves are searched in one pass)."""
    search = _native.NeighbourSearch(sources, radius, include_self=True, periodic=None)
    indptr, indices, _ = search.neighbours() if targets is sources else search.query(targets)
    return indptr, indices


def _csr(triple, shape) -> sp.csr_array:
    data, indices, indptr = triple
    return sp.csr_array((data, indices, indptr), shape=shape)


class Assembly:
    """Validated inputs of one assembly: targets, sources with volumes, kernel, h, neighbours.

    Sources default to the targets; ghosts are appended as extra sources. The targets must be
    the first sources for the forms that put weight on the diagonal.
    """

    def __init__(self, points, volumes, kernel, h, *, sources=None, source_volumes=None):
        self.targets = as_points(points)
        self.sources = self.targets if sources is None else as_points(sources, "sources")
        n_src = self.sources.shape[0]
        self.volumes = _volumes(volumes if sources is None else source_volumes, n_src)
        self.dim = self.targets.shape[1]
        if self.sources.shape[1] != self.dim:
            raise ValueError("sources and points must have the same dimension")
        self.kernel = _check_kernel(kernel, self.dim)
        self.h = positive_scalar(h, "h")
        self.indptr, self.indices = neighbour_csr(self.targets, self.sources, self.kernel.support * self.h)
        self.shape = (self.targets.shape[0], n_src)

    def _args(self, targets=None, rows=None):
        indptr, indices = self.indptr, self.indices
        t = self.targets
        if rows is not None:
            rows = np.asarray(rows, dtype=np.int64)
            sub = sp.csr_array((np.ones(indices.size), indices, indptr), shape=self.shape)[rows]
            indptr, indices, t = sub.indptr.astype(np.int64), sub.indices.astype(np.int64), t[rows]
        return (t, self.sources, self.volumes, indptr, indices, self.kernel._native, self.h)

    def pairwise(self, form: str, eta: float = 0.1) -> list[sp.csr_array]:
        return [_csr(m, self.shape) for m in _native.assemble_pairwise(form, *self._args(), eta=eta)]

    def bonet_lok(self) -> list[sp.csr_array]:
        return self.pairwise("corrected_gradient")

    def reproducing(self, *, second=(0, 0, 0), first=(0, 0, 0), value=0.0, degree=3, rows=None):
        """Rows (all, or the listed targets) of the polynomial-reproducing functional."""
        args = self._args(rows=rows)
        try:
            data = _native.assemble_reproducing(
                *args, [float(v) for v in second], [float(v) for v in first], float(value), int(degree)
            )
        except _native.InsufficientNeighboursError as exc:
            if rows is None:
                raise
            # the core numbers the listed rows from 0: name the caller's particle instead
            local, _, rest = str(exc).removeprefix("particle ").partition(":")
            raise _native.InsufficientNeighboursError(f"particle {int(np.asarray(rows)[int(local)])}:{rest}") from None
        targets, _, _, indptr, indices = args[:5]
        return sp.csr_array((data, indices, indptr), shape=(targets.shape[0], self.shape[1]))


def _degree(degree) -> int:
    if isinstance(degree, bool) or not isinstance(degree, int | np.integer) or not 1 <= degree <= 12:
        raise ValueError(f"degree must be an integer in 1..12, got {degree!r}")
    return int(degree)


def interpolation(points, volumes, kernel, h, *, shepard: bool = False) -> sp.csr_array:
    """The SPH interpolant: (A f)_i = sum_j V_j f_j W(x_i - x_j, h); rows normalised if ``shepard``."""
    return Assembly(points, volumes, kernel, h).pairwise("shepard" if shepard else "interpolation")[0]


def gradient(points, volumes, kernel, h, *, form: str = "plain") -> list[sp.csr_array]:
    """One matrix per axis. ``"plain"``: sum_j V_j f_j grad W_ij; ``"corrected"``: Bonet & Lok
    (1999), sum_j V_j (f_j - f_i) M_i^-1 grad W_ij, exact for linear fields."""
    if form not in GRADIENT_FORMS:
        raise ValueError(f"form must be one of {GRADIENT_FORMS}, got {form!r}")
    asm = Assembly(points, volumes, kernel, h)
    return asm.pairwise("gradient") if form == "plain" else asm.bonet_lok()


def laplacian(points, volumes, kernel, h, *, form: str = "corrected", degree: int = 3, eta: float = 0.1):
    """The Laplacian in one of :data:`LAPLACIAN_FORMS` (see the module docs)."""
    if form not in LAPLACIAN_FORMS:
        raise ValueError(f"form must be one of {LAPLACIAN_FORMS}, got {form!r}")
    asm = Assembly(points, volumes, kernel, h)
    if form == "corrected":
        return asm.reproducing(second=(1.0, 1.0, 1.0), degree=_degree(degree))
    return asm.pairwise(form, eta=positive_scalar(eta, "eta"))[0]


def linear_operator(points, volumes, kernel, h, *, a=1.0, b=0.0, c=0.0, form="corrected", degree=3, eta=0.1):
    """a u'' + b u' + c u in 1D, a lap u + b . grad u + c u in 2D/3D (b a scalar or per-axis).

    Only the terms with non-zero coefficients are assembled. With ``form="corrected"`` the whole
    operator is one polynomial-reproducing functional; otherwise the Laplacian of ``form`` plus
    the plain gradient and the identity.
    """
    asm = Assembly(points, volumes, kernel, h)
    bvec = np.broadcast_to(np.asarray(b, dtype=float), (asm.dim,))
    if form == "corrected":
        first = np.zeros(3)
        first[: asm.dim] = bvec
        return asm.reproducing(second=(a, a, a), first=first, value=c, degree=_degree(degree))
    if form not in LAPLACIAN_FORMS:
        raise ValueError(f"form must be one of {LAPLACIAN_FORMS}, got {form!r}")
    out = sp.csr_array(asm.shape)
    if a != 0:
        out = out + a * asm.pairwise(form, eta=eta)[0]
    if np.any(bvec != 0):
        for axis, g in enumerate(asm.pairwise("gradient")):
            if bvec[axis] != 0:
                out = out + bvec[axis] * g
    if c != 0:
        out = out + c * sp.eye_array(*asm.shape, format="csr")
    return sp.csr_array(out)
