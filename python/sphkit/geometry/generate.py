"""Particles on any domain: boundary particles with their normals and parts, and an interior
that fills the domain with a guaranteed minimum separation.

:func:`generate_particles` places the boundary particles (:meth:`Domain.sample_boundary`),
merges those two parts share (corners) and thins those that crowd where combined domains
meet, then fills the interior in Rust: ``layout="front"`` grows it outward from the boundary
particles (:func:`sphkit._native.advancing_front`, after Slak & Kosec 2019), each particle
proposing candidates one local spacing away, so no two particles are closer than the spacing
at the older one; ``layout="lattice"`` keeps the points of a square lattice that lie inside
(uniform spacing only). :func:`quality` measures the result.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from .. import _native
from .._validate import real_array
from ..particles import BoundaryNodes, ParticleSet
from .domain import Domain, SpacingField, lattice

LAYOUTS: tuple[str, ...] = ("front", "lattice")
#: candidates each particle proposes (Slak & Kosec use about this many in 2D)
CANDIDATES = {2: 12, 3: 40}
#: the background grid (spacing and distance) has cells of this many smallest spacings...
FIELD_CELL = 2.0
#: ...and at most this many nodes, or this many per expected particle if fewer (a refined
#: spacing's grid follows its typical spacing, not its smallest)
FIELD_NODES = 1 << 20
FIELD_NODES_PER_PARTICLE = 4
#: a refinement narrower than this many cells of the probe or background grid gets cells of
#: its radius over this many (the probe grid adds a patch of them about its point)
REFINEMENT_CELLS = 4
#: an interior particle closer than this many local spacings to the boundary is dropped
BOUNDARY_CLEARANCE = 0.5
#: boundary particles of two parts closer than this many spacings are one (where domains meet)
BOUNDARY_MERGE = 0.5
#: the most particles a generation may make before it refuses (a MemoryError-sized request)
MAX_PARTICLES = 50_000_000


def spacing_field(spacing, dim: int) -> tuple[SpacingField, bool]:
    """`spacing` (a positive length, or a function of (N, d) points returning one per point) as
    a checked function, and whether it is uniform."""
    if callable(spacing):

        def field(points):
            s = real_array(spacing(points), "spacing's values")
            if s.shape == ():
                s = np.full(len(points), float(s))
            if s.shape != (len(points),):
                raise ValueError(f"spacing must return one value per point ({len(points)},), got {s.shape}")
            if not np.all(np.isfinite(s) & (s > 0)):
                bad = int(np.flatnonzero(~(np.isfinite(s) & (s > 0)))[0])
                raise ValueError(f"spacing must be positive and finite, got {s[bad]} at {points[bad].tolist()}")
            return s

        return field, False
    if isinstance(spacing, bool) or not isinstance(spacing, numbers.Real):
        raise TypeError(f"spacing must be a length or a function of the points, got {type(spacing).__name__}")
    value = float(spacing)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"spacing must be finite and > 0, got {value}")
    return (lambda points: np.full(len(points), value)), True


@dataclass(frozen=True)
class Refinement:
    """A spacing that shrinks toward ``point``: ``spacing * factor`` there, growing as
    ``(r / radius)^power`` (linearly by default) to ``spacing`` at ``radius`` from it and beyond:
    spacing * (factor + (1 - factor) * min(r / radius, 1)^power).

    The radius must be at least the spacing: the advancing front proposes particles one local
    spacing apart, and steps over a refinement narrower than the spacing around it."""

    spacing: float
    point: tuple[float, ...]
    factor: float
    radius: float
    power: float = 1.0

    def __post_init__(self):
        if isinstance(self.spacing, bool) or not isinstance(self.spacing, numbers.Real):
            raise TypeError(f"refine spacing must be a length, got {type(self.spacing).__name__}")
        if not (np.isfinite(self.spacing) and self.spacing > 0):
            raise ValueError(f"refine spacing must be finite and > 0, got {self.spacing}")
        if not (0 < self.factor <= 1):
            raise ValueError(f"refine factor must be in (0, 1], got {self.factor}")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"refine radius must be finite and > 0, got {self.radius}")
        if not np.all(np.isfinite(real_array(self.point, "refine point"))):
            raise ValueError(f"refine point must be finite, got {list(self.point)}")
        if not (np.isfinite(self.power) and self.power > 0):
            raise ValueError(f"refine power must be finite and > 0, got {self.power}")
        if self.radius < self.spacing:
            raise ValueError(
                f"refine radius {self.radius:g} is below the spacing {self.spacing:g}: the advancing front, placing "
                f"particles a spacing apart, would step over it; use a radius >= {self.spacing:g}"
            )

    def __call__(self, points: np.ndarray) -> np.ndarray:
        r = np.linalg.norm(points - np.asarray(self.point), axis=1)
        return self.spacing * (self.factor + (1 - self.factor) * np.minimum(r / self.radius, 1.0) ** self.power)


@dataclass(frozen=True)
class _Grid:
    """The background grid: nodes lo + cell * k, `shape` per axis."""

    lo: np.ndarray
    cell: float
    shape: tuple[int, ...]

    def nodes(self) -> np.ndarray:
        axes = [self.lo[a] + self.cell * np.arange(n) for a, n in enumerate(self.shape)]
        return lattice(axes)


def _background(
    domain: Domain, spacing: SpacingField, smallest_guess: float, expected: float, refinements=()
) -> tuple[_Grid, np.ndarray, np.ndarray]:
    """The grid, the signed distance at its nodes and the spacing there (the largest spacing
    near the domain stands in where the domain is far). A cell is at most a
    :data:`REFINEMENT_CELLS`-th of each refinement's radius, so that the front sees it."""
    lo, hi = domain.bounds()
    extent = hi - lo
    nodes_wanted = min(FIELD_NODES, max(FIELD_NODES_PER_PARTICLE * expected, 4096))
    cell = max(FIELD_CELL * smallest_guess, float(np.prod(extent) / nodes_wanted) ** (1 / domain.dim))
    coarse = cell
    for r in refinements:
        cell = min(cell, r.radius / REFINEMENT_CELLS)
    pad = 2 * cell
    shape = tuple(int(np.ceil((e + 2 * pad) / cell)) + 1 for e in extent)
    count = float(np.prod([float(n) for n in shape]))
    if cell < coarse and count > FIELD_NODES:
        radius = min(r.radius for r in refinements)
        needed = REFINEMENT_CELLS * float(np.prod(extent)) ** (1 / domain.dim) / FIELD_NODES ** (1 / domain.dim)
        raise ValueError(
            f"spacing: a refinement of radius {radius:.4g} needs a background grid of cell {cell:.4g} (the radius / "
            f"{REFINEMENT_CELLS}): {count:.3g} nodes over the domain's bounds, more than the {FIELD_NODES} sphkit "
            f"builds; use a refinement radius of at least {needed:.3g}"
        )
    grid = _Grid(lo - pad, cell, shape)
    nodes = grid.nodes()
    dist = domain.distance(nodes)
    near = dist < cell * np.sqrt(domain.dim)
    s = np.empty(len(nodes))
    s[near] = spacing(nodes[near])
    s[~near] = s[near].max()
    return grid, dist, s


def spacing_range(domain: Domain, spacing: SpacingField, refinements=()) -> tuple[float, float]:
    """The smallest and largest of the checked `spacing` (:func:`spacing_field`) on a coarse
    grid over the domain (and near its boundary), finer about the `refinements`' points."""
    return _probe(domain, spacing, refinements)[:2]


def refinements_of(spacing) -> tuple[Refinement, ...]:
    """The refinements `spacing` (as given to :func:`generate_particles`) is made of: itself
    when it is a :class:`Refinement`, else none."""
    return (spacing,) if isinstance(spacing, Refinement) else ()


def check_not_empty(domain: Domain) -> None:
    """Raise ValueError when no point of a coarse grid over `domain`'s bounds lies in it or
    within a grid cell of it: the domain is empty (a difference that removes everything)."""
    _probe_grid(domain)


def _probe_grid(domain: Domain) -> tuple[np.ndarray, float, np.ndarray]:
    """The probes of :func:`_probe`: a grid over the domain's bounds, its cell and the signed
    distances there; ValueError when none lies inside or within a cell of the domain."""
    lo, hi = domain.bounds()
    m = {2: 65, 3: 17}[domain.dim]
    pts = lattice([np.linspace(lo[a], hi[a], m) for a in range(domain.dim)])
    cell = float(np.max(hi - lo)) / (m - 1)
    d = domain.distance(pts)
    if not np.any(d < cell):
        shape = domain.describe().get("shape", type(domain).__name__)
        raise ValueError(
            f"domain: the {shape} is empty: no point of a {m}^{domain.dim} grid over its bounds lies in it or "
            "within a grid cell of it (a difference that removes everything, an intersection of disjoint shapes)"
        )
    return pts, cell, d


def _probe(domain: Domain, spacing: SpacingField, refinements=()) -> tuple[float, float, float, tuple]:
    """The spacing's smallest and largest value on a coarse grid over the domain (and near its
    boundary), the particles it makes, roughly (the box's measure times the mean of 1/s^d
    inside), and the refinements narrower than :data:`REFINEMENT_CELLS` cells of the grid
    (each adds a patch of probes, a :data:`REFINEMENT_CELLS`-th of its radius apart, about its
    point). Raises ValueError when no probe lies inside or near the domain: it is empty."""
    lo, hi = domain.bounds()
    pts, cell, d = _probe_grid(domain)
    narrow = tuple(r for r in refinements if r.radius < REFINEMENT_CELLS * cell)
    patch = lattice([np.linspace(-1.0, 1.0, 2 * REFINEMENT_CELLS + 1)] * domain.dim)
    extra = [np.asarray(r.point, float) + r.radius * patch for r in narrow if len(r.point) == domain.dim]
    near = d < cell
    s = spacing(pts[near])
    inside = d[near] < 0
    with np.errstate(over="ignore", divide="ignore"):  # a spacing too small for 1/s^d: inf, refused later
        density = np.sum(1 / s[inside] ** domain.dim) / len(pts) if np.any(inside) else 0.0
        expected = float(np.prod(hi - lo) * density)
    smallest, largest = float(s.min()), float(s.max())
    if extra:
        more = np.vstack(extra)
        more = more[domain.distance(more) < cell]
        if len(more):
            t = spacing(more)
            smallest, largest = min(smallest, float(t.min())), max(largest, float(t.max()))
    return smallest, largest, expected, narrow


def _merge_boundary(sample, spacing: SpacingField) -> tuple[np.ndarray, BoundaryNodes]:
    """One particle per boundary point: entries at the same place (corners) become entries of
    one particle; particles closer than BOUNDARY_MERGE spacings (where domains meet) are thinned."""
    pts = np.ascontiguousarray(sample.points)
    s = spacing(pts)
    # entries at exactly the same place (each part's copy of a shared vertex) share a particle
    _, first, inverse = np.unique(pts, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # particles in the order of their first entry
    unique = first[order]
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    owner = rank[inverse.reshape(-1)]
    points = pts[unique]
    kept = _native.thin(points, BOUNDARY_MERGE * s[unique])
    renumber = np.full(len(points), -1, dtype=np.int64)
    renumber[kept] = np.arange(len(kept))
    entry = renumber[owner]
    on = entry >= 0
    nodes = BoundaryNodes(entry[on], sample.part[on], sample.normals[on], sample.parts)
    return points[kept], nodes


@dataclass(frozen=True)
class Prepared:
    """What a generation fixes before its interior: the spacing `field` (and whether it is
    `uniform`), its `smallest` and `largest` values, the particle `estimate`, the background
    grid (`grid`, the signed distance `dist` and the spacing `s_nodes` at its nodes) and the
    boundary particles (`points`, marked by `nodes`)."""

    field: SpacingField
    uniform: bool
    smallest: float
    largest: float
    estimate: float
    grid: _Grid
    dist: np.ndarray
    s_nodes: np.ndarray
    points: np.ndarray
    nodes: BoundaryNodes


def prepare(domain: Domain, spacing) -> Prepared:
    """The checks and the boundary particles of a generation on `domain` at `spacing`, before
    its interior (see :func:`generate_particles` for what it raises); deterministic, so every
    rank of a distributed run prepares the same."""
    field, uniform = spacing_field(spacing, domain.dim)
    lo, hi = domain.bounds()
    smallest, largest, expected, narrow = _probe(domain, field, refinements_of(spacing))
    shortest = float(np.min(hi - lo))
    if largest > 0.5 * shortest:
        raise ValueError(
            f"spacing {largest:.4g} is larger than half the domain's smallest extent ({shortest:.4g}): "
            f"no interior particle would fit; use spacing <= {shortest / 4:.4g}"
        )
    grid, dist, s_nodes = _background(domain, field, smallest, expected, narrow)
    smallest = min(smallest, float(s_nodes.min()))
    with np.errstate(over="ignore"):  # a spacing too small for the grid: inf, refused below
        inside = s_nodes[dist < 0]
        estimate = float(len(inside) * np.mean((grid.cell / inside) ** domain.dim)) if len(inside) else 0.0
    if not estimate <= MAX_PARTICLES:
        raise MemoryError(
            f"spacing: about {estimate:.3g} particles, more than the {MAX_PARTICLES:.0e} sphkit generates; use a larger spacing"
        )
    size = domain.boundary_size(smallest)
    samples = 0.0 if size is None else size / smallest ** (domain.dim - 1)
    if not samples <= MAX_PARTICLES:
        raise MemoryError(
            f"spacing: sampling the boundary takes about {samples:.3g} points, more than the {MAX_PARTICLES:.0e} sphkit "
            "generates (a combined domain samples its operands' boundaries within its bounding box, a sphere's in "
            "the box's whole z-band); use a larger spacing"
        )
    sample = domain.sample_boundary(field, smallest)
    if len(sample.points) == 0:
        shape = domain.describe().get("shape", type(domain).__name__)
        raise ValueError(
            f"domain: the {shape} has no boundary particle left: it is empty (a difference that removes "
            "everything, an intersection of disjoint shapes), or its operands' boundaries coincide (a combination "
            "keeps each operand's boundary only where it lies strictly outside, or inside, the others)"
        )
    bpoints, nodes = _merge_boundary(sample, field)
    return Prepared(field, uniform, smallest, largest, estimate, grid, dist, s_nodes, bpoints, nodes)


def interior_axes(domain: Domain, g: Prepared) -> list[np.ndarray]:
    """The coordinates along each axis of the square lattice ``layout="lattice"`` fills the
    interior from (its points that :func:`interior_kept` keeps); ValueError for a varying
    spacing."""
    if not g.uniform:
        raise ValueError("layout 'lattice' needs a uniform spacing (a number); use layout 'front' to refine")
    lo, hi = domain.bounds()
    step = g.smallest
    return [np.arange(lo[a] + 0.5 * step, hi[a], step) for a in range(domain.dim)]


def interior_kept(domain: Domain, g: Prepared, points: np.ndarray) -> np.ndarray:
    """Which candidate interior `points` a generation keeps: those inside, at least
    :data:`BOUNDARY_CLEARANCE` local spacings from the boundary."""
    return domain.distance(points) < -BOUNDARY_CLEARANCE * g.field(points)


def generate_particles(
    domain: Domain, spacing, *, layout: str = "front", seed: int = 0, candidates: int | None = None
) -> ParticleSet:
    """Particles on `domain` about `spacing` apart (a length, or a function of the (N, d) points:
    see :class:`Refinement`): the boundary particles first, marked by part with their outward
    normals (:attr:`ParticleSet.boundary`), then the interior (`layout` "front" or "lattice",
    the module docs). Volumes are the local spacing to the power d, scaled to the domain's
    measure. Deterministic for a `seed`; `candidates` is how many each particle of the front
    proposes (default :data:`CANDIDATES`: more pack tighter and take longer). ``report``
    records the generator and the counts.

    Raises ValueError for a spacing that is not positive, one too large for the domain (no
    interior particle would fit) and a lattice with a varying spacing; MemoryError when the
    particles would number more than :data:`MAX_PARTICLES`.
    """
    if not isinstance(domain, Domain):
        raise TypeError(f"domain must be a sphkit.geometry domain, got {type(domain).__name__}")
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS} on a geometry domain, got {layout!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**64:
        raise ValueError(f"seed must be an integer in 0..2^64-1, got {seed!r}")
    proposals = CANDIDATES[domain.dim] if candidates is None else candidates
    if (
        isinstance(proposals, bool)
        or not isinstance(proposals, numbers.Integral)
        or not domain.dim <= proposals <= 10_000
    ):
        raise ValueError(f"candidates must be an integer in {domain.dim}..10000, got {candidates!r}")
    g = prepare(domain, spacing)
    field, uniform, smallest, largest, bpoints, nodes = g.field, g.uniform, g.smallest, g.largest, g.points, g.nodes
    if layout == "front":
        grid = g.grid
        corner = grid.lo.tolist()
        top = (grid.lo + grid.cell * (np.array(grid.shape) - 1)).tolist()
        margin = grid.cell * np.sqrt(domain.dim)  # the interpolated distance's error bound
        grow = _native.FrontOptions(
            margin=margin, candidates=int(proposals), seed=int(seed), max_points=int(3 * g.estimate) + 10_000
        )
        inner = _native.advancing_front(
            bpoints, (corner, top), (corner, grid.cell, list(grid.shape)), g.s_nodes, g.dist, grow
        )
    else:
        inner = lattice(interior_axes(domain, g))
    inner = inner[interior_kept(domain, g, inner)] if len(inner) else inner
    if len(inner) == 0:
        raise ValueError(f"spacing {largest:.4g} leaves no interior particle in the domain: use a smaller spacing")
    points = np.ascontiguousarray(np.vstack([bpoints, inner]))
    s = field(points)
    volumes = s**domain.dim * (domain.measure / np.sum(s**domain.dim))
    report = {
        "generator": "advancing front" if layout == "front" else "lattice",
        "layout": layout,
        "seed": int(seed),
        "spacing": {"smallest": smallest, "largest": largest} if not uniform else largest,
        "boundary": len(bpoints),
        "interior": len(inner),
        "domain": domain.describe(),
    }
    spacings = None if uniform else s
    return ParticleSet(points, volumes, largest, boundary=nodes, spacings=spacings, report=report)


@dataclass(frozen=True)
class Quality:
    """How well particles fill their domain, relative to the local spacing s(x):
    ``min_separation`` is the smallest distance between two particles over s at the one, and
    ``fill_distance`` the largest distance from a point of the domain (probed on a lattice) to
    its nearest particle over s there: 1 and about 0.6 for a hexagonal lattice of spacing s."""

    min_separation: float
    fill_distance: float
    probes: int

    def as_dict(self) -> dict:
        return {"min_separation": self.min_separation, "fill_distance": self.fill_distance, "probes": self.probes}


def quality(particles: ParticleSet, domain: Domain, spacing, *, probes: int = 1_000_000) -> Quality:
    """The :class:`Quality` of `particles` on `domain` for the `spacing` they were made with;
    the fill distance is probed at about `probes` lattice points inside the domain."""
    from scipy.spatial import cKDTree

    field, _ = spacing_field(spacing, domain.dim)
    pts = particles.points
    tree = cKDTree(pts)
    d, _ = tree.query(pts, k=2)
    separation = float(np.min(d[:, 1] / field(pts)))
    lo, hi = domain.bounds()
    step = (float(np.prod(hi - lo)) / probes) ** (1 / domain.dim)
    axes = [np.arange(lo[a] + 0.5 * step, hi[a], step) for a in range(domain.dim)]
    grid = lattice(axes)
    grid = grid[domain.contains(grid)]
    far, _ = tree.query(grid, k=1)
    return Quality(separation, float(np.max(far / field(grid))), len(grid))
