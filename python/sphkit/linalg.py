"""Linear solves ``A u = b`` in Rust: faer's sparse LU, sparse Cholesky and dense LU, a band LU
for 1D operators, and preconditioned Krylov methods (GMRES, BiCGStab, CG) with smoothed-aggregation
multigrid for the systems a factorisation cannot reach.

``A`` is a scipy.sparse matrix or array in any format, or a dense 2-D array; ``b`` has shape
``(n,)`` or ``(n, k)``. Every solve reports the normwise backward error
``||b - A u||_inf / (||A||_inf ||u||_inf + ||b||_inf)`` (about machine epsilon for a stable
solve, whatever the conditioning) and an estimate of the 1-norm condition number
``||A||_1 ||A^-1||_1`` (Hager 1984, Higham 1988: a lower bound, usually within a factor of 3),
so the relative error of ``u`` is bounded by roughly ``condition * backward_error``.

A singular system (structurally singular, a zero pivot, a non-finite solution, or a condition
estimate above :data:`SINGULAR_CONDITION`, ``1/eps``) raises :class:`sphkit.SingularSystemError`,
never returns inf/NaN. Condition estimates above :data:`CONDITION_WARNING` (1e12) deserve a
warning: the pipeline (:mod:`sphkit.bvp`) reports one.

========== =================================================================================
solver     what it does
========== =================================================================================
auto       ``dense_lu`` for n <= ``DENSE_MAX_N`` (64); ``band_lu`` when the entries lie in a
           band whose storage is within a few times the matrix's own (1D operators on sorted
           particles); ``gmres`` with ``amg`` for other sparse systems from
           ``ITERATIVE_MIN_N`` (500) unknowns, the measured crossover; ``sparse_lu`` below
           it. :func:`choose_solver` tells which. When GMRES does not converge, ``sparse_lu``
           takes over only if :func:`predict_factorisation` puts it within
           :data:`AUTO_FACTORISATION_SECONDS` and the memory the process has; otherwise
           :class:`sphkit.ConvergenceError` says what was tried and what to change
sparse_lu  faer sparse LU with partial pivoting, column ordering from ``ordering``
band_lu    band LU with partial pivoting (LAPACK's ``dgbtrf`` algorithm), work n kl (kl + ku)
dense_lu   faer dense LU with partial pivoting
cholesky   faer sparse Cholesky, AMD ordering; A must be symmetric positive definite
gmres      restarted GMRES (``restart`` basis vectors), right-preconditioned: any non-singular A
bicgstab   BiCGStab, right-preconditioned: non-symmetric A in constant memory
cg         conjugate gradients: A and the preconditioner symmetric positive definite
========== =================================================================================

The Krylov methods stop when the true residual ``||b - A u||_2 <= rtol ||b||_2``; one that does not
get there within ``maxiter`` iterations raises :class:`sphkit.ConvergenceError` (never an
unconverged answer). ``preconditioner`` is one of :data:`PRECONDITIONERS`: ``"amg"`` (one V-cycle of
smoothed-aggregation multigrid, built in Rust; the default), ``"ilu0"``, ``"jacobi"`` or
``"none"``. The multigrid's finest ``smoother`` is one of :data:`AMG_SMOOTHERS`: ``"auto"``
(Gauss-Seidel, switched to block ILU(0) once its convergence rate projects past
``ESCALATE_BEYOND`` iterations), ``"gauss_seidel"`` or ``"ilu0"``. Their solutions report the
iterations, the residual history, the relative residual and the backward error; the condition number is not estimated (``condition`` is NaN: an estimate
would need solves with the inverse). Results are the same bits on any number of threads, and
Ctrl-C ends a long iterative solve within about 0.1 s of an iteration.

``equilibrate=True`` scales each row and its right-hand side by the inverse of the row's largest
entry before factorising: the same solution, and the condition estimate and backward error are
those of the scaled system (a zero row is a :class:`sphkit.SingularSystemError` naming it).

The sparse LU factorises ``P A Q = L U``; ``ordering`` chooses the column permutation ``Q``,
which decides the fill (partial pivoting keeps it within the Cholesky factor of
``Q^T A^T A Q``):

========== =================================================================================
ordering   columns in the order
========== =================================================================================
auto       ``natural`` when ``A`` is banded (every entry within max(8, 2 x the longest
           column) of the diagonal), else ``colamd``: the pattern alone tells nothing better
colamd     faer's COLAMD (approximate minimum degree on ``A^T A``, from the pattern)
amd        faer's AMD on the pattern of ``A + A^T`` (the Cholesky ordering): 0.5-0.9x COLAMD's
           time below ~5,000 unknowns on SPH patterns, 3.5x at 19,000 (faer's LU stores the
           ``A^T A`` bound, which AMD does not minimise), so ``auto`` keeps COLAMD
natural    as given: right for band matrices (1D operators on sorted particles)
array      an explicit permutation of ``0..n-1`` (integers): ``ordering[k]`` is the column
           eliminated ``k``-th, e.g. :func:`sphkit.nested_dissection` of the particles
========== =================================================================================

Other solvers ignore ``ordering`` (an explicit permutation is still checked). ``solve`` also
takes a function returning one of these, called only when a direct solver runs: an ordering
that costs time to compute (the particles' nested dissection) is then not computed for an
iterative solve.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from . import _native
from ._validate import choice, real_array
from .errors import ConvergenceError, SingularSystemError

#: the direct solvers (``"auto"`` among them)
DIRECT_SOLVERS: tuple[str, ...] = tuple(_native.SOLVE_METHODS)
#: the iterative solvers
KRYLOV_SOLVERS: tuple[str, ...] = tuple(_native.KRYLOV_METHODS)
#: every ``solver`` of :func:`solve`
SOLVERS: tuple[str, ...] = DIRECT_SOLVERS + KRYLOV_SOLVERS
#: the preconditioners of the iterative methods
PRECONDITIONERS: tuple[str, ...] = tuple(_native.PRECONDITIONERS)
#: the multigrid's finest-level smoothers
AMG_SMOOTHERS: tuple[str, ...] = tuple(_native.AMG_SMOOTHERS)
#: under ``smoother="auto"``, Gauss-Seidel is kept while GMRES's rate projects convergence within
#: this many iterations
ESCALATE_BEYOND: int = int(_native.ESCALATE_BEYOND)
#: ``auto`` factorises a system GMRES could not solve only when the factorisation is predicted to
#: take at most this many seconds (and to fit in memory)
AUTO_FACTORISATION_SECONDS: float = 60.0
#: the sparse LU's time model: ``flops / LU_FLOP_RATE + entries * LU_ENTRY_SECONDS`` with faer's
#: predicted flops and entries of ``L + U``. Fitted to eight 2D and 3D particle operators (4,000 to
#: 22,500 unknowns, nested dissection) on a 2-core AMD EPYC, where it came within 0.7-1.4x of the
#: measured factorisation
LU_FLOP_RATE: float = 8e9
LU_ENTRY_SECONDS: float = 4e-8
DENSE_MAX_N: int = int(_native.DENSE_MAX_N)
#: from this many unknowns ``auto`` solves a sparse (non-band) system with GMRES and multigrid
ITERATIVE_MIN_N: int = int(_native.ITERATIVE_MIN_N)
#: under "auto", the most iterations GMRES gets before the sparse LU takes over; fewer on small
#: systems (:func:`auto_maxiter`), and GMRES gives up as soon as its residual's rate projects
#: past them. GMRES with multigrid converges in 10-17 on the systems it suits best (narrow
#: stencils, degree 7), 43-75 on wide degree-3 stencils (where it still beats the LU from a few
#: thousand unknowns) and 124-161 or not at all on the undamped degree-5 Laplacian at the
#: sweep's h, 3.5-4.8x slower than the LU at 576-2401 unknowns (docs/solve.md)
AUTO_MAXITER: int = 200
#: ... and at least this many
AUTO_MIN_MAXITER: int = 60
#: condition estimates above this make a solve a SingularSystemError (the solve layer's one threshold)
SINGULAR_CONDITION: float = float(_native.SINGULAR_CONDITION)
#: condition estimates above this deserve a warning
CONDITION_WARNING: float = float(_native.CONDITION_WARNING)
LU_KERNELS: tuple[str, ...] = ("auto", "simplicial", "supernodal")
ORDERINGS: tuple[str, ...] = tuple(_native.ORDERINGS)
#: the column ordering a solve or factorisation reports when ``ordering`` was a permutation
#: array (or a function returning one)
GIVEN_ORDERING = "given permutation"


def _ordering_used(native: str) -> str:
    """The ordering the native layer reports, with its "permutation" named as the given one."""
    return GIVEN_ORDERING if native == "permutation" else native


@dataclass(frozen=True)
class Solution:
    """The result of :func:`sphkit.solve`.

    Attributes: ``u``, the solution (shape of ``b``); ``backward_error``, the normwise backward
    error (worst column); ``condition``, the 1-norm condition estimate (NaN for the iterative
    methods, which do not estimate it); ``solver``, the solver actually used (never ``"auto"``);
    ``times``, seconds per stage (direct: ``factorisation``, which includes the CSR to CSC
    conversion and the ordering, ``solve``, ``condition``, ``backward_error``; iterative:
    ``setup``, the preconditioner, and ``solve``); ``ordering``, the sparse LU's column ordering:
    the name given (``"amd"``, ``"colamd"`` or ``"natural"``), the one ``"auto"`` chose
    (``"natural"`` or ``"colamd"``), ``"given permutation"`` (:data:`GIVEN_ORDERING`) when
    ``ordering`` was a permutation array or a function returning one, and ``""`` for the other
    methods, which have no column ordering.

    Iterative methods also fill ``iterations`` (the most any column of ``b`` took),
    ``residual_history`` (``||r_k|| / ||b||`` after each iteration, starting with ``k = 0``: an
    array, or a list of arrays for ``b`` of shape (n, k)), ``relative_residual`` (the true
    ``||b - A u||_2 / ||b||_2``, worst column), ``preconditioner`` and ``levels`` (of the
    multigrid hierarchy; 0 without one), ``smoother`` (the multigrid's finest smoother at the
    end, ``""`` without multigrid) and ``escalated_after`` (the iterations after which it
    switched to block ILU(0); None if it did not). For direct methods ``iterations`` and ``levels`` are 0,
    ``residual_history`` is None, ``relative_residual`` NaN and ``preconditioner`` ``""``.
    ``converged`` is always True: a solve that does not converge raises instead, except under
    ``solver="auto"``, which then factorises with ``sparse_lu`` when the factorisation is
    predicted affordable (as when the preconditioner meets a zero diagonal) and says why in
    ``fallback`` (``""`` otherwise); ``fallback_kind``
    is ``"slow"`` when GMRES gave up early because its rate projected past
    :func:`auto_maxiter` (auto's choice, not a failure), ``"failed"`` when it did not converge
    within them or could not be preconditioned, ``""`` without a fallback.
    """

    u: np.ndarray
    backward_error: float
    condition: float
    solver: str
    times: dict[str, float] = field(default_factory=dict)
    ordering: str = ""
    iterations: int = 0
    residual_history: np.ndarray | list[np.ndarray] | None = None
    relative_residual: float = float("nan")
    converged: bool = True
    preconditioner: str = ""
    levels: int = 0
    smoother: str = ""
    escalated_after: int | None = None
    fallback: str = ""
    fallback_kind: str = ""


def _ordering(ordering, n: int) -> dict:
    """The ``ordering`` argument as keyword arguments of the native calls (name or int64 array)."""
    if isinstance(ordering, str):
        return {"ordering": choice(ordering, "ordering", ORDERINGS)}
    arr = np.asarray(ordering)
    if arr.dtype == object or arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(
            f"ordering must be one of {list(ORDERINGS)} or an array of integers (a permutation), got dtype {arr.dtype}"
        )
    if arr.ndim != 1:
        raise ValueError(f"ordering must be a 1-D permutation of 0..{n - 1}, got shape {arr.shape}")
    if arr.size != n:
        raise ValueError(f"ordering must have one entry per column of A (n = {n}), got {arr.size}")
    if arr.size and (arr.min() < 0 or arr.max() >= n):
        raise ValueError(f"ordering must hold the integers 0..{n - 1}, got values in [{arr.min()}, {arr.max()}]")
    perm = np.ascontiguousarray(arr, dtype=np.int64)  # in range, so exact (also from uint64)
    if np.bincount(perm, minlength=n).max(initial=0) > 1:
        raise ValueError("ordering must be a permutation: some column appears twice")
    return {"permutation": perm}


def _as_csr(A, name: str = "A"):
    """(n, int64 indptr, int64 indices, float64 data) of a square real matrix ``A``, called `name`
    in errors (the values are checked in Rust: every entry finite)."""
    if sp.issparse(A):
        if A.ndim != 2:
            raise ValueError(f"{name} must be 2-D, got {A.ndim}-D")
        if A.shape[0] != A.shape[1]:
            raise ValueError(f"{name} must be square, got shape {A.shape}")
        if A.dtype.kind not in "iuf":
            raise TypeError(f"{name} must be an array of real numbers, got dtype {A.dtype}")
        csr = A if A.format == "csr" else sp.csr_array(A)
    elif isinstance(A, np.ndarray | list | tuple) or hasattr(A, "__array__"):
        arr = real_array(A, name)
        if arr.ndim != 2:
            raise ValueError(f"{name} must be a 2-D array or a scipy.sparse matrix, got {arr.ndim}-D")
        if arr.shape[0] != arr.shape[1]:
            raise ValueError(f"{name} must be square, got shape {arr.shape}")
        if not np.isfinite(arr).all():  # a dense NaN would vanish from the sparse pattern
            raise ValueError(f"{name} has non-finite entries (inf or NaN)")
        csr = sp.csr_array(arr)
    else:
        raise TypeError(f"{name} must be a scipy.sparse matrix or a 2-D array, got {type(A).__name__}")
    n = csr.shape[0]
    if n == 0:
        raise ValueError(f"{name} must have at least one row")
    indptr = np.ascontiguousarray(csr.indptr, dtype=np.int64)
    indices = np.ascontiguousarray(csr.indices, dtype=np.int64)
    return n, indptr, indices, np.ascontiguousarray(csr.data, dtype=np.float64)


def _as_rhs(b, n: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """``b`` as a C-contiguous (k, n) array (the column-major (n, k) Rust takes), and its shape."""
    arr = real_array(b, "b")
    if arr.ndim not in (1, 2):
        raise ValueError(f"b must have shape (n,) or (n, k), got {arr.shape}")
    if arr.shape[0] != n:
        raise ValueError(f"b must have {n} rows to match A, got shape {arr.shape}")
    if arr.ndim == 2 and arr.shape[1] == 0:
        raise ValueError("b must have at least one column")
    if not np.isfinite(arr).all():
        raise ValueError("b has non-finite entries (inf or NaN)")
    cols = arr.reshape(1, n) if arr.ndim == 1 else np.ascontiguousarray(arr.T)
    return cols, arr.shape


def solve(
    A,
    b,
    *,
    solver: str = "auto",
    ordering="auto",
    equilibrate: bool = False,
    preconditioner: str = "amg",
    rtol: float = 1e-10,
    maxiter: int = 1000,
    restart: int = 40,
    smoother: str = "auto",
    preconditioner_matrix=None,
    sweeps: int = 1,
    cycles: int = 1,
    **renamed,
) -> Solution:
    """Solve ``A u = b`` and report the backward error, the condition estimate (direct methods)
    or the iterations and residuals (iterative methods), and the times.

    ``solver`` is one of :data:`SOLVERS` and ``ordering`` one of :data:`ORDERINGS`, a
    permutation array, or a function returning one, called only when the sparse LU runs
    (direct methods; see the module docs); ``equilibrate`` scales the rows first. Under
    ``"auto"`` an iterative solve that does not converge (or whose preconditioner meets a zero
    diagonal) within :func:`auto_maxiter` iterations (or ``maxiter``, if fewer), or whose
    residual's rate projects past them, is retried with ``sparse_lu`` if the factorisation is
    predicted to take at most :data:`AUTO_FACTORISATION_SECONDS` and to fit in memory
    (:func:`predict_factorisation`), and is a :class:`sphkit.ConvergenceError` naming both
    otherwise. ``preconditioner`` (one of :data:`PRECONDITIONERS`), ``rtol`` (relative residual
    in (0, 1)), ``maxiter``, ``restart`` (GMRES basis size) and ``smoother`` (one of
    :data:`AMG_SMOOTHERS`, for ``preconditioner="amg"``) apply to the iterative methods.
    ``preconditioner_matrix`` (a sparse or dense matrix of ``A``'s shape; None: ``A``) is the
    matrix the preconditioner is built from, while the Krylov method solves with ``A``: a
    low-order operator on the same particles preconditions a high-order one whose own multigrid
    does not converge (docs/solve.md); with ``equilibrate=True`` its rows are scaled by ``A``'s
    row scales. ``sweeps`` (smoothing sweeps before and after each coarse correction) and
    ``cycles`` (V-cycles per application, each on the residual the last left) set the
    multigrid's work per iteration. The direct solvers ignore these (they are still checked).
    Raises ValueError/TypeError for bad input (naming the argument), ValueError for
    ``solver="cholesky"`` on a matrix that is not symmetric positive definite,
    :class:`sphkit.SingularSystemError` for a singular system (or a zero diagonal the
    preconditioner divides by), :class:`sphkit.ConvergenceError` for an iterative solve that
    does not converge and MemoryError when the factors do not fit.
    """
    _refuse_renamed("solve", renamed)
    method = choice(solver, "solver", SOLVERS)
    if not isinstance(equilibrate, bool | np.bool_):
        raise TypeError(f"equilibrate must be a bool, got {type(equilibrate).__name__}")
    csr = _as_csr(A)
    surrogate = None if preconditioner_matrix is None else _preconditioner_csr(preconditioner_matrix, csr[0])
    work = (_count(sweeps, "sweeps"), _count(cycles, "cycles"))
    auto = method == "auto"
    if auto:
        method = _native.choose_method(*csr)
    fallback = kind = ""
    if method in KRYLOV_SOLVERS:
        try:
            cap = min(maxiter, auto_maxiter(csr[0])) if auto and isinstance(maxiter, int) else maxiter
            return _solve_iterative(
                csr, b, method, preconditioner, rtol, cap, restart, bool(equilibrate), auto, smoother, surrogate, work
            )
        except (ConvergenceError, SingularSystemError) as exc:
            if not auto:
                raise
            if isinstance(exc, ConvergenceError) and exc.iterations < cap:
                kind, why = "slow", f"would take more than its {cap} iterations"
            else:
                kind = "failed"
                why = "did not converge" if isinstance(exc, ConvergenceError) else "could not be preconditioned"
            tried = f"{method} {why} ({exc})"
            order = _ordering(ordering() if callable(ordering) else ordering, csr[0])
            cost = _predict(csr, order)
            if not cost.affordable:
                raise ConvergenceError(
                    f"{tried}; a sparse LU is predicted to take {cost.describe()}, beyond what solver='auto' "
                    f"factorises ({AUTO_FACTORISATION_SECONDS:g} s and the memory the process has): ask for it with "
                    "solver='sparse_lu', or make the system easier for the iterative solve (for a particle "
                    "operator: damping='residual', a smaller h or a lower degree)",
                    getattr(exc, "iterations", 0),
                    getattr(exc, "relative_residual", float("nan")),
                ) from None
            fallback = f"{tried}; solved with sparse_lu instead (predicted {cost.describe()})"
            method = "sparse_lu"
            ordering = order.get("permutation", order.get("ordering"))
    n, indptr, indices, data = csr
    order = _ordering(ordering() if callable(ordering) else ordering, n)
    cols, shape = _as_rhs(b, n)
    try:
        options = _native.SolveOptions(lu=_native.LuOptions(**order), equilibrate=bool(equilibrate))
        report = _native.solve(n, (indptr, indices, data), cols, method, options)
    except SingularSystemError as exc:
        raise SingularSystemError(f"{exc}{_scale_hint(data)}") from None
    return Solution(
        u=_columns_back(report.x, shape),
        backward_error=float(report.backward_error),
        condition=float(report.condition),
        solver=report.method,
        times=dict(report.times),
        ordering=_ordering_used(report.ordering),
        fallback=fallback,
        fallback_kind=kind,
    )


def _refuse_renamed(function: str, given: dict) -> None:
    """TypeError for keyword arguments `function` does not take, naming the new spelling of a
    renamed one."""
    for name in given:
        if name == "method":
            raise TypeError(f"{function}(method=...) is now {function}(solver=...): 'method' names a Method")
        raise TypeError(f"{function}() got an unexpected keyword argument {name!r}")


#: entries all below this are subnormal-scale: a factorisation flushes their pivots to zero
TINY_SCALE = 1e-290


def _scale_hint(data: np.ndarray) -> str:
    """What to add to a singular-system message when the matrix is only tiny, not singular."""
    largest = float(np.abs(data).max()) if data.size else 0.0
    if 0 < largest < TINY_SCALE:
        return (
            f"; but every entry is tiny (largest {largest:.3g}, near float64's subnormal range, where pivots lose "
            "their digits and 1 / entry overflows): multiply A and b by a large power of two (2**600, say) first"
        )
    return ""


def _columns_back(x: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """The (k, n) array of the native calls in the shape of ``b``."""
    return x[0] if len(shape) == 1 else np.ascontiguousarray(x.T)


def auto_maxiter(n: int) -> int:
    """The iterations ``auto`` lets GMRES take on `n` unknowns: 2 sqrt(n), clamped to
    [:data:`AUTO_MIN_MAXITER`, :data:`AUTO_MAXITER`]. Measured in 2D, GMRES + multigrid breaks
    even with the sparse LU at about 1.1 sqrt(n) iterations (the LU's work grows as n^1.5, an
    iteration's as n); in 3D at about n / 50, above this cap, so the cap errs towards GMRES where
    the LU is the costlier mistake."""
    return int(min(max(2 * math.sqrt(n), AUTO_MIN_MAXITER), AUTO_MAXITER))


@dataclass(frozen=True)
class FactorisationCost:
    """What a sparse LU of a matrix is predicted to cost (:func:`predict_factorisation`):
    ``flops`` and ``entries`` of ``L + U`` (faer's analysis of the pattern under the column
    ordering; entries are a lower bound when pivoting fills more), ``bytes`` of the factors,
    ``seconds`` by the time model of :data:`LU_FLOP_RATE` and :data:`LU_ENTRY_SECONDS`, and
    ``available_bytes``, the memory the process can still have (None when the system does not
    say)."""

    flops: float
    entries: float
    bytes: float
    seconds: float
    available_bytes: float | None

    @property
    def affordable(self) -> bool:
        """Whether ``solver="auto"`` would factorise: at most :data:`AUTO_FACTORISATION_SECONDS`
        and within the available memory."""
        fits = self.available_bytes is None or self.bytes <= self.available_bytes
        return self.seconds <= AUTO_FACTORISATION_SECONDS and fits

    def describe(self) -> str:
        """``"about 12 s and 3.4 GB of factors"``."""
        return f"about {self.seconds:.3g} s and {self.bytes / 1e9:.3g} GB of factors"


def _predict(csr, order: dict) -> FactorisationCost:
    flops, entries, size, available = _native.predict_sparse_lu(*csr, **order)
    seconds = flops / LU_FLOP_RATE + entries * LU_ENTRY_SECONDS
    return FactorisationCost(flops, entries, size, seconds, available)


def predict_factorisation(A, *, ordering="auto") -> FactorisationCost:
    """What ``solve(A, b, solver="sparse_lu", ordering=ordering)`` would cost, from the pattern of
    ``A`` alone (the column ordering and faer's symbolic analysis; nothing is factorised): a
    :class:`FactorisationCost`. Its analysis takes about 60 ns per stored entry of ``A``."""
    csr = _as_csr(A)
    return _predict(csr, _ordering(ordering() if callable(ordering) else ordering, csr[0]))


def choose_solver(A) -> str:
    """The solver ``solve(A, b, solver="auto")`` uses for ``A``: ``"dense_lu"``, ``"band_lu"``,
    ``"sparse_lu"`` or ``"gmres"`` (with ``preconditioner="amg"``); see the module docs."""
    return _native.choose_method(*_as_csr(A))


def _preconditioner_csr(P, n: int):
    """The CSR arrays of ``preconditioner_matrix`` (``P``), checked: square of order `n`, real,
    finite; errors name the argument."""
    m, indptr, indices, data = _as_csr(P, "preconditioner_matrix")
    if m != n:
        raise ValueError(f"preconditioner_matrix must have the shape of A, ({n}, {n}), got ({m}, {m})")
    if not np.isfinite(data).all():
        raise ValueError("preconditioner_matrix has non-finite entries (inf or NaN)")
    return indptr, indices, data


def _solve_iterative(
    csr,
    b,
    method,
    preconditioner,
    rtol,
    maxiter,
    restart,
    equilibrate,
    give_up_early,
    smoother,
    surrogate=None,
    work=(1, 1),
) -> Solution:
    preconditioner = choice(preconditioner, "preconditioner", PRECONDITIONERS)
    smoother = choice(smoother, "smoother", AMG_SMOOTHERS)
    rtol = _real_in(rtol, "rtol", 0.0, 1.0)
    maxiter = _count(maxiter, "maxiter")
    restart = _count(restart, "restart")
    n, indptr, indices, data = csr
    cols, shape = _as_rhs(b, n)
    options = _native.IterativeOptions(
        rtol=rtol, maxiter=maxiter, restart=restart, equilibrate=equilibrate, give_up_early=give_up_early,
        amg=_native.AmgOptions(smoother=smoother, sweeps=work[0], cycles=work[1]),
    )  # fmt: skip
    report = _native.solve_iterative(n, (indptr, indices, data), cols, method, preconditioner, options, surrogate)
    history = [np.asarray(h) for h in report.residual_history]
    return Solution(
        u=_columns_back(report.x, shape),
        backward_error=float(report.backward_error),
        condition=float("nan"),
        solver=report.method,
        times=dict(report.times),
        iterations=max(report.iterations),
        residual_history=history[0] if len(shape) == 1 else history,
        relative_residual=float(report.relative_residual),
        preconditioner=report.preconditioner,
        levels=int(report.levels),
        smoother=report.smoother,
        escalated_after=report.escalated_after,
    )


def _real_in(value, name: str, lo: float, hi: float) -> float:
    """``value`` as a float in the open interval (lo, hi), else TypeError/ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not lo < v < hi:
        raise ValueError(f"{name} must be in ({lo:g}, {hi:g}), got {value!r}")
    return v


def _count(value, name: str) -> int:
    """``value`` as a positive int, else TypeError/ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    if value < 1:
        raise ValueError(f"{name} must be at least 1, got {value}")
    return int(value)


class Factorisation:
    """A kept factorisation of ``A``: solve many right-hand sides, refactorise new values.

    Build one with :func:`sphkit.factorise`. :meth:`refactorise` takes a matrix with the same
    sparsity pattern and reuses the ordering and symbolic analysis (and the transposed pattern,
    the workspace and the factors' storage): 0.5-0.9x a fresh factorisation with the supernodal
    kernel, about 1x with the simplicial one, which has no analysis to skip (docs/solve.md).
    """

    __slots__ = ("_native",)

    def __init__(self, native: _native.Factorisation):
        self._native = native

    @property
    def solver(self) -> str:
        """The solver used (never ``"auto"``)."""
        return self._native.method

    @property
    def n(self) -> int:
        """The order of ``A``."""
        return self._native.n

    @property
    def ordering(self) -> str:
        """The sparse LU's column ordering: "amd", "colamd" or "natural" (given, or chosen by
        "auto"), "given permutation" for a permutation array; "" for the other methods."""
        return _ordering_used(self._native.ordering)

    @property
    def lu_kernel(self) -> str:
        """The sparse LU kernel faer ran ("simplicial" or "supernodal"; "" otherwise)."""
        return self._native.lu_kernel

    @property
    def fill(self) -> int | None:
        """Entries of the sparse LU's ``L + U`` (the supernodal kernel stores its predicted
        bound, the Cholesky factor of ``Q^T A^T A Q``; the simplicial one what pivoting
        fills); None for the other methods."""
        return self._native.fill

    def __repr__(self) -> str:
        return f"<sphkit.Factorisation n={self.n} solver={self.solver!r} ordering={self.ordering!r}>"

    def refactorise(self, A) -> None:
        """Factorise new values of ``A``; its CSR pattern must equal the original one."""
        n, indptr, indices, data = _as_csr(A)
        if n != self.n:
            raise ValueError(f"A must have order {self.n}, got {n}")
        self._native.refactorise(indptr, indices, data)

    def solve(self, b) -> np.ndarray:
        """``x`` with ``A x = b`` for ``b`` of shape (n,) or (n, k).

        Raises :class:`sphkit.SingularSystemError` if the solution is not finite.
        """
        cols, shape = _as_rhs(b, self.n)
        x = self._native.solve(cols)
        if not np.isfinite(x).all():
            raise SingularSystemError(
                "the system is singular: the solution has non-finite entries; " + _native.SINGULAR_ADVICE
            )
        return _columns_back(x, shape)

    def condition(self) -> float:
        """Hager/Higham estimate of the 1-norm condition number (a lower bound; inf if singular)."""
        return float(self._native.condition())


def factorise(A, *, solver: str = "auto", lu_kernel: str = "auto", ordering="auto", **renamed) -> Factorisation:
    """Factorise ``A`` once for many solves (see :class:`Factorisation`).

    ``lu_kernel`` ("auto", "simplicial", "supernodal") picks faer's sparse LU variant for
    ``solver="sparse_lu"``; "auto" decides from the predicted flops per factor entry, as faer
    does. ``ordering`` is the column ordering (see the module docs); ``refactorise`` keeps it.
    """
    _refuse_renamed("factorise", renamed)
    method = choice(solver, "solver", DIRECT_SOLVERS)
    lu_kernel = choice(lu_kernel, "lu_kernel", LU_KERNELS)
    n, indptr, indices, data = _as_csr(A)
    order = _ordering(ordering, n)
    lu = _native.LuOptions(lu_kernel=lu_kernel, **order)
    return Factorisation(_native.Factorisation(n, (indptr, indices, data), method, lu))
