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
from ..particles import ParticleSet
from ..pipeline.particles import Placed
from ..pipeline.plan import Plan
from .partition import Partition


@dataclass(frozen=True)
class Share:
    """One rank's particles: ``points``, ``volumes`` (and ``spacings`` where they vary)
    of its ``owned`` particles followed by its halo, each particle's ``original`` index in the
    placed set and ``global_numbers`` (its row and column of the distributed system), the
    boundary rows of the owned particles (local indices), the placed set's ``spacing`` and
    the total particle count ``n_total``."""

    points: np.ndarray
    volumes: np.ndarray
    spacings: np.ndarray | None
    owned: int
    original: np.ndarray
    global_numbers: np.ndarray
    rows: bc.BoundaryRows
    spacing: float
    n_total: int


@dataclass(frozen=True)
class OwnedPlaced(Placed):
    """A rank's :class:`~sphkit.pipeline.particles.Placed`: the serial stages assemble the
    equation at its owned particles only (the first ``owned``), never at the halo."""

    owned: int = 0

    @property
    def equations(self) -> np.ndarray:
        """The owned particles whose rows carry the equation."""
        assert self.rows is not None  # a share always has boundary rows (ghosts are refused)
        return self.rows.equations(self.owned)


def shares(placed: Placed, part: Partition) -> list[Share]:
    """Every rank's share of `placed` (on the root)."""
    ps, rows = placed.particles, placed.rows
    assert rows is not None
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
                spacing=ps.spacing,
                n_total=n,
            )
        )
    return out


def placed_of(share: Share) -> OwnedPlaced:
    """The share as the serial neighbours and operators stages take it."""
    ps = ParticleSet(share.points, share.volumes, share.spacing, spacings=share.spacings)
    return OwnedPlaced(ps, share.rows, None, owned=share.owned)


def halo_width(p: Plan) -> float:
    """How far past its part a rank must see: the widest of the plan's neighbour searches (a
    length, at the largest spacing). The residual damping couples each row to the fits of
    its fit neighbours, so it needs twice its widest fit radius."""
    width = 0.0
    for request in p.requests:
        reach = request.reach_dx
        if request.needed:
            # widened up to `widenings` times, with one more `widen` of slack
            reach *= request.widen ** (request.widenings + 1)
        if request.purpose == "damping":
            reach *= 2.0
        width = max(width, reach * p.spacing)
    return width
