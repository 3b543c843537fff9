"""Meshless solves of linear boundary value problems on intervals, boxes and any
:mod:`sphkit.geometry` domain: :func:`solve_bvp`.

A :class:`~sphkit.pipeline.Problem` states the equation, ``a u'' + b u' + c u = rhs`` in 1D or
``a lap u + b . grad u + c u = rhs`` in 2D/3D, its domain and a condition on every boundary
part; a :class:`~sphkit.pipeline.Method` states how to discretise and solve it. A solve is the
stages of :mod:`sphkit.pipeline` in order (plan, particles, neighbours, operators, boundary,
solve), then the error estimate where asked for (:mod:`sphkit.estimate`); with ``tolerance``,
sphkit chooses the particles, h and degree itself (:mod:`sphkit.adapt`).

The result reports errors against ``exact`` when given, the time of each stage, the solve's
backward error and condition estimate, warnings that say what to change, and ``built``: the
:class:`~sphkit.pipeline.Record` of everything constructed.
"""

from __future__ import annotations

import math

from . import adapt
from . import estimate as _estimate
from .boundary import Condition
from .distributed.comm import resolve as resolve_communicator
from .particles import ParticleSet
from .pipeline import BvpResult, Method, Problem, Run
from .pipeline.compose import result_of, solve_stages
from .pipeline.result import issue_warnings

__all__ = ["BvpResult", "Condition", "Method", "Problem", "solve_bvp"]


def solve_bvp(
    problem: Problem,
    method: Method | None = None,
    *,
    particles: ParticleSet | None = None,
    estimate="auto",
    tolerance=None,
    comm=None,
) -> BvpResult:
    """Discretise and solve `problem` with `method` (a :class:`~sphkit.pipeline.Method`; its
    defaults when None): the stages of :mod:`sphkit.pipeline`, in order.

    `particles` replaces the layout of `method` with a prepared :class:`ParticleSet` (its nodes
    must match the boundary treatment: wall nodes for "rows", cell centres for "ghost").
    ``estimate`` adds the a posteriori error estimate (:mod:`sphkit.estimate`: ``errors``
    gains ``estimate`` and ``estimate_l2``, and ``effectivity`` with an exact solution): True,
    False, or "auto", on when the problem has no exact solution. ``tolerance`` (a max error)
    lets sphkit choose n, h and degree instead (:func:`sphkit.adapt.solve_to_tolerance`;
    `method` then gives the kernel, layout and the rest).
    ``comm`` (an mpi4py communicator) solves over its ranks with PETSc
    (:func:`sphkit.distributed.solve_bvp`, the ``mpi`` extra); a process started by an MPI
    launcher (``mpiexec``) uses ``MPI.COMM_WORLD`` without it, and ``comm=False`` keeps it
    serial. Every rank then gets a
    :class:`~sphkit.distributed.DistributedBvpResult` for the particles it owns, with the
    same error estimate; ``tolerance`` is refused there.
    Raises ``ValueError`` for bad input or coinciding particles,
    :class:`sphkit.InsufficientNeighboursError` when a particle's neighbours cannot carry the
    operator and :class:`sphkit.SingularSystemError` when the system cannot be solved. Warnings
    (under-resolved layers, h below the spacing, ill-conditioning) say what to change: each is
    issued through :mod:`warnings` (a :class:`sphkit.SphkitWarning`) and kept in ``warnings``."""
    method = Method() if method is None else method
    if not isinstance(method, Method):
        raise TypeError(f"method must be a sphkit.Method, got {type(method).__name__}")
    comm, _ = resolve_communicator(comm)
    if comm is not None:
        if tolerance is not None:
            raise ValueError("tolerance is serial only: the distributed path solves the method it is given")
        from .distributed import solve_bvp as distributed_solve_bvp

        return distributed_solve_bvp(problem, method, particles=particles, comm=comm, estimate=estimate)
    if tolerance is not None:
        if particles is not None:
            raise ValueError("tolerance chooses the particles: give tolerance or particles, not both")
        return issue_warnings(adapt.solve_to_tolerance(problem, tolerance, method))
    if estimate not in (True, False, "auto"):
        raise ValueError(f"estimate must be True, False or 'auto', got {estimate!r}")
    run = Run()
    solved = solve_stages(problem, method, particles, run)
    if not (estimate is True or (estimate == "auto" and solved.exact is None)):
        return issue_warnings(result_of(solved, run))
    ps = solved.particles
    entries, estimate_warnings, reference = run.stage(
        "estimate", _estimate.estimate_stage, problem, method, solved.plan.kernel, ps, solved.solution.u
    )
    result = result_of(solved, run, reference=reference)
    result.errors.update(entries)
    if solved.exact is not None:
        result.errors["effectivity"] = (
            entries["estimate"] / result.errors["max"] if result.errors["max"] > 0 else math.inf
        )
    result.warnings += estimate_warnings
    return issue_warnings(result)
