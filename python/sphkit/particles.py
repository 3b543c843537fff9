"""Particle layouts on intervals and boxes, with volumes.

Two placements, matching the two boundary treatments:

- ``nodes="boundary"`` (boundary rows): n points per axis from lo to hi inclusive, spacing
  L/(n-1); the points on a wall carry that wall's condition.
- ``nodes="cell"`` (ghosts): n cell centres per axis, spacing L/n; the walls sit half a spacing
  outside the first and last points, so mirror images of the particles are again cell centres.

Layouts: ``lattice``; ``jittered`` (each interior coordinate moved by ``jitter * dx`` times a
uniform number in [-1/2, 1/2], seeded); ``clustered`` (mapped by x -> x - alpha sin(2 pi x)/(2 pi)
on the unit interval, alpha = 0.5, so particles crowd toward the walls three to one).
Volumes are the products of per-axis spacings of the un-jittered lattice (midpoint widths for
clustered axes).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field

import numpy as np

LAYOUTS = ("lattice", "jittered", "clustered")
CLUSTER_ALPHA = 0.5


@dataclass(frozen=True)
class BoundaryNodes:
    """Which particles carry which part of the boundary: entry ``k`` puts particle
    ``index[k]`` on the part ``parts[part[k]]``, with the outward unit normal ``normals[k]``.
    A particle on several parts (a corner, a box's edge) has one entry per part."""

    index: np.ndarray
    part: np.ndarray
    normals: np.ndarray
    parts: tuple[str, ...]


@dataclass
class ParticleSet:
    """Particles and their volumes; ``spacing`` is the length h is given in units of (the
    lattice spacing; the largest spacing of a generated set); boundary particles are marked by
    ``on_wall`` on a box layout (N, 2 d: the low and high wall of each axis) or by ``boundary``
    (:class:`BoundaryNodes`); ``spacings`` is each particle's own spacing where it varies (a
    refined set: h then varies with it); ``report`` says how a generated set was made."""

    points: np.ndarray  # (N, d)
    volumes: np.ndarray  # (N,)
    spacing: float
    on_wall: np.ndarray | None = None
    boundary: BoundaryNodes | None = None
    spacings: np.ndarray | None = None
    report: dict = field(default_factory=dict)

    def boundary_nodes(self, parts: tuple[str, ...]) -> BoundaryNodes:
        """The boundary entries, from ``boundary`` or from the box walls ``on_wall`` (whose
        part names are `parts`: the sides low and high of each axis)."""
        if self.boundary is not None:
            return self.boundary
        if self.on_wall is None:
            raise ValueError("the particles mark no boundary: give on_wall (a box) or boundary (BoundaryNodes)")
        index, wall = np.nonzero(self.on_wall)
        order = np.argsort(wall, kind="stable")
        index, wall = index[order], wall[order]
        dim = self.points.shape[1]
        normals = np.zeros((len(index), dim))
        normals[np.arange(len(index)), wall // 2] = np.where(wall % 2 == 1, 1.0, -1.0)
        return BoundaryNodes(index.astype(np.int64), wall.astype(np.int64), normals, tuple(parts))


def _axis(lo, hi, n, nodes, layout):
    """Coordinates and per-point widths along one axis."""
    s = np.linspace(0.0, 1.0, n) if nodes == "boundary" else (np.arange(n) + 0.5) / n
    if layout == "clustered":
        s = s - CLUSTER_ALPHA * np.sin(2 * np.pi * s) / (2 * np.pi)
    x = lo + (hi - lo) * s
    # widths: half the distance between neighbours, walls closing the end cells
    edges = np.concatenate([[lo], 0.5 * (x[1:] + x[:-1]), [hi]])
    widths = np.diff(edges)
    return x, widths


def lattice_axes(domain, n: int, *, nodes="boundary", layout="lattice") -> list[tuple[np.ndarray, np.ndarray]]:
    """The coordinates and widths of the points along each axis of the box lattice
    :func:`make_particles` places (before any jitter): the lattice is their tensor product, in
    'ij' order, and a particle's volume the product of its widths."""
    return [_axis(lo, hi, n, nodes, layout) for lo, hi in domain]


def lattice_spacing(domain, n: int, nodes="boundary") -> float:
    """The spacing of the box lattice with `n` points per axis: the mean of the box's sides,
    each over the n - 1 intervals between its points (n cells with cell-centred nodes)."""
    lengths = [hi - lo for lo, hi in domain]
    return float(sum(lengths)) / len(domain) / ((n - 1) if nodes == "boundary" else n)


def make_particles(domain, n: int, *, nodes="boundary", layout="lattice", jitter=0.1, seed=0) -> ParticleSet:
    """Particles on the box ``domain`` = [[lo, hi], ...] with ``n`` per axis; the jittered
    layout moves each interior coordinate by up to ``jitter / 2`` spacings (``jitter`` in
    [0, 1])."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 3:
        raise ValueError(f"n must be an integer >= 3, got {n!r}")
    if isinstance(jitter, bool) or not isinstance(jitter, numbers.Real):
        raise TypeError(f"jitter must be a real number, got {type(jitter).__name__} {jitter!r}")
    if not 0 <= float(jitter) <= 1:
        raise ValueError(f"jitter must be in [0, 1] (a fraction of the spacing), got {jitter!r}")
    dim = len(domain)
    axes = lattice_axes(domain, n, nodes=nodes, layout=layout)
    if dim == 1:
        points, volumes = axes[0][0].reshape(-1, 1), axes[0][1]
    else:
        grids = np.meshgrid(*[a[0] for a in axes], indexing="ij")
        points = np.stack([g.ravel() for g in grids], axis=1)
        wgrids = np.meshgrid(*[a[1] for a in axes], indexing="ij")
        volumes = np.prod(np.stack([g.ravel() for g in wgrids], axis=1), axis=1)
    spacing = lattice_spacing(domain, n, nodes)
    lo = np.array([d[0] for d in domain], dtype=float)
    hi = np.array([d[1] for d in domain], dtype=float)
    # lo0, hi0, lo1, hi1, ...: boundary nodes are the first and last along each axis ('ij' order)
    on_wall = np.zeros((n**dim, 2 * dim), dtype=bool)
    if nodes == "boundary":
        index = np.arange(n**dim)
        for a in range(dim):
            along = (index // n ** (dim - 1 - a)) % n
            on_wall[:, 2 * a] = along == 0
            on_wall[:, 2 * a + 1] = along == n - 1
    if layout == "jittered" and float(jitter) > 0:
        rng = np.random.default_rng(seed)
        move = float(jitter) * spacing * rng.uniform(-0.5, 0.5, points.shape)
        moved = points + move
        # boundary nodes stay on their walls; nothing leaves the box
        fixed = on_wall.reshape(len(points), dim, 2).any(axis=2)
        moved = np.where(fixed, points, moved)
        points = np.clip(moved, lo + 0.01 * spacing * (nodes == "cell"), hi - 0.01 * spacing * (nodes == "cell"))
    return ParticleSet(points=np.ascontiguousarray(points), volumes=volumes, spacing=spacing, on_wall=on_wall)
