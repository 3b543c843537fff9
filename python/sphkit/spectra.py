"""Eigenvalues of assembled operators: the rightmost ones, the spectral radius, and from them
the largest stable explicit time step.

A boundary value solve never shows a mode that grows in time; a time integration of
``du/dt = A u`` does, like ``exp(lambda t)`` for every eigenvalue lambda with a positive real
part. :func:`spectrum` finds them. With ``constraints`` (the rows that hold a boundary
condition rather than the equation) it is the spectrum of the reduced operator
``K = A_EE - A_EC A_CC^-1 A_CE`` on the equation rows E: the operator a time integration
really steps, once the boundary values follow from the boundary rows (for Dirichlet rows,
``K`` is the interior block).

Up to :data:`DENSE_MAX` rows the spectrum is complete (LAPACK's dense eigenvalues). Beyond, it
is ARPACK's implicitly restarted Arnoldi (``scipy.sparse.linalg.eigs``): the ``k`` eigenvalues
of largest magnitude (the spectral radius, which bounds explicit steps) and, by shift-invert
with faer's sparse LU of ``A - sigma M`` (``M`` the identity on the equation rows, zero on the
constraints), the ``k`` nearest the shift ``sigma`` (default 0): the near-null and growing
modes of a diffusion operator; and the ``k`` of largest real part: a growing mode far from
both (an undamped high-order operator's) is found there, and when that search does not
converge ``rightmost_found`` is False: the spectrum cannot rule out a growing mode. Where the largest ones cluster so tightly that ARPACK does not
converge (a strong reaction term), it keeps those that did, or else Gershgorin's bound on the
equation rows, an upper bound on the radius (so a step limit that errs safe).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ._validate import real_array
from .errors import SingularSystemError
from .integrators import integrator
from .linalg import SINGULAR_CONDITION, factorise
from .linalg import solve as linear_solve

#: reduced operators up to this many rows get every eigenvalue (a dense eigensolve)
DENSE_MAX = 2000
#: an eigenvalue whose real part exceeds NEUTRAL x the spectral radius is a growing mode;
#: below it, round-off of a neutral or decaying one
NEUTRAL = 1e-9
#: ARPACK's restarts before it settles for the eigenvalues that converged
ARNOLDI_RESTARTS = 300
#: dense eigenproblems from this many rows (tens of milliseconds) run on a worker thread, so
#: that Ctrl-C stops the wait for them
DENSE_WORKER_MIN = 300


@dataclass(frozen=True)
class Spectrum:
    """The eigenvalues found (``eigenvalues``, sorted by real part, largest first; all of them
    when ``complete``), the spectral ``radius`` (largest magnitude), the ``algorithm`` ("dense" or
    "arnoldi") and the ``shift`` of the shift-invert search (None when dense)."""

    eigenvalues: np.ndarray
    radius: float
    complete: bool
    algorithm: str
    shift: float | None = None
    #: whether the rightmost eigenvalues were found (always, when complete): when False, the
    #: sparse search could not rule out a growing mode it did not find
    rightmost_found: bool = True

    def __str__(self) -> str:
        found = "every eigenvalue" if self.complete else f"{len(self.eigenvalues)} eigenvalues ({self.algorithm})"
        lam = self.rightmost
        lines = [
            f"spectrum: {found}, radius {self.radius:.4g}",
            f"  rightmost {lam.real:.4g}{lam.imag:+.3g}i; {len(self.growing)} growing",
            "  stable dt: " + ", ".join(f"{n} {self.stable_dt(n):.3g}" for n in ("forward_euler", "ssp_rk3", "rk4")),
        ]
        return "\n".join(lines)

    @property
    def rightmost(self) -> complex:
        """The eigenvalue with the largest real part."""
        return complex(self.eigenvalues[0])

    @property
    def growing(self) -> np.ndarray:
        """The eigenvalues whose real part is positive beyond round-off (NEUTRAL x radius):
        modes a time integration amplifies like exp(Re lambda t)."""
        return self.eigenvalues[self.eigenvalues.real > NEUTRAL * self.radius]

    def stable_dt(self, name: str) -> float:
        """The largest time step for which the integrator `name` (see
        :mod:`sphkit.integrators`) keeps every eigenvalue found, growing modes excepted, in
        its stability region (real parts within round-off of 0 count as 0); inf for the
        implicit integrators. Without a complete spectrum it rests on the eigenvalues found:
        those of largest magnitude bound it for diffusion operators."""
        scheme = integrator(name)
        if scheme.implicit:
            return float("inf")
        lam = self.eigenvalues[self.eigenvalues.real <= NEUTRAL * self.radius]
        lam = np.where(lam.real > 0, 1j * lam.imag, lam)
        real = lam[lam.imag == 0].real
        # on the negative real axis the limit is one number over |lambda|: the largest decides
        limit = scheme.largest_dt(-1.0) / -real.min() if real.size and real.min() < 0 else float("inf")
        complex_ = lam[lam.imag > 0]  # one of each conjugate pair: the regions are symmetric
        return float(min([limit, *(scheme.largest_dt(v) for v in complex_)]))


def _square(A, name: str = "A"):
    if sp.issparse(A):
        if A.dtype.kind not in "biuf":
            raise TypeError(f"{name} must be a matrix of real numbers, got dtype {A.dtype}")
        A = sp.csr_array(A, dtype=float)
    else:
        A = real_array(A, name)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"{name} must be a square matrix, got shape {A.shape}")
    data = A.data if sp.issparse(A) else A
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{name} has non-finite entries")
    return A


def _split(n: int, constraints) -> tuple[np.ndarray, np.ndarray]:
    if constraints is None:
        return np.arange(n), np.empty(0, dtype=np.int64)
    c = np.asarray(constraints)
    if c.dtype == bool or not np.issubdtype(c.dtype, np.integer):
        raise TypeError(f"constraints must be integer row indices, got dtype {c.dtype}")
    c = np.unique(c.astype(np.int64))
    if c.size and (c[0] < 0 or c[-1] >= n):
        raise ValueError(f"constraints must be rows in 0..{n - 1}")
    keep = np.ones(n, dtype=bool)
    keep[c] = False
    if not keep.any():
        raise ValueError("constraints cover every row: no equation row is left")
    return np.flatnonzero(keep), c


def spectrum(A, *, constraints=None, k: int = 6, shift: float | None = None, dense_max: int = DENSE_MAX) -> Spectrum:
    """The eigenvalues of ``A`` (a square scipy.sparse matrix or dense array), or with
    ``constraints`` (row indices) of the reduced operator on the other rows (see the module
    docs): every eigenvalue when the reduced size is at most ``dense_max``, else the ``k`` of
    largest magnitude and the ``k`` nearest ``shift`` (default 0). Raises ValueError for a
    non-square or non-finite matrix and :class:`sphkit.SingularSystemError` when the
    constraint block ``A_CC`` is singular."""
    A = _square(A)
    n = A.shape[0]
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise ValueError(f"k must be a positive integer, got {k!r}")
    equations, fixed = _split(n, constraints)
    m = len(equations)
    if m <= dense_max:
        return _sorted(_dense_eigenvalues(_reduced_dense(A, equations, fixed)), complete=True, algorithm="dense")
    k = min(int(k), m - 2)
    if shift is not None:
        return _arnoldi(A, equations, fixed, k, float(shift))
    try:
        return _arnoldi(A, equations, fixed, k, 0.0)
    except SingularSystemError:  # a null space (pure Neumann): look just right of it instead
        return _arnoldi(A, equations, fixed, k, None)


def _dense_eigenvalues(K: np.ndarray) -> np.ndarray:
    """Every eigenvalue of `K`: LAPACK's through numpy, which lets go of the GIL (scipy's keeps
    it, and a signal waits for the whole call). From :data:`DENSE_WORKER_MIN` rows the call runs
    on a worker thread that this one waits for in short steps, so Ctrl-C ends the wait with
    KeyboardInterrupt at once; the worker then finishes its call and its result is dropped.
    Where no thread can be started, the call runs here."""
    if K.shape[0] < DENSE_WORKER_MIN:
        return np.linalg.eigvals(K)
    outcome: dict[str, object] = {}
    done = threading.Event()

    def work() -> None:
        try:
            outcome["eigenvalues"] = np.linalg.eigvals(K)
        except BaseException as exc:  # handed to the waiting thread, which raises it
            outcome["error"] = exc
        finally:
            done.set()

    worker = threading.Thread(target=work, name="sphkit-eigenvalues")
    try:
        worker.start()
    except RuntimeError:  # no thread to be had (address space or thread limit)
        return np.linalg.eigvals(K)
    # an event, not join(): a join that KeyboardInterrupt cuts short can leave the thread's
    # state so that the interpreter's exit waits for it forever
    while not done.wait(0.05):
        pass
    if "error" in outcome:
        raise outcome["error"]  # type: ignore[misc]
    return outcome["eigenvalues"]  # type: ignore[return-value]


def _reduced_dense(A, equations, fixed) -> np.ndarray:
    """K = A_EE - A_EC A_CC^-1 A_CE as a dense array."""
    dense = A.toarray() if sp.issparse(A) else A
    K = dense[np.ix_(equations, equations)]
    if fixed.size:
        try:
            coupled = linear_solve(dense[np.ix_(fixed, fixed)], dense[np.ix_(fixed, equations)]).u
        except SingularSystemError as exc:
            raise SingularSystemError(f"the constraint rows' block A_CC is singular ({exc})") from None
        with np.errstate(over="ignore", invalid="ignore"):
            K = K - dense[np.ix_(equations, fixed)] @ coupled
        if not np.all(np.isfinite(K)):
            raise ValueError("A: the reduced operator A_EE - A_EC A_CC^-1 A_CE overflows; scale A to moderate entries")
    return K


def _sorted(
    lam: np.ndarray, *, complete: bool, algorithm: str, shift: float | None = None, rightmost_found: bool = True
) -> Spectrum:
    lam = np.asarray(lam, dtype=complex)
    order = np.lexsort((-lam.imag, -lam.real))
    radius = float(np.abs(lam).max()) if lam.size else 0.0
    return Spectrum(lam[order], radius, complete, algorithm, shift, rightmost_found)


def _eigs(op, k: int, v0: np.ndarray, which: str = "LM") -> np.ndarray:
    """ARPACK's k eigenvalues of `op` of largest magnitude (or, `which` = "LR", largest real
    part), or those that converged when not all did (clustered eigenvalues)."""
    m = op.shape[0]
    try:
        return spla.eigs(
            op,
            k=k,
            which=which,
            v0=v0,
            ncv=min(m, max(2 * k + 1, 30)),
            maxiter=ARNOLDI_RESTARTS,
            return_eigenvectors=False,
            tol=1e-8,
        )
    except spla.ArpackNoConvergence as exc:
        return np.asarray(exc.eigenvalues, dtype=complex)


def _arnoldi(A, equations, fixed, k: int, shift: float | None) -> Spectrum:
    """The k of largest magnitude, and by shift-invert the k nearest `shift` (None: a
    thousandth of the spectral radius right of 0)."""
    A = sp.csr_array(A)
    m = len(equations)
    A_EE = A[equations][:, equations]
    if fixed.size:
        A_EC, A_CE = A[equations][:, fixed], A[fixed][:, equations]
        lu_CC = factorise(A[fixed][:, fixed])

        def apply(v):
            return A_EE @ v - A_EC @ lu_CC.solve(A_CE @ v)
    else:

        def apply(v):
            return A_EE @ v

    K = spla.LinearOperator((m, m), matvec=apply, dtype=float)
    v0 = np.random.default_rng(0).standard_normal(m)  # a fixed start: the same answer every run
    largest = _eigs(K, k, v0)
    if largest.size == 0:  # clustered extremes (a strong reaction term): Gershgorin's bound instead
        largest = np.array([-float(abs(A_EE).sum(axis=1).max())], dtype=complex)
    if shift is None:
        shift = 1e-3 * float(np.abs(largest).max())
    # shift-invert on the pencil (A, M): (A - sigma M) x = M v gives x_E = (K - sigma)^-1 v_E
    mass = np.zeros(A.shape[0])
    mass[equations] = 1.0
    pencil = sp.csr_array(A - shift * sp.diags_array(mass))
    lu = factorise(pencil)
    if not lu.condition() < SINGULAR_CONDITION:
        raise SingularSystemError(f"A - {shift:g} M is singular: pass another shift")

    def inverse(v):
        rhs = np.zeros(A.shape[0])
        rhs[equations] = v
        return lu.solve(rhs)[equations]

    inv = spla.LinearOperator((m, m), matvec=inverse, dtype=float)
    mu = _eigs(inv, k, v0)
    nearest = shift + 1 / mu[mu != 0]
    # A growing mode far from the shift and from the largest magnitudes (an undamped high-order
    # operator's, at a thousandth of the radius) is neither group: ask for the rightmost. When
    # they do not converge, no eigenvalue found can rule one out, and the spectrum says so.
    rightmost = _eigs(K, min(k, m - 2), v0, which="LR")
    found = np.concatenate([largest, nearest, rightmost])
    return _sorted(found, complete=False, algorithm="arnoldi", shift=shift, rightmost_found=rightmost.size > 0)
