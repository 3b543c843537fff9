"""The system stage of a time-dependent run: the semi-discrete system ``du/dt = S u + f(t)`` at
the equation rows, with the boundary rows holding the boundary conditions."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .. import boundary as bc
from ..particles import ParticleSet
from .operators import Operators
from .particles import Placed
from .plan import Plan
from .run import Record
from .solve import column_ordering


@dataclass(frozen=True)
class SemiDiscrete:
    """``du_E/dt = (S u)_E + f_E(t)`` at the equation rows E, ``(S u)_B = g_B(t)`` at the
    boundary rows B: the system stage's product."""

    S: sp.csr_array
    equations: np.ndarray
    boundary: np.ndarray
    #: f at the particles at time t (zero off the equation rows)
    source: Callable[[float], np.ndarray]
    #: g at the particles at time t (zero off the boundary rows)
    values: Callable[[float], np.ndarray]
    #: whether only Dirichlet rows hold the boundary (then u_B = g_B directly)
    dirichlet_only: bool
    #: the sparse LU's column ordering for systems with S's pattern
    ordering: object
    #: the plan and the particles it was built from
    plan: Plan
    particles: ParticleSet


def semi_discrete(p: Plan, placed: Placed, ops: Operators) -> tuple[SemiDiscrete, list[Record]]:
    """The system stage: S from the operators and the boundary rows, and f(t), g(t)."""
    prob, ps = p.problem, placed.particles
    n = placed.row_count
    rows = placed.rows
    assert rows is not None  # a time-dependent run has boundary rows (evolve checks the treatment)
    S, _ = bc.system(n, ops.equations, ops.equation, rows, ops.neumann, np.zeros(n))
    boundary = np.sort(np.concatenate([rows.dirichlet, rows.neumann]))
    nodes = ps.boundary_nodes(prob.parts)
    eq_points = ps.points[ops.equations]

    def source_at(t: float) -> np.ndarray:
        f = np.zeros(n)
        f[ops.equations] = bc.evaluate(prob.rhs, eq_points, "rhs", t)
        return f

    steady_source = None if bc.takes_time(prob.rhs) else source_at(0.0)

    def source(t: float) -> np.ndarray:
        return source_at(t) if steady_source is None else steady_source

    timed = any(bc.takes_time(c.value) for c in prob.boundary.values())
    fixed = np.zeros(n)
    fixed[rows.dirichlet], fixed[rows.neumann] = rows.dirichlet_values, rows.neumann_values

    # the rows each part claims, found once: a step evaluates only the conditions
    # (a rank of a distributed run marks only the parts its particles touch)
    conditions = {name: prob.boundary[name] for name in nodes.parts}
    parts = bc.claimed_parts(ps.points, nodes, conditions) if timed else []

    def values(t: float) -> np.ndarray:
        if not timed:
            return fixed
        g = np.zeros(n)
        for part in parts:
            g[part.rows] = part.condition.at(ps.points[part.rows], t)
        return g

    ordering, _ = column_ordering(ps.points, p.reach, ps.spacing)
    semi = SemiDiscrete(S, ops.equations, boundary, source, values, len(rows.neumann) == 0, ordering, p, ps)
    details = {
        "equation_rows": len(ops.equations),
        "boundary_rows": len(boundary),
        "time_dependent": {"rhs": bc.takes_time(prob.rhs), "boundary": timed},
    }
    text = f"semi-discrete system: {len(ops.equations)} equation rows, {len(boundary)} boundary rows"
    return semi, [Record("system", details, text)]
