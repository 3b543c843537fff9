"""Type stubs for ``sphkit._native``, the Rust extension (pyo3). The public API is the Python
package around it (``sphkit.kernel``, ``sphkit.neighbours``, ``sphkit.solve``, ...), which
checks shapes and types and then calls these; the stubs let type checkers and editors see
through that layer. ``mypy.stubtest`` checks them against the extension, and
``tests/test_stubs.py`` checks every returned layout against the annotations.

A compressed-sparse-row matrix crosses the boundary as ``(indptr, indices, data)`` in that
order, a pattern as ``(indptr, indices)``; indices are int64.
"""

from typing import Final, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "AMG_SMOOTHERS",
    "CONDITION_WARNING",
    "DENSE_MAX_N",
    "ESCALATE_BEYOND",
    "ITERATIVE_MIN_N",
    "KERNEL_NAMES",
    "KRYLOV_METHODS",
    "MAX_DEGREE",
    "ORDERINGS",
    "PRECONDITIONERS",
    "SINGULAR_ADVICE",
    "SINGULAR_CONDITION",
    "SOLVE_METHODS",
    "AmgOptions",
    "Assembly",
    "Factorisation",
    "FrontOptions",
    "IterativeOptions",
    "IterativeReport",
    "Kernel",
    "LuOptions",
    "NeighbourSearch",
    "Particles",
    "Pattern",
    "SolveOptions",
    "SolveReport",
    "advancing_front",
    "choose_method",
    "diagonal_shares",
    "fold_ghosts",
    "free_cached_memory",
    "kernel_orders",
    "nested_dissection",
    "polygon_distance",
    "predict_sparse_lu",
    "set_faer_threads",
    "solve",
    "solve_iterative",
    "stack_rows",
    "thin",
    "weighted_gram",
]

_F64 = npt.NDArray[np.float64]
_I64 = npt.NDArray[np.int64]
_Pattern = tuple[_I64, _I64]
_Matrix = tuple[_I64, _I64, _F64]

KERNEL_NAMES: Final[list[str]]
SOLVE_METHODS: Final[list[str]]
ORDERINGS: Final[list[str]]
DENSE_MAX_N: Final[int]
ITERATIVE_MIN_N: Final[int]
KRYLOV_METHODS: Final[list[str]]
PRECONDITIONERS: Final[list[str]]
AMG_SMOOTHERS: Final[list[str]]
ESCALATE_BEYOND: Final[int]
MAX_DEGREE: Final[int]
SINGULAR_CONDITION: Final[float]
CONDITION_WARNING: Final[float]
SINGULAR_ADVICE: Final[str]

@final
class Kernel:
    def __new__(
        cls,
        name: str,
        dim: int,
        *,
        truncation: float | None = None,
        renormalise: bool | None = None,
        normalisation: str | None = None,
    ) -> Kernel: ...
    @property
    def name(self) -> str: ...
    @property
    def dim(self) -> int: ...
    @property
    def support(self) -> float: ...
    @property
    def sigma(self) -> float: ...
    @property
    def h_power(self) -> int: ...
    @property
    def continuous_at_edge(self) -> bool: ...
    @property
    def smoothness(self) -> int | None: ...
    def eval(self, r: _F64, h: float, order: int, out: _F64) -> None:
        """d^order W / dr^order at the distances ``r`` (1-D, contiguous float64), written into
        ``out`` (same length; allocated by the caller, so that numpy's own MemoryError reaches
        Python). Ctrl-C ends a long batch with KeyboardInterrupt (``out`` then partly written)."""
    def gradient(self, dx: _F64, h: float, out: _F64) -> None:
        """Gradient of W at displacement vectors ``dx`` of shape (N, dim), written into ``out``
        (the same shape, allocated by the caller). Ctrl-C ends it as :meth:`eval`."""

@final
class Particles:
    """Positions (N, d) and optional volumes (N,), copied and checked once."""

    def __new__(
        cls, points: _F64, volumes: _F64 | None = None, *, name: str = "points", periodic: list[float] | None = None
    ) -> Particles: ...
    def __len__(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def has_volumes(self) -> bool: ...
    @property
    def points(self) -> _F64:
        """A copy of the positions, row-major (flat)."""
    def __getnewargs_ex__(self) -> tuple[tuple[_F64, _F64 | None], dict[str, list[float]]]:
        """For pickle: the constructor's arguments."""

@final
class Pattern:
    """A neighbour pattern kept in Rust; numpy sees read-only int64 views."""

    @property
    def nrows(self) -> int: ...
    @property
    def ncols(self) -> int: ...
    @property
    def nnz(self) -> int: ...
    @property
    def indptr(self) -> _I64: ...
    @property
    def indices(self) -> _I64: ...

@final
class NeighbourSearch:
    def __new__(
        cls,
        points: Particles,
        radius: float,
        *,
        include_self: bool = True,
        periodic: list[float] | None = None,
        max_bytes: int | None = None,
        cell_reach: int | None = None,
    ) -> NeighbourSearch: ...
    def __len__(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def radius(self) -> float: ...
    def neighbours(self) -> tuple[_I64, _I64, _F64]:
        """(indptr, indices, distances) of the data points among themselves."""
    def pattern(self) -> Pattern:
        """The pattern of the data points among themselves (no distances computed)."""
    def query(self, other: Particles) -> tuple[_I64, _I64, _F64]:
        """(indptr, indices, distances) of ``other`` among the data points."""
    def query_pattern(self, other: Particles) -> Pattern:
        """The pattern of ``other`` among the data points (no distances computed)."""

def free_cached_memory() -> int:
    """Free the buffers kept for the next neighbour search; returns the bytes released."""

_Coefficients = tuple[float, float, float] | list[float]

@final
class Assembly:
    """What every operator form shares: targets, sources (with volumes), kernel, h (one, or
    one per target) and the neighbour pattern (None: each assembly searches)."""

    def __new__(
        cls,
        targets: Particles,
        sources: Particles,
        kernel: Kernel,
        h: float | _F64,
        *,
        pattern: Pattern | _Pattern | None = None,
    ) -> Assembly: ...
    def pairwise(self, form: str, eta: float = 0.1) -> tuple[_I64, _I64, list[_F64]]:
        """Kernel-sum operators: (indptr, indices, [data per output])."""
    def reproducing(
        self,
        degree: int,
        functional: tuple[_Coefficients, _Coefficients, float] | _F64,
        rows: _I64 | None = None,
    ) -> _Matrix:
        """Polynomial-reproducing weights of (second, first, value), or of the derivative along
        each row's direction (an (k, dim) array), as (indptr, indices, data)."""

def kernel_orders(form: str, dim: int) -> list[int]:
    """The radial kernel derivatives the named assembly evaluates."""

def weighted_gram(
    ncols: int,
    indptr: _I64,
    indices: _I64,
    data: _F64,
    weights: _F64,
    *,
    rows: _I64 | None = None,
    base: _Matrix | None = None,
    base_ncols: int | None = None,
    scale: float = 1.0,
) -> _Matrix:
    """R^T diag(weights) R for the CSR matrix R (its rows `rows`; plus `base` after `scale`),
    as (indptr, indices, data)."""

def diagonal_shares(ncols: int, matrix: _Matrix, columns: _I64) -> _F64:
    """|a[k, columns[k]]| / sum_j |a[k, j]| for each row k of the CSR matrix (0 when empty)."""

def stack_rows(
    nrows: int,
    ncols: int,
    blocks: list[tuple[_I64, _Matrix | None]],
    base: _Matrix | None = None,
) -> _Matrix:
    """A matrix from rows of others (None: unit rows), the unlisted rows from ``base``."""

@final
class FrontOptions:
    """How the advancing front grows: the margin outside the domain, candidates per point,
    the seed of its rotations and the most points."""

    def __new__(cls, *, margin: float, candidates: int, seed: int, max_points: int) -> FrontOptions: ...

def advancing_front(
    seeds: _F64,
    bounds: tuple[list[float], list[float]],
    grid: tuple[list[float], float, list[int]],
    spacing: _F64,
    distance: _F64,
    options: FrontOptions,
) -> _F64:
    """Points filling a domain outward from ``seeds`` (not returned), known by its spacing and
    signed distance at the nodes of ``grid`` (lo, cell, shape), within ``bounds`` (lo, hi);
    (M, d)."""

def polygon_distance(points: _F64, starts: _F64, ends: _F64) -> _F64:
    """Signed distance (negative inside) to the polygon of edges starts[e] -> ends[e], even-odd rule."""

def thin(points: _F64, spacing: _F64) -> _I64:
    """Indices kept when each point, in order, is kept unless a kept one lies within its spacing."""

def fold_ghosts(matrix: _Matrix, ncols: int, n: int, source: _I64, sign: _F64, offset: _F64) -> tuple[_Matrix, _F64]:
    """Ghost columns folded onto their sources: ((indptr, indices, data), right-hand side shift)."""

@final
class SolveReport:
    @property
    def x(self) -> npt.NDArray[np.float64]:
        """The solution, shape (k, n)."""
    @property
    def backward_error(self) -> float: ...
    @property
    def condition(self) -> float: ...
    @property
    def method(self) -> str: ...
    @property
    def ordering(self) -> str: ...
    @property
    def times(self) -> dict[str, float]: ...

@final
class LuOptions:
    """The sparse LU's kernel and column ordering (a name, or a permutation)."""

    def __new__(
        cls, *, lu_kernel: str = "auto", ordering: str = "auto", permutation: _I64 | None = None
    ) -> LuOptions: ...

@final
class SolveOptions:
    """The knobs of ``solve`` besides the method: the sparse LU's, the condition estimate, the
    rows' equilibration."""

    def __new__(
        cls, *, lu: LuOptions | None = None, estimate_condition: bool = True, equilibrate: bool = False
    ) -> SolveOptions: ...

def solve(
    n: int, matrix: _Matrix, rhs: npt.NDArray[np.float64], method: str, options: SolveOptions | None = None
) -> SolveReport:
    """Solve A X = B for ``rhs`` of shape (k, n)."""

@final
class IterativeReport:
    @property
    def x(self) -> npt.NDArray[np.float64]:
        """The solution, shape (k, n)."""
    @property
    def iterations(self) -> list[int]:
        """Iterations per column."""
    @property
    def residual_history(self) -> list[npt.NDArray[np.float64]]:
        """Per column, the relative residual after each iteration (the first: the start's)."""
    @property
    def relative_residual(self) -> float: ...
    @property
    def backward_error(self) -> float: ...
    @property
    def method(self) -> str: ...
    @property
    def preconditioner(self) -> str: ...
    @property
    def levels(self) -> int: ...
    @property
    def smoother(self) -> str:
        """The multigrid's finest smoother at the end ("" without multigrid)."""
    @property
    def escalated_after(self) -> int | None:
        """Iterations after which the smoother switched to block ILU(0) (None: it did not)."""
    @property
    def operator_complexity(self) -> float: ...
    @property
    def times(self) -> dict[str, float]: ...

@final
class AmgOptions:
    """The multigrid's knobs (None: the core's defaults) and its finest smoother."""

    def __new__(
        cls,
        *,
        strength: float | None = None,
        max_coarse: int | None = None,
        sweeps: int | None = None,
        smoother: str = "auto",
        cycles: int | None = None,
    ) -> AmgOptions: ...

@final
class IterativeOptions:
    """The knobs of an iterative solve besides its method and preconditioner."""

    def __new__(
        cls,
        *,
        rtol: float = 1e-10,
        maxiter: int = 1000,
        restart: int = 40,
        equilibrate: bool = False,
        give_up_early: bool = False,
        amg: AmgOptions | None = None,
    ) -> IterativeOptions: ...

def solve_iterative(
    n: int,
    matrix: _Matrix,
    rhs: npt.NDArray[np.float64],
    method: str,
    preconditioner: str,
    options: IterativeOptions | None = None,
    preconditioner_matrix: _Matrix | None = None,
) -> IterativeReport:
    """Solve A X = B iteratively for ``rhs`` of shape (k, n), the preconditioner built from
    ``preconditioner_matrix`` when given (else A); Ctrl-C ends it."""

def choose_method(n: int, indptr: _I64, indices: _I64, data: _F64) -> str:
    """The method ``method="auto"`` stands for on this matrix."""

def nested_dissection(points: Particles, radius: float) -> _I64:
    """The nested-dissection elimination order of the particles."""

def predict_sparse_lu(
    n: int,
    indptr: _I64,
    indices: _I64,
    data: _F64,
    *,
    ordering: str = "auto",
    permutation: _I64 | None = None,
) -> tuple[float, float, float, float | None]:
    """(flops, entries of L + U, bytes, available bytes or None) of a sparse LU, predicted."""

def set_faer_threads(threads: int) -> None:
    """faer's global parallelism: 1 sequential, 0 all of rayon's threads (process-wide)."""

@final
class Factorisation:
    def __new__(cls, n: int, matrix: _Matrix, method: str, lu: LuOptions | None = None) -> Factorisation: ...
    def refactorise(self, indptr: _I64, indices: _I64, data: _F64) -> None: ...
    def solve(self, rhs: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    def backward_error(self, x: npt.NDArray[np.float64], rhs: npt.NDArray[np.float64]) -> float: ...
    def condition(self) -> float: ...
    @property
    def method(self) -> str: ...
    @property
    def ordering(self) -> str: ...
    @property
    def lu_kernel(self) -> str: ...
    @property
    def fill(self) -> int | None: ...
    @property
    def n(self) -> int: ...
