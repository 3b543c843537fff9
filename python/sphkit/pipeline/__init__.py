"""The pipeline of a solve: its data types and one module per stage.

====================  ======================================================================
stage                 what it does
====================  ======================================================================
``plan``              :func:`~sphkit.pipeline.plan.plan`: what this problem and method need,
                      decided before anything is built (kernel, h, operator terms, boundary
                      rows or ghosts, damping, every neighbour search, solver), and the
                      warnings that follow from it alone (:mod:`~sphkit.pipeline.advice`)
``particles``         :func:`~sphkit.pipeline.particles.place_particles`: the particles and
                      volumes, the boundary rows (or the ghosts)
``neighbours``        :func:`~sphkit.pipeline.neighbours.find_neighbours`: every neighbour
                      search the plan requests, and nothing after it searches
``operators``         :func:`~sphkit.pipeline.operators.assemble_operators`: the equation at
                      the rows that carry it, the Neumann rows' normal derivatives, the damping
``boundary``          :func:`~sphkit.pipeline.boundary.apply_boundary`: the system, with
                      :mod:`sphkit.boundary`
``solve``             :func:`~sphkit.pipeline.solve.solve_system`: row equilibration and the
                      linear solve
====================  ======================================================================

A time-dependent run (:func:`sphkit.evolve`) continues after ``operators`` with ``system``
(:mod:`~sphkit.pipeline.system`), ``spectrum`` (:mod:`~sphkit.pipeline.step`) and ``integrate``
(:mod:`~sphkit.pipeline.integrate`). Each stage returns ``(product, records)`` and
:class:`~sphkit.pipeline.run.Run` times it; :mod:`~sphkit.pipeline.compose` runs the boundary
value stages in order.
"""

from .method import Method, default_hdx, scene_keys, schema_rows
from .plan import NeighbourRequest, Plan
from .problem import Problem
from .result import BvpResult
from .run import STAGES, Record, Run

__all__ = [
    "STAGES",
    "BvpResult",
    "Method",
    "NeighbourRequest",
    "Plan",
    "Problem",
    "Record",
    "Run",
    "default_hdx",
    "scene_keys",
    "schema_rows",
]
