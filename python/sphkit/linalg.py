"""Linear solves ``A x = b`` with faer (Rust): sparse LU, sparse Cholesky, dense LU.

``A`` is a scipy.sparse matrix or array in any format, or a dense 2-D array; ``b`` has shape
``(n,)`` or ``(n, k)``. Every solve reports the normwise backward error
``||b - A x||_inf / (||A||_inf ||x||_inf + ||b||_inf)`` (about machine epsilon for a stable
solve, whatever the conditioning) and an estimate of the 1-norm condition number
``||A||_1 ||A^-1||_1`` (Hager 1984, Higham 1988: a lower bound, usually within a factor of 3),
so the forward error is bounded by roughly ``condition * residual``.

A singular system (structurally singular, a zero pivot, a non-finite solution, or a condition
estimate above ``1/eps``) raises :class:`sphkit.SingularSystemError`, never returns inf/NaN.

========== =================================================================================
method     what it does
========== =================================================================================
auto       ``dense_lu`` for n <= ``DENSE_MAX_N`` (64), ``sparse_lu`` otherwise
sparse_lu  faer sparse LU with partial pivoting, column ordering from ``ordering``
dense_lu   faer dense LU with partial pivoting
cholesky   faer sparse Cholesky, AMD ordering; A must be symmetric positive definite
========== =================================================================================

The sparse LU factorises ``P A Q = L U``; ``ordering`` chooses the column permutation ``Q``,
which decides the fill (partial pivoting keeps it within the Cholesky factor of
``Q^T A^T A Q``):

========== =================================================================================
ordering   columns in the order
========== =================================================================================
auto       ``natural`` when ``A`` is banded (every entry within max(8, 2 x the longest
           column) of the diagonal), else ``colamd``: the pattern alone tells nothing better
colamd     faer's COLAMD (approximate minimum degree on ``A^T A``, from the pattern)
natural    as given: right for band matrices (1D operators on sorted particles)
array      an explicit permutation of ``0..n-1`` (integers): ``ordering[k]`` is the column
           eliminated ``k``-th, e.g. :func:`sphkit.nested_dissection` of the particles
========== =================================================================================

Other methods ignore ``ordering`` (an explicit permutation is still checked).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from . import _native
from ._validate import real_array

METHODS: tuple[str, ...] = tuple(_native.SOLVE_METHODS)
DENSE_MAX_N: int = int(_native.DENSE_MAX_N)
_LU_KERNELS = ("auto", "simplicial", "supernodal")
ORDERINGS: tuple[str, ...] = tuple(_native.ORDERINGS)


@dataclass(frozen=True)
class Solution:
    """The result of :func:`sphkit.solve`.

    Attributes: ``x`` (shape of ``b``); ``residual``, the normwise backward error (worst column);
    ``condition``, the 1-norm condition estimate; ``method``, the method actually used (never
    ``"auto"``); ``timings``, seconds per stage (``factorise`` includes the CSR to CSC
    conversion and the ordering, ``solve``, ``condition``, ``residual``); ``ordering``, the
    sparse LU's column ordering (``"colamd"``, ``"natural"`` or ``"permutation"``; ``""`` for
    the other methods).
    """

    x: np.ndarray
    residual: float
    condition: float
    method: str
    timings: dict[str, float] = field(default_factory=dict)
    ordering: str = ""


def _check_choice(value, name: str, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, got {type(value).__name__}")
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; choose one of {list(choices)}")
    return value


def _ordering(ordering, n: int) -> dict:
    """The ``ordering`` argument as keyword arguments of the native calls (name or int64 array)."""
    if isinstance(ordering, str):
        return {"ordering": _check_choice(ordering, "ordering", ORDERINGS)}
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


def _as_csr(A):
    """(n, int64 indptr, int64 indices, float64 data) of a square real matrix ``A``."""
    if sp.issparse(A):
        if A.ndim != 2:
            raise ValueError(f"A must be 2-D, got {A.ndim}-D")
        if A.shape[0] != A.shape[1]:
            raise ValueError(f"A must be square, got shape {A.shape}")
        real_array(np.empty(0, dtype=A.dtype), "A")  # dtype check only (complex, bool, object)
        csr = sp.csr_array(A)
        data = real_array(csr.data, "A")
    elif isinstance(A, np.ndarray | list | tuple) or hasattr(A, "__array__"):
        arr = real_array(A, "A")
        if arr.ndim != 2:
            raise ValueError(f"A must be a 2-D array or a scipy.sparse matrix, got {arr.ndim}-D")
        if arr.shape[0] != arr.shape[1]:
            raise ValueError(f"A must be square, got shape {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError("A has non-finite entries (inf or NaN)")
        csr = sp.csr_array(arr)
        data = np.ascontiguousarray(csr.data, dtype=np.float64)
    else:
        raise TypeError(f"A must be a scipy.sparse matrix or a 2-D array, got {type(A).__name__}")
    n = csr.shape[0]
    if n == 0:
        raise ValueError("A must have at least one row")
    if not np.isfinite(data).all():
        raise ValueError("A has non-finite entries (inf or NaN)")
    indptr = np.ascontiguousarray(csr.indptr, dtype=np.int64)
    indices = np.ascontiguousarray(csr.indices, dtype=np.int64)
    return n, indptr, indices, data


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


def solve(A, b, *, method: str = "auto", ordering="auto") -> Solution:
    """Solve ``A x = b`` and report the residual, the condition estimate and the timings.

    ``method`` is one of :data:`METHODS` and ``ordering`` one of :data:`ORDERINGS` or a
    permutation array (see the module docs). Raises ValueError/TypeError for bad input (naming
    the argument), ValueError for ``method="cholesky"`` on a matrix that is not symmetric
    positive definite, :class:`sphkit.SingularSystemError` for a singular system and
    MemoryError when the factors do not fit.
    """
    method = _check_choice(method, "method", METHODS)
    n, indptr, indices, data = _as_csr(A)
    order = _ordering(ordering, n)
    cols, shape = _as_rhs(b, n)
    x, residual, condition, used, used_order, (t_fact, t_solve, t_cond, t_res) = _native.solve_csr(
        n, indptr, indices, data, cols, method, **order
    )
    x = x[0] if len(shape) == 1 else np.ascontiguousarray(x.T)
    timings = {"factorise": t_fact, "solve": t_solve, "condition": t_cond, "residual": t_res}
    return Solution(
        x=x, residual=float(residual), condition=float(condition), method=used, timings=timings, ordering=used_order
    )


class Factorisation:
    """A kept factorisation of ``A``: solve many right-hand sides, refactorise new values.

    Build one with :func:`sphkit.factorise`. :meth:`refactorise` takes a matrix with the same
    sparsity pattern and reuses the ordering and symbolic analysis.
    """

    __slots__ = ("_native",)

    def __init__(self, native: _native.Factorisation):
        self._native = native

    @property
    def method(self) -> str:
        """The method used (never ``"auto"``)."""
        return self._native.method

    @property
    def n(self) -> int:
        """The order of ``A``."""
        return self._native.n

    @property
    def ordering(self) -> str:
        """The sparse LU's column ordering ("colamd", "natural", "permutation"; "" otherwise)."""
        return self._native.ordering

    @property
    def lu_kernel(self) -> str:
        """The sparse LU kernel faer ran ("simplicial" or "supernodal"; "" otherwise)."""
        return self._native.lu_kernel

    def __repr__(self) -> str:
        return f"<sphkit.Factorisation n={self.n} method={self.method!r} ordering={self.ordering!r}>"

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
            raise _native.SingularSystemError(
                "the system is singular: the solution has non-finite entries; " + _native.SINGULAR_ADVICE
            )
        return x[0] if len(shape) == 1 else np.ascontiguousarray(x.T)

    def condition(self) -> float:
        """Hager/Higham estimate of the 1-norm condition number (a lower bound; inf if singular)."""
        return float(self._native.condition_estimate())


def factorise(A, *, method: str = "auto", lu_kernel: str = "auto", ordering="auto") -> Factorisation:
    """Factorise ``A`` once for many solves (see :class:`Factorisation`).

    ``lu_kernel`` ("auto", "simplicial", "supernodal") picks faer's sparse LU variant for
    ``method="sparse_lu"``; "auto" decides from the predicted flops per factor entry, as faer
    does. ``ordering`` is the column ordering (see the module docs); ``refactorise`` keeps it.
    """
    method = _check_choice(method, "method", METHODS)
    lu_kernel = _check_choice(lu_kernel, "lu_kernel", _LU_KERNELS)
    n, indptr, indices, data = _as_csr(A)
    order = _ordering(ordering, n)
    return Factorisation(_native.Factorisation(n, indptr, indices, data, method, lu_kernel=lu_kernel, **order))
