"""One rank's share of the particles: its owned particles first, then its halo, with the
boundary rows of the owned ones, as the serial stages take them.

On a box lattice each rank places its own share (:mod:`sphkit.distributed.blocks`). Elsewhere
the root places every particle once (the serial particles stage), partitions them
(:mod:`sphkit.distributed.partition`) and scatters each rank its :class:`Share`. A rank then runs
the serial neighbours and operators stages on its share: the rows it assembles are its owned
particles' alone (:class:`OwnedPlaced`), and the halo supplies their neighbours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import boundary as bc
from ..particles import BoundaryNodes, ParticleSet, lattice_axes
from ..pipeline.particles import Placed
from ..pipeline.plan import DEFAULT_N, Plan
from .partition import Partition


@dataclass(frozen=True)
class Share:
    """One rank's particles: ``points``, ``volumes`` (and ``spacings`` where they vary)
    of its ``owned`` particles followed by its halo, each particle's ``original`` index in the
    placed set and ``global_numbers`` (its row and column of the distributed system), the
    boundary rows of the owned particles (local indices) and their boundary ``nodes`` (on
    the parts they touch: the rows of a condition that depends on time follow from them), the
    placed set's ``spacing`` and the total particle count ``n_total``."""

    points: np.ndarray
    volumes: np.ndarray
    spacings: np.ndarray | None
    owned: int
    original: np.ndarray
    global_numbers: np.ndarray
    rows: bc.BoundaryRows
    nodes: BoundaryNodes
    spacing: float
    n_total: int


@dataclass(frozen=True)
class OwnedPlaced(Placed):
    """A rank's :class:`~sphkit.pipeline.particles.Placed`: the serial stages assemble the
    equation at its owned particles only (the first ``owned``), never at the halo."""

    owned: int = 0

    @property
    def row_count(self) -> int:
        """The owned particles carry the rows; the halo's are other ranks'."""
        return self.owned


def shares(placed: Placed, part: Partition, parts: tuple[str, ...]) -> list[Share]:
    """Every rank's share of `placed` (on the root), whose boundary `parts` are named."""
    ps, rows = placed.particles, placed.rows
    assert rows is not None
    nodes = ps.boundary_nodes(parts)
    numbers = part.global_numbers()
    n = len(ps.points)
    out = []
    for own, halo in zip(part.parts, part.halos, strict=True):
        local = np.concatenate([own, halo])
        position = np.full(n, -1, dtype=np.int64)
        position[own] = np.arange(len(own))
        d = position[rows.dirichlet]
        kept_d = d >= 0
        q = position[rows.neumann]
        kept_n = q >= 0
        owned_rows = bc.BoundaryRows(
            d[kept_d],
            rows.dirichlet_values[kept_d],
            q[kept_n],
            rows.normals[kept_n],
            rows.neumann_values[kept_n],
        )
        out.append(
            Share(
                points=ps.points[local],
                volumes=ps.volumes[local],
                spacings=None if ps.spacings is None else ps.spacings[local],
                owned=len(own),
                original=local,
                global_numbers=numbers[local],
                rows=owned_rows,
                nodes=owned_nodes(nodes, position),
                spacing=ps.spacing,
                n_total=n,
            )
        )
    return out


def placed_of(share: Share) -> OwnedPlaced:
    """The share as the serial neighbours and operators stages take it."""
    ps = ParticleSet(share.points, share.volumes, share.spacing, spacings=share.spacings, boundary=share.nodes)
    return OwnedPlaced(ps, share.rows, None, owned=share.owned)


def owned_nodes(nodes: BoundaryNodes, position: np.ndarray) -> BoundaryNodes:
    """The entries of `nodes` on owned particles, ``position[i]`` the local index of particle
    i (-1 where it is not owned), on the parts they touch (:func:`touched`)."""
    local = position[nodes.index]
    keep = local >= 0
    return touched(BoundaryNodes(local[keep], nodes.part[keep], nodes.normals[keep], nodes.parts))


def touched(nodes: BoundaryNodes) -> BoundaryNodes:
    """`nodes` with only the parts some entry is on, in their order: a rank's particles touch
    some parts of the boundary, and the others' conditions are other ranks' rows."""
    present = np.unique(nodes.part)
    return BoundaryNodes(
        nodes.index, np.searchsorted(present, nodes.part), nodes.normals, tuple(nodes.parts[k] for k in present)
    )


def halo_width(p: Plan, lattice: bool = False) -> float:
    """How far past its part a rank must see: the widest of the plan's neighbour searches (a
    length, at the largest spacing). A search that widens where it finds too few neighbours
    counts its widenings: on the plan's uniform box lattice (`lattice`) those its corner
    particle, the one with the fewest neighbours, takes; elsewhere every one it may take. One
    more of slack either way. The residual damping couples each row to the fits of its fit
    neighbours, so it needs twice its widest fit radius."""
    uniform = lattice and p.layout == "lattice" and p.region is None
    width = 0.0
    for request in p.requests:
        reach = request.reach_dx
        if request.needed:
            widenings = _corner_widenings(p, request) if uniform else request.widenings
            reach *= request.widen ** (widenings + 1)
        else:
            reach *= request.widen**request.widenings  # weak equation rows refitted wider
        if request.purpose == "damping":
            reach *= 2.0
        width = max(width, reach * p.spacing)
    return width


def _corner_widenings(p: Plan, request) -> int:
    """The widenings the search `request` takes at a corner of the plan's box lattice: the
    fewest for its reach to hold ``request.needed`` particles besides the corner's own."""
    n = DEFAULT_N if p.method.n is None else p.method.n
    axes = [x for x, _ in lattice_axes(p.problem.domain, n, nodes=p.nodes, layout=p.layout)]
    steps = [float(x[1] - x[0]) if len(x) > 1 else 0.0 for x in axes]
    for k in range(request.widenings + 1):
        r = request.reach_dx * p.spacing * request.widen**k
        # the squared distances from the corner to the lattice's points within r along every axis
        offsets = [
            (np.arange(min(len(x), int(r / d) + 1 if d > 0 else 1)) * d) ** 2 for x, d in zip(axes, steps, strict=True)
        ]
        squared = np.zeros(())
        for o in offsets:
            squared = np.add.outer(squared, o)
        if int(np.count_nonzero(squared <= r * r * (1 + 1e-9))) - 1 >= request.needed:
            return k
    return request.widenings
