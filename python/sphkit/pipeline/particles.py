"""The particles stage: the particles and volumes, which of them carry which boundary condition,
and the ghosts where the treatment mirrors particles."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import boundary as bc
from .. import geometry
from ..particles import ParticleSet, make_particles
from .plan import DEFAULT_N, Plan
from .run import Record


@dataclass(frozen=True)
class Placed:
    """The particles stage's product: the particle set; with boundary rows, the rows that carry
    a condition (values at the time the stage was given); with ghosts, the mirror images."""

    particles: ParticleSet
    rows: bc.BoundaryRows | None
    ghosts: bc.Ghosts | None

    @property
    def row_count(self) -> int:
        """How many rows of the system the particles carry: the first ``row_count`` (all)."""
        return len(self.particles.points)

    @property
    def equations(self) -> np.ndarray:
        """The particles whose rows carry the equation (all of them with ghosts)."""
        n = self.row_count
        return np.arange(n) if self.rows is None else self.rows.equations(n)


def place_particles(p: Plan, given: ParticleSet | None = None, t: float | None = None) -> tuple[Placed, list[Record]]:
    """The particles stage: the layout of the method (or the `given` set), checked for
    coinciding particles; the boundary rows (their values at time `t`, for a time-dependent
    problem), or the ghosts when the treatment wants them."""
    m = p.method
    if given is not None:
        ps = given
    elif p.region is not None:
        spacing = m.spacing if m.spacing is not None else p.spacing
        ps = geometry.generate_particles(p.region, spacing, layout=p.layout, seed=m.seed)
    else:
        n = DEFAULT_N if m.n is None else m.n
        ps = make_particles(p.problem.domain, n, nodes=p.nodes, layout=p.layout, jitter=m.jitter, seed=m.seed)
    # a lattice on a box cannot coincide with itself; every other set is checked
    on_box_lattice = given is None and p.region is None and p.layout == "lattice"
    dup = np.empty(0, dtype=np.int64) if on_box_lattice else _duplicates(ps.points, ps.spacing)
    if dup.size:
        raise ValueError(
            f"particles: {dup.size} particle(s) coincide with another (first index {int(dup[0])}): "
            "remove duplicated particles; coinciding particles give identical rows and a singular system"
        )
    records = [placement_record(p, len(ps.points), ps.spacing, ps.report)]
    rows = ghosts = None
    if m.boundary == "ghost":
        ghosts = bc.mirror_ghosts(ps.points, p.problem.domain, p.problem.boundary, p.reach)
        records.append(Record("particles", {"ghosts": len(ghosts)}, f"ghosts: {len(ghosts)}"))
    else:
        rows = bc.boundary_rows(ps.points, ps.boundary_nodes(p.problem.parts), p.problem.boundary, t)
    return Placed(ps, rows, ghosts), records


def placement_record(p: Plan, count: int, spacing: float, report: dict | None = None) -> Record:
    """The particles stage's record of the `count` particles it placed (`report`: what a
    generator on a geometry says of them)."""
    dim = p.problem.dim
    details = {"count": count, "layout": p.layout, "nodes": p.nodes, "dim": dim, "spacing": spacing}
    text = f"particles: {count} ({p.layout}, {p.nodes} nodes, {dim}D)"
    if report:
        details.update({k: v for k, v in report.items() if k != "layout"})
        text = f"particles: {count} ({report['generator']}: {report['boundary']} on the boundary, {dim}D)"
    return Record("particles", details, text)


def _duplicates(points: np.ndarray, spacing: float) -> np.ndarray:
    """Indices of particles closer than 1e-9 spacings to an earlier one (sorted-order check)."""
    order = np.lexsort(points.T[::-1])
    q = points[order]
    close = np.all(np.abs(np.diff(q, axis=0)) <= 1e-9 * spacing, axis=1)
    return np.sort(order[1:][close])
