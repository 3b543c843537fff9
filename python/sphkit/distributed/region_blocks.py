"""Region blocks: each rank places its own part of the lattice a geometry's interior is filled
from (``layout="lattice"``), so that no rank holds every particle.

The serial generation (:func:`sphkit.geometry.generate_particles`) places the boundary
particles, then keeps the points of a square lattice that lie inside, in 'ij' order. Here
every rank prepares the same generation (its checks and the boundary particles, which number
as the boundary's area, not the domain's volume), splits the interior lattice into index
boxes as :func:`sphkit.distributed.blocks.blocks` does, and tests only the lattice points of
its own box and its halo. A box owns the interior points of its index box and the boundary
particles in its territory (the space between the midpoints of its first and last layers and
its neighbours'). The kept points per lattice line of every box, gathered, number each
particle as its owner numbers it and as the serial stage does.
"""

from __future__ import annotations

import numpy as np

from ..geometry.generate import Prepared, interior_axes, interior_kept, prepare
from ..pipeline.plan import Plan
from .blocks import blocks, rows_on
from .comm import collectively
from .local import Share, owned_nodes


def takes_region_lattice(p: Plan) -> bool:
    """Whether the plan's particles are a geometry's lattice each rank can place its part of:
    ``layout="lattice"`` on a region, at a uniform spacing, with boundary rows."""
    return (
        p.region is not None
        and p.layout == "lattice"
        and p.method.boundary == "rows"
        and not callable(p.method.spacing)
    )


def region_share(comm, p: Plan, width: float, t: float | None = None) -> tuple[Share, dict]:
    """This rank's share of the plan's region lattice (see the module docs): its particles,
    boundary first, then its halo, the other ranks' particles within `width` of its
    territory, with the boundary rows of its own particles (their values at time `t`); and
    the generation's report, as the serial generator gives it. Collective; ValueError on
    every rank when a rank would own no particle."""
    rank, ranks = comm.Get_rank(), comm.Get_size()
    domain = p.region
    spacing = p.method.spacing if p.method.spacing is not None else p.spacing
    g, axes, boxes, owner = collectively(comm, _prepared, domain, spacing, ranks)
    own = boxes[rank]
    mine = collectively(comm, _kept_box, domain, g, axes, own)
    counts = comm.allgather(mine.reshape(-1, mine.shape[-1]).sum(axis=1).astype(np.int64))
    # every box's boundary particles and kept interior points: its particles, its numbers' offset
    boundary_owned = np.bincount(owner, minlength=ranks)
    interior_owned = np.array([int(c.sum()) for c in counts])
    sizes = boundary_owned + interior_owned
    empty = np.flatnonzero(sizes == 0)
    if empty.size:
        raise ValueError(
            f"partition: rank {int(empty[0])} of {ranks} would own no particle of the region (its block of the lattice "
            "lies outside it): use fewer ranks or more particles"
        )
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    numbering = _Numbering(axes, boxes, counts, len(g.points), offsets, boundary_owned)
    return collectively(comm, _share, p, g, axes, boxes, owner, numbering, rank, width, t)


def _prepared(domain, spacing, ranks: int):
    g = prepare(domain, spacing)
    axes = interior_axes(domain, g)
    boxes = blocks(axes, ranks)
    return g, axes, boxes, _owners(g.points, axes, boxes)


def _kept_box(domain, g: Prepared, axes, box) -> np.ndarray:
    """Which lattice points of the index `box` the generation keeps, as an array of the box's
    shape."""
    shape = tuple(b - a for a, b in box)
    points = _points(axes, box)
    return interior_kept(domain, g, points).reshape(shape) if len(points) else np.zeros(shape, dtype=bool)


def _points(axes, box) -> np.ndarray:
    grids = np.meshgrid(*[x[a:b] for x, (a, b) in zip(axes, box, strict=True)], indexing="ij")
    return np.stack([v.ravel() for v in grids], axis=1)


def _territory(axes, box) -> tuple[np.ndarray, np.ndarray]:
    """The box's space: from the midpoint between its first layer and the one before (or
    -inf) to the midpoint between its last layer and the one after (or +inf), per axis."""
    lo = [-np.inf if a == 0 else 0.5 * (x[a - 1] + x[a]) for x, (a, _) in zip(axes, box, strict=True)]
    hi = [np.inf if b == len(x) else 0.5 * (x[b - 1] + x[b]) for x, (_, b) in zip(axes, box, strict=True)]
    return np.array(lo), np.array(hi)


def _owners(points: np.ndarray, axes, boxes) -> np.ndarray:
    """The box whose territory holds each of `points` (the territories tile space)."""
    owner = np.full(len(points), -1, dtype=np.int64)
    for q, box in enumerate(boxes):
        lo, hi = _territory(axes, box)
        owner[np.all((points >= lo) & (points < hi), axis=1)] = q
    return owner


class _Numbering:
    """Each kept interior lattice point's number, in its owner's order (offset, boundary
    particles first) and in the serial order (every boundary particle first), from every
    box's kept points per lattice line (a line: all indices but the last)."""

    def __init__(self, axes, boxes, counts, boundary: int, offsets: np.ndarray, boundary_owned: np.ndarray):
        self.axes, self.boxes, self.boundary = axes, boxes, boundary
        self.offsets, self.boundary_owned = offsets, boundary_owned
        self.line_shape = tuple(len(x) for x in axes[:-1])
        # the kept points of each whole line, and of each box's part of it
        self.per_box = []
        total = np.zeros(self.line_shape, dtype=np.int64)
        for box, c in zip(boxes, counts, strict=True):
            lines = c.reshape(tuple(b - a for a, b in box[:-1]))
            self.per_box.append(lines)
            total[tuple(slice(a, b) for a, b in box[:-1])] += lines
        # the kept points of the lines before each line, in 'ij' order
        flat = total.ravel()
        self.before_line = (np.cumsum(flat) - flat).reshape(self.line_shape)

    def numbers(self, q: int, index: np.ndarray, kept_before: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The owner's numbers and the serial indices of box `q`'s kept points at the
        multi-indices `index` (one row each), `kept_before` of which come before each in its
        line within the box."""
        box = self.boxes[q]
        corner = np.array([a for a, _ in box[:-1]], dtype=np.int64)
        lines = self.per_box[q]
        # within the box: its lines before this one, in 'ij' order within the box
        flat = lines.ravel()
        before_in_box = (np.cumsum(flat) - flat).reshape(lines.shape)
        line = tuple((index[:, :-1] - corner).T)
        owned = self.offsets[q] + self.boundary_owned[q] + before_in_box[line] + kept_before
        # serially: every line before, then the boxes before this one along the same line
        whole = tuple(index[:, :-1].T)
        serial = self.boundary + self.before_line[whole] + kept_before
        start = box[-1][0]
        for r, other in enumerate(self.boxes):
            if other[-1][1] <= start:
                inside = np.all(
                    [(i >= a) & (i < b) for i, (a, b) in zip(index[:, :-1].T, other[:-1], strict=True)], axis=0
                )
                if inside.any():
                    o = np.array([a for a, _ in other[:-1]], dtype=np.int64)
                    serial[inside] += self.per_box[r][tuple((index[inside, :-1] - o).T)]
        return owned, serial


def _share(
    p: Plan, g: Prepared, axes, boxes, owner, numbering: _Numbering, rank: int, width: float, t
) -> tuple[Share, dict]:
    domain = p.region
    assert domain is not None  # takes_region_lattice
    own = boxes[rank]
    lo, hi = _territory(axes, own)
    reach_lo, reach_hi = lo - width * (1 + 1e-9), hi + width * (1 + 1e-9)
    # boundary particles: this rank's in the order of the boundary, then those of its halo
    near = np.all((g.points >= reach_lo) & (g.points <= reach_hi), axis=1)
    mine_b = np.flatnonzero(owner == rank)
    halo_b = np.flatnonzero(near & (owner != rank))
    position = np.full(len(g.points), -1, dtype=np.int64)
    position[mine_b] = np.arange(len(mine_b))
    place = np.empty(len(g.points), dtype=np.int64)  # each boundary particle's place among its owner's
    for q in range(len(boxes)):
        held = np.flatnonzero(owner == q)
        place[held] = np.arange(len(held))
    b_numbers = numbering.offsets[owner] + place
    # interior points: every box's kept lattice points within reach, each with its numbers
    parts_points, parts_owned, parts_serial, is_mine = [], [], [], []
    for q, box in enumerate(boxes):
        window = []
        for x, (a, b), low, high in zip(axes, box, reach_lo, reach_hi, strict=True):
            window.append(
                (max(a, int(np.searchsorted(x, low, "left"))), min(b, int(np.searchsorted(x, high, "right"))))
            )
        if any(a >= b for a, b in window):
            continue
        # the whole of the box's last axis on those lines: a point's place counts the kept before it
        lines = [*window[:-1], box[-1]]
        kept = _kept_box(domain, g, axes, lines)
        before = np.cumsum(kept, axis=-1) - kept
        grids = np.meshgrid(*[np.arange(a, b) for a, b in lines], indexing="ij")
        index = np.stack([v.ravel() for v in grids], axis=1)
        last = index[:, -1]
        take = kept.ravel() & (last >= window[-1][0]) & (last < window[-1][1])
        owned, serial = numbering.numbers(q, index[take], before.ravel()[take])
        parts_points.append(np.stack([axes[a][index[take, a]] for a in range(len(axes))], axis=1))
        parts_owned.append(owned)
        parts_serial.append(serial)
        is_mine.append(np.full(int(take.sum()), q == rank))
    pts = np.concatenate(parts_points)
    mine_i = np.concatenate(is_mine)
    owned_n, serial_n = np.concatenate(parts_owned), np.concatenate(parts_serial)
    order = np.argsort(owned_n[mine_i], kind="stable")  # this rank's interior points in its own order
    own_points = np.vstack([g.points[mine_b], pts[mine_i][order]])
    halo_points = np.vstack([g.points[halo_b], pts[~mine_i]])
    points = np.vstack([own_points, halo_points])
    numbers = np.concatenate([b_numbers[mine_b], owned_n[mine_i][order], b_numbers[halo_b], owned_n[~mine_i]])
    original = np.concatenate([mine_b, serial_n[mine_i][order], halo_b, serial_n[~mine_i]])
    n_total = int(numbering.offsets[-1])
    volumes = np.full(len(points), domain.measure / n_total)
    walls = owned_nodes(g.nodes, position)
    rows = rows_on(own_points, walls, p.problem.boundary, t)
    share = Share(
        points=np.ascontiguousarray(points),
        volumes=volumes,
        spacings=None,
        owned=len(own_points),
        original=original,
        global_numbers=numbers,
        rows=rows,
        nodes=walls,
        spacing=g.largest,
        n_total=n_total,
    )
    report = {
        "generator": "lattice",
        "layout": "lattice",
        "seed": int(p.method.seed),
        "spacing": g.largest,
        "boundary": len(g.points),
        "interior": n_total - len(g.points),
        "domain": domain.describe(),
    }
    return share, report
