"""sphkit: the numerics of smoothed particle hydrodynamics, with a Rust core.

Kernels and their derivatives (:func:`kernel`), with more to come: neighbour search, particle
operators as sparse matrices, and meshless solves of boundary value problems.
"""

from ._native import InsufficientNeighboursError, SingularSystemError, SphkitError
from .kernels import KERNELS, Kernel, kernel
from .neighbours import Neighbours, neighbours

__version__ = "0.1.0"

__all__ = [
    "KERNELS",
    "InsufficientNeighboursError",
    "Kernel",
    "Neighbours",
    "SingularSystemError",
    "SphkitError",
    "kernel",
    "neighbours",
]
