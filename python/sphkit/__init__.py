"""sphkit: the numerics of smoothed particle hydrodynamics, with a Rust core.

Kernels and their derivatives (:func:`kernel`), neighbour search (:func:`neighbours`), particle
operators as sparse matrices (:func:`interpolation`, :func:`gradient`, :func:`laplacian`,
:func:`linear_operator`), domains and particle generation (:mod:`sphkit.geometry`), boundary
conditions (:mod:`sphkit.boundary`), linear solves
(:func:`solve`, :func:`factorise`, with orderings such as :func:`nested_dissection`), and on top
of them the stages of a solve (:mod:`sphkit.pipeline`), boundary value problems
(:mod:`sphkit.bvp`), time-dependent problems (:func:`evolve`, :mod:`sphkit.integrators`) and
operator spectra (:func:`spectrum`, :func:`stencil_symbol`), scenes (:mod:`sphkit.scene`) and the paper's reproduction
(:mod:`sphkit.paper`). Every sphkit exception derives from :class:`SphkitError`
(:mod:`sphkit.errors`).
"""

from . import boundary, geometry
from .errors import ConvergenceError, InsufficientNeighboursError, SingularSystemError, SphkitError, StabilityError
from .evolve import EvolveResult, evolve
from .kernels import KERNELS, Kernel, kernel
from .linalg import Factorisation, FactorisationCost, Solution, choose_method, factorise, predict_factorisation, solve
from .neighbours import Neighbours, free_cached_memory, neighbours
from .operators import DEGREES, GRADIENT_FORMS, LAPLACIAN_FORMS, gradient, interpolation, laplacian, linear_operator
from .ordering import nested_dissection
from .spectrum import Spectrum, spectrum
from .symbol import Symbol, stencil_symbol

__version__ = "0.1.0"

__all__ = [
    "DEGREES",
    "GRADIENT_FORMS",
    "KERNELS",
    "LAPLACIAN_FORMS",
    "ConvergenceError",
    "EvolveResult",
    "Factorisation",
    "FactorisationCost",
    "InsufficientNeighboursError",
    "Kernel",
    "Neighbours",
    "SingularSystemError",
    "Solution",
    "Spectrum",
    "SphkitError",
    "StabilityError",
    "Symbol",
    "boundary",
    "choose_method",
    "evolve",
    "factorise",
    "free_cached_memory",
    "geometry",
    "gradient",
    "interpolation",
    "kernel",
    "laplacian",
    "linear_operator",
    "neighbours",
    "nested_dissection",
    "predict_factorisation",
    "solve",
    "spectrum",
    "stencil_symbol",
]
