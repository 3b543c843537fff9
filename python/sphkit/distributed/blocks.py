"""Lattice blocks: each rank places its own part of a box lattice, so that no rank holds every
particle.

A box lattice is a tensor grid of ``n`` points per axis, numbered in 'ij' order (the serial
particles stage's order). Its parts are index boxes, split as the coordinate bisection of
:mod:`sphkit.distributed.partition` splits points: along the longest side, at the index that
gives each side its share of the ranks. Every rank computes all the boxes (one per rank, from
the lattice's axes alone) and places only its own particles and its halo: the particles of the
other boxes whose every coordinate lies within the halo width of its box's range.
"""

from __future__ import annotations

import numpy as np

from .. import boundary as bc
from ..particles import BoundaryNodes, ParticleSet, lattice_axes, lattice_spacing
from ..pipeline.plan import DEFAULT_N, Plan
from .local import Share, touched

#: the layouts whose particles a rank can place alone (the jittered one draws every particle
#: from one random stream, which a rank cannot enter at its own particles)
LAYOUTS = ("lattice", "clustered")


def takes_lattice(p: Plan) -> bool:
    """Whether the plan's particles are a box lattice each rank can place its part of."""
    return p.region is None and p.layout in LAYOUTS and p.method.boundary == "rows"


def blocks(axes: list[np.ndarray], ranks: int) -> list[list[tuple[int, int]]]:
    """The index box ``[(start, stop) per axis]`` of each of `ranks` parts of the lattice whose
    coordinates along each axis are `axes`, by recursive bisection (deterministic), in rank
    order. ValueError when a rank would be empty."""
    total = int(np.prod([len(x) for x in axes]))
    if total < ranks:
        raise ValueError(
            f"partition: {total} particles cannot give each of {ranks} ranks a particle (a rank would be empty): "
            "use fewer ranks or more particles"
        )
    out: list[list[tuple[int, int]]] = []

    def split(box: list[tuple[int, int]], k: int) -> None:
        if k == 1:
            out.append(box)
            return
        # the longest side that has two layers to split between
        sides = [(axes[a][stop - 1] - axes[a][start], a) for a, (start, stop) in enumerate(box) if stop - start > 1]
        _, axis = max(sides)
        start, stop = box[axis]
        left = k // 2
        cut = start + min(max(round((stop - start) * left / k), 1), stop - start - 1)
        layer = int(np.prod([b - a for a, b in box])) // (stop - start)
        if (cut - start) * layer < left or (stop - cut) * layer < k - left:
            raise ValueError(
                f"partition: a block of {layer * (stop - start)} particles cannot give each of its {k} ranks a "
                "particle (a rank would be empty): use fewer ranks or more particles"
            )
        split([*box[:axis], (start, cut), *box[axis + 1 :]], left)
        split([*box[:axis], (cut, stop), *box[axis + 1 :]], k - left)

    split([(0, len(x)) for x in axes], ranks)
    return out


def lattice_share(p: Plan, rank: int, ranks: int, width: float, t: float | None = None) -> Share:
    """Rank `rank`'s share of the plan's box lattice: its block's particles (in 'ij' order),
    then its halo (the other blocks' particles within `width` of its block, along every axis),
    with the boundary rows of its own particles (their values at time `t`), as
    :func:`sphkit.distributed.local.shares` makes them from the whole placed set."""
    domain, parts = p.problem.domain, p.problem.parts
    n = DEFAULT_N if p.method.n is None else p.method.n
    dim = p.problem.dim
    axes = lattice_axes(domain, n, nodes=p.nodes, layout=p.layout)
    coordinates = [x for x, _ in axes]
    boxes = blocks(coordinates, ranks)
    own = boxes[rank]
    # the halo's index range along each axis: every layer within `width` of the block's range
    reach = []
    for x, (start, stop) in zip(coordinates, own, strict=True):
        lo, hi = x[start] - width * (1 + 1e-9), x[stop - 1] + width * (1 + 1e-9)
        reach.append((int(np.searchsorted(x, lo, "left")), int(np.searchsorted(x, hi, "right"))))
    owned = _indices(own)
    around = _indices(reach)
    inside = np.all([(i >= a) & (i < b) for i, (a, b) in zip(around.T, own, strict=True)], axis=0)
    local = np.concatenate([owned, around[~inside]])
    shape = (n,) * dim
    points = np.stack([coordinates[a][local[:, a]] for a in range(dim)], axis=1)
    volumes = np.prod(np.stack([axes[a][1][local[:, a]] for a in range(dim)], axis=1), axis=1)
    sizes = [int(np.prod([b - a for a, b in box])) for box in boxes]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    numbers = np.empty(len(local), dtype=np.int64)
    # each particle's number is its place in its owner's block, after the blocks before it
    for q, box in enumerate(boxes):
        held = np.all([(i >= a) & (i < b) for i, (a, b) in zip(local.T, box, strict=True)], axis=0)
        corner = np.array([a for a, _ in box])
        extent = tuple(b - a for a, b in box)
        numbers[held] = offsets[q] + np.ravel_multi_index(tuple((local[held] - corner).T), extent)
    on_wall = np.zeros((len(owned), 2 * dim), dtype=bool)
    if p.nodes == "boundary":
        for a in range(dim):
            on_wall[:, 2 * a] = owned[:, a] == 0
            on_wall[:, 2 * a + 1] = owned[:, a] == n - 1
    mine = ParticleSet(
        points[: len(owned)], volumes[: len(owned)], lattice_spacing(domain, n, p.nodes), on_wall=on_wall
    )
    walls = touched(mine.boundary_nodes(parts))
    rows = rows_on(mine.points, walls, p.problem.boundary, t)
    return Share(
        points=points,
        volumes=volumes,
        spacings=None,
        owned=len(owned),
        original=np.ravel_multi_index(tuple(local.T), shape),
        global_numbers=numbers,
        rows=rows,
        nodes=walls,
        spacing=mine.spacing,
        n_total=int(offsets[-1]),
    )


def rows_on(points: np.ndarray, walls: BoundaryNodes, conditions: dict, t: float | None) -> bc.BoundaryRows:
    """The boundary rows of a block's particles on the `walls` they touch (the parts some
    entry is on): those of the whole set's, as every particle's row depends on its own walls
    alone (their order kept: a corner takes the first Neumann wall's normal)."""
    if not walls.parts:
        dim = points.shape[1]
        none = np.empty(0, dtype=np.int64)
        return bc.BoundaryRows(none, np.empty(0), none, np.empty((0, dim)), np.empty(0))
    return bc.boundary_rows(points, walls, {name: conditions[name] for name in walls.parts}, t)


def _indices(box: list[tuple[int, int]]) -> np.ndarray:
    """The multi-indices of the index box, one row each, in 'ij' order."""
    grids = np.meshgrid(*[np.arange(a, b) for a, b in box], indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)
