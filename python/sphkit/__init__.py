"""sphkit: the numerics of smoothed particle hydrodynamics, with a Rust core.

Kernels and their derivatives (:func:`kernel`), neighbour search (:func:`neighbours`, in
:mod:`sphkit.neighbour_search`), particle operators as sparse matrices (:func:`interpolation`,
:func:`gradient`, :func:`laplacian`, :func:`linear_operator`), domains and particle generation
(:mod:`sphkit.geometry`), boundary conditions (:mod:`sphkit.boundary`), linear solves
(:func:`solve`, :func:`factorise`, with orderings such as :func:`nested_dissection`), and on top
of them the stages of a solve (:mod:`sphkit.pipeline`): boundary value problems
(:func:`solve_bvp` of a :class:`Problem` with a :class:`Method`), time-dependent problems
(:func:`evolve`, in :mod:`sphkit.evolution`; :mod:`sphkit.integrators`) and operator spectra
(:func:`spectrum`, in :mod:`sphkit.spectra`; :func:`stencil_symbol`), scenes
(:mod:`sphkit.scene`), and the studies built on them (:mod:`sphkit.studies`: the paper's
reproduction, the stability and effectivity batteries). Every sphkit exception derives from
:class:`SphkitError`, every warning from :class:`SphkitWarning` (:mod:`sphkit.errors`).
"""

from . import boundary, geometry
from .boundary import Condition
from .bvp import solve_bvp
from .errors import (
    ConvergenceError,
    InsufficientNeighboursError,
    SingularSystemError,
    SphkitError,
    SphkitWarning,
    StabilityError,
)
from .evolution import EvolveResult, evolve
from .kernels import KERNELS, Kernel, kernel
from .linalg import Factorisation, FactorisationCost, Solution, choose_solver, factorise, predict_factorisation, solve
from .neighbour_search import Neighbours, free_cached_memory, neighbours
from .operators import DEGREES, GRADIENT_FORMS, LAPLACIAN_FORMS, gradient, interpolation, laplacian, linear_operator
from .ordering import nested_dissection
from .pipeline import BvpResult, Method, Problem
from .spectra import Spectrum, spectrum
from .symbol import Symbol, stencil_symbol

__version__ = "0.1.0"

__all__ = [
    "DEGREES",
    "GRADIENT_FORMS",
    "KERNELS",
    "LAPLACIAN_FORMS",
    "BvpResult",
    "Condition",
    "ConvergenceError",
    "EvolveResult",
    "Factorisation",
    "FactorisationCost",
    "InsufficientNeighboursError",
    "Kernel",
    "Method",
    "Neighbours",
    "Problem",
    "SingularSystemError",
    "Solution",
    "Spectrum",
    "SphkitError",
    "SphkitWarning",
    "StabilityError",
    "Symbol",
    "boundary",
    "choose_solver",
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
    "solve_bvp",
    "spectrum",
    "stencil_symbol",
]
