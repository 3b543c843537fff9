"""The stages of a boundary value solve, composed: plan, particles, neighbours, operators,
boundary, solve (:func:`solve_stages`), and the result they make (:func:`result_of`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .. import boundary as bc
from ..linalg import Solution
from ..neighbour_search import free_cached_memory
from ..operators import Assembly
from ..particles import ParticleSet
from .boundary import apply_boundary
from .method import Method
from .neighbours import find_neighbours
from .norms import errors_against
from .operators import assemble_operators
from .particles import Placed, place_particles
from .plan import Plan, plan
from .problem import Problem
from .result import BvpResult
from .run import Run
from .solve import solve_system

#: systems of at least this many entries (about 64 MB) hand the memory their stages freed back
#: to the system before the solve; smaller ones keep it, which spares the next solve's
#: allocations their page faults
RELEASE_MIN_ENTRIES = 1 << 22


@dataclass(frozen=True)
class Solved:
    """The stages' products a result is made of: the plan, the particles, the solution, the
    exact solution at the particles (None when unknown) and the warnings so far."""

    plan: Plan
    placed: Placed
    solution: Solution
    exact: np.ndarray | None
    warnings: list[str]

    @property
    def particles(self) -> ParticleSet:
        """The particles solved on."""
        return self.placed.particles


@dataclass(frozen=True)
class System:
    """A boundary value problem's system ``A u = b`` as the stages build it (rows not yet
    equilibrated), with the plan and the particles it was built from."""

    plan: Plan
    placed: Placed
    A: sp.csr_array
    b: np.ndarray
    #: the neighbours stage's search for the low-order surrogate (None when the plan makes none)
    surrogate_search: Assembly | None = None


def assemble_system(
    problem: Problem, method: Method, particles: ParticleSet | None = None, run: Run | None = None
) -> System:
    """The first five stages of a boundary value solve (plan, particles, neighbours, operators,
    boundary), each timed by `run` (a new one when None): the system the solve stage solves."""
    run = Run() if run is None else run
    p = run.stage("plan", plan, problem, method, particles)
    placed = run.stage("particles", place_particles, p, particles)
    neighbourhoods = run.stage("neighbours", find_neighbours, p, placed)
    ops = run.stage("operators", assemble_operators, p, placed, neighbourhoods)
    A, b = run.stage("boundary", apply_boundary, p, placed, ops)
    return System(p, placed, A, b, neighbourhoods.surrogate)


def solve_stages(problem: Problem, method: Method, particles: ParticleSet | None, run: Run) -> Solved:
    """The six stages of a boundary value solve, in order, each timed by `run`."""
    system = assemble_system(problem, method, particles, run)
    p, placed = system.plan, system.placed
    if system.A.nnz >= RELEASE_MIN_ENTRIES:
        # the stages' memory back to the system: the solve's scipy and numpy arrays cannot reuse it
        free_cached_memory()
    sol, solve_warnings = run.stage("solve", solve_system, p, placed, (system.A, system.b), system.surrogate_search)
    points = placed.particles.points
    exact = bc.evaluate(problem.exact, points, "exact") if problem.exact is not None else None
    return Solved(p, placed, sol, exact, [*p.warnings, *solve_warnings])


def result_of(solved: Solved, run: Run, *, errors: dict | None = None, reference: BvpResult | None = None) -> BvpResult:
    """The result of a run whose stages made `solved` (``errors`` when the caller has added to
    them; the run is finished here)."""
    ps, sol = solved.particles, solved.solution
    return BvpResult(
        points=ps.points,
        u=sol.u,
        exact=solved.exact,
        errors=errors if errors is not None else errors_against(sol.u, solved.exact, ps.volumes),
        times=run.finish(),
        backward_error=sol.backward_error,
        condition=sol.condition,
        warnings=solved.warnings,
        built=run.built,
        n_unknowns=len(ps.points),
        solver=sol.solver,
        iterations=sol.iterations,
        particles=ps,
        reference=reference,
    )


def solve_once(problem: Problem, method: Method, particles: ParticleSet | None = None) -> BvpResult:
    """One boundary value solve, without an error estimate: the stages and their result."""
    run = Run()
    return result_of(solve_stages(problem, method, particles, run), run)
