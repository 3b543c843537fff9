"""sphkit: the numerics of smoothed particle hydrodynamics, with a Rust core.

Kernels and their derivatives (:func:`kernel`) and linear solves (:func:`solve`, :func:`factorise`),
with more to come: neighbour search, particle operators as sparse matrices, and meshless solves
of boundary value problems.
"""

from ._native import InsufficientNeighboursError, SingularSystemError, SphkitError
from .kernels import KERNELS, Kernel, kernel
from .operators import GRADIENT_FORMS, LAPLACIAN_FORMS, gradient, interpolation, laplacian, linear_operator
from .linalg import Factorisation, Solution, factorise, solve

__version__ = "0.1.0"

__all__ = [
    "Factorisation",
    "GRADIENT_FORMS",
    "InsufficientNeighboursError",
    "KERNELS",
    "Kernel",
    "LAPLACIAN_FORMS",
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
