"""sphkit: the numerics of smoothed particle hydrodynamics, with a Rust core.

Kernels and their derivatives (:func:`kernel`) and linear solves (:func:`solve`, :func:`factorise`),
with more to come: neighbour search, particle operators as sparse matrices, and meshless solves
of boundary value problems.
"""

from ._native import InsufficientNeighboursError, SingularSystemError, SphkitError
from .kernels import KERNELS, Kernel, kernel
from .linalg import Factorisation, Solution, factorise, solve
from .operators import GRADIENT_FORMS, LAPLACIAN_FORMS, gradient, interpolation, laplacian, linear_operator

__version__ = "0.1.0"

__all__ = [
    "GRADIENT_FORMS",
    "KERNELS",
    "LAPLACIAN_FORMS",
    "Factorisation",
    "InsufficientNeighboursError",
    "Kernel",
    "SingularSystemError",
    "Solution",
    "SphkitError",
    "factorise",
    "gradient",
    "interpolation",
    "kernel",
    "laplacian",
    "linear_operator",
    "solve",
]
