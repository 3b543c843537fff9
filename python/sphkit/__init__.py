"""sphkit: the numerics of smoothed particle hydrodynamics, with a Rust core.

Kernels and their derivatives (:func:`kernel`) and linear solves (:func:`solve`, :func:`factorise`),
with more to come: neighbour search, particle operators as sparse matrices, and meshless solves
of boundary value problems.
"""

from ._native import InsufficientNeighboursError, SingularSystemError, SphkitError
from .kernels import KERNELS, Kernel, kernel
from .solve import Factorisation, Solution, factorise, solve

__version__ = "0.1.0"

__all__ = [
    "KERNELS",
    "Factorisation",
    "InsufficientNeighboursError",
    "Kernel",
    "SingularSystemError",
    "Solution",
    "SphkitError",
    "factorise",
    "kernel",
    "solve",
]
