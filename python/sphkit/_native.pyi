"""Type stubs for ``sphkit._native``, the Rust extension (pyo3). The public API is the Python
package around it (``sphkit.kernel``, ``sphkit.neighbours``, ``sphkit.solve``, ...), which
validates arguments once and then calls these; the stubs let type checkers and editors see
through that layer."""

from typing import Final

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_I64 = npt.NDArray[np.int64]
_Csr = tuple[_I64, _I64, _F64]

KERNEL_NAMES: Final[list[str]]
SOLVE_METHODS: Final[list[str]]
ORDERINGS: Final[list[str]]
DENSE_MAX_N: Final[int]
SINGULAR_ADVICE: Final[str]

class SphkitError(Exception): ...
class SingularSystemError(SphkitError): ...
class InsufficientNeighboursError(ValueError): ...

class Kernel:
    def __init__(
        self,
        name: str,
        dim: int,
        *,
        truncation: float | None = None,
        renormalise: bool | None = None,
        normalisation: str | None = None,
    ) -> None: ...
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
    def eval(self, r: _F64, h: float, order: int) -> _F64:
        """d^order W / dr^order at the distances ``r`` (1-D, contiguous float64)."""
    def gradient(self, dx: _F64, h: float) -> _F64:
        """Gradient of W at displacement vectors ``dx`` of shape (N, dim)."""

class NeighbourSearch:
    def __init__(
        self,
        points: _F64,
        radius: float,
        *,
        include_self: bool = True,
        periodic: list[float] | None = None,
        max_bytes: int | None = None,
        reach: int | None = None,
    ) -> None: ...
    def __len__(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def radius(self) -> float: ...
    def neighbours(self) -> _Csr:
        """(indptr, indices, distances) of the data points among themselves."""
    def query(self, other: _F64) -> _Csr:
        """(indptr, indices, distances) of ``other``, shape (M, dim), among the data points."""

def free_cached_memory() -> int:
    """Free the buffers kept for the next neighbour search; returns the bytes released."""

def assemble_pairwise(
    form: str,
    targets: _F64,
    sources: _F64,
    volumes: _F64,
    indptr: _I64,
    indices: _I64,
    kernel: Kernel,
    h: float,
    eta: float = 0.1,
) -> list[_Csr]:
    """Kernel-sum operators, one CSR (indptr, indices, data) per output."""

def assemble_reproducing(
    targets: _F64,
    sources: _F64,
    volumes: _F64,
    indptr: _I64,
    indices: _I64,
    kernel: Kernel,
    h: float,
    second: tuple[float, float, float],
    first: tuple[float, float, float],
    value: float,
    degree: int,
) -> _F64:
    """Polynomial-reproducing weights, in the order of ``indices``."""

def solve_csr(
    n: int,
    indptr: _I64,
    indices: _I64,
    data: _F64,
    rhs: _F64,
    method: str,
    *,
    estimate_condition: bool = True,
    lu_kernel: str = "auto",
    ordering: str = "auto",
    permutation: _I64 | None = None,
) -> tuple[_F64, float, float, str, str, tuple[float, float, float, float]]:
    """(X, backward error, condition estimate, method, ordering, (factorise, solve, condition,
    residual) seconds) for ``rhs`` of shape (k, n)."""

def nested_dissection(points: _F64, radius: float) -> _I64:
    """The nested-dissection elimination order of ``points`` (N, d)."""

def set_faer_threads(threads: int) -> None:
    """faer's global parallelism: 1 sequential, 0 all of rayon's threads (process-wide)."""

class Factorisation:
    def __init__(
        self,
        n: int,
        indptr: _I64,
        indices: _I64,
        data: _F64,
        method: str,
        *,
        lu_kernel: str = "auto",
        ordering: str = "auto",
        permutation: _I64 | None = None,
    ) -> None: ...
    def refactorise(self, indptr: _I64, indices: _I64, data: _F64) -> None: ...
    def solve(self, rhs: _F64) -> _F64: ...
    def backward_error(self, x: _F64, rhs: _F64) -> float: ...
    def condition_estimate(self) -> float: ...
    @property
    def method(self) -> str: ...
    @property
    def ordering(self) -> str: ...
    @property
    def lu_kernel(self) -> str: ...
    @property
    def n(self) -> int: ...
