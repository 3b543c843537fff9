"""The neighbours stage: every neighbour search of a solve, the plan's requests in order.

Each request (:class:`~sphkit.pipeline.plan.NeighbourRequest`) becomes a pattern the operators
stage assembles on without searching again: the equation rows' (an
:class:`~sphkit.operators.Assembly` with its pattern found), the Neumann rows' (likewise, their
one-sided reach), the damping fits' (:class:`~sphkit.neighbour_search.FitNeighbourhoods`, widened
where a fit finds too few neighbours) and the low-order surrogate's (an Assembly at its narrow
h, which the solve stage assembles on when the system wants it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..damping import fit_neighbourhoods
from ..neighbour_search import FitNeighbourhoods
from ..operators import Assembly
from .particles import Placed
from .plan import Plan
from .run import Record
from .surrogate import surrogate_assembly


@dataclass(frozen=True)
class Neighbourhoods:
    """The neighbours stage's product: one found pattern per request of the plan."""

    #: the equation operator's inputs with its pattern: every particle's sources (ghosts included)
    equations: Assembly
    #: the Neumann rows' (None without them): the particles ``rows.neumann`` as targets
    neumann: Assembly | None
    #: the damping fits' neighbours (None without damping)
    damping: FitNeighbourhoods | None
    #: the low-order surrogate's inputs with its pattern (None when the plan makes no surrogate)
    surrogate: Assembly | None = None


def find_neighbours(p: Plan, placed: Placed) -> tuple[Neighbourhoods, list[Record]]:
    """The neighbours stage: the plan's neighbour requests, each searched once."""
    ps, ghosts = placed.particles, placed.ghosts
    spacings = p.spacing if ps.spacings is None else ps.spacings
    records = []
    if ghosts is None:
        h = p.h if ps.spacings is None else p.hdx * ps.spacings
        equations = Assembly(ps.points, ps.volumes, p.kernel, h)
    else:
        sources = np.vstack([ps.points, ghosts.points])
        volumes = np.concatenate([ps.volumes, ps.volumes[ghosts.source]])
        equations = Assembly(ps.points, None, p.kernel, p.h, sources=sources, source_volumes=volumes)
    equations.find_neighbours()
    records.append(_record(p.request("equations"), equations.pairs, equations.radius))
    neumann = None
    rows = placed.rows
    if p.neumann_hdx is not None and rows is not None and len(rows.neumann):
        spacing = p.spacing if ps.spacings is None else ps.spacings[rows.neumann]
        h = p.neumann_hdx * spacing
        neumann = Assembly(ps.points[rows.neumann], None, p.kernel, h, sources=ps.points, source_volumes=ps.volumes)
        neumann.find_neighbours()
        records.append(_record(p.request("neumann"), neumann.pairs, neumann.radius))
    damping = None
    if p.damping == "residual":
        damping = fit_neighbourhoods(ps.points, p.method.degree, spacings)
        records.append(_record(p.request("damping"), len(damping.indices), float(damping.radius.max())))
    surrogate = None
    if p.request("surrogate") is not None:
        surrogate = surrogate_assembly(p, placed)
        surrogate.find_neighbours()
        records.append(_record(p.request("surrogate"), surrogate.pairs, surrogate.radius))
    return Neighbourhoods(equations, neumann, damping, surrogate), records


def _record(request, pairs: int, radius: float) -> Record:
    details = {
        "purpose": request.purpose,
        "search": "cell list",
        "radius": radius,
        "reach_dx": request.reach_dx,
        "pairs": pairs,
    }
    return Record("neighbours", details, f"neighbours: {request.describe()}, {pairs} pairs")
