"""The primitive domains: box, disc and ball, annulus and spherical shell, polygon with holes,
and a domain given by a signed-distance function."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import _native
from .._validate import point_array, positive_scalar, real_array
from ..boundary import SIDES
from .domain import BoundarySample, Domain, SpacingField, Window, in_window, lattice

#: fine parameter steps per spacing when placing points along a curve by arc length
CURVE_RESOLUTION = 8
#: Newton steps that project a point near an implicit boundary onto it
PROJECTION_STEPS = 4
#: points per axis of the grid that checks an implicit domain is not empty
INTERIOR_SAMPLES = {2: 257, 3: 65}
#: an implicit boundary is located on a grid this many spacings wide before the spacing's own
BAND_COARSENING = 4
#: the largest coordinate or length a shape takes (its squares and cubes stay finite)
MAX_LENGTH = 1e100
#: the smallest length a shape takes (a side, a radius, an edge; its cubes stay normal)
MIN_LENGTH = 1e-100
#: the smallest length relative to the shape's largest coordinate (float64 resolves about 1e-16:
#: particles a small fraction of the length apart need several digits more)
MIN_RELATIVE_LENGTH = 1e-10


def check_scale(shape: str, coordinates: np.ndarray, lengths: Callable[[], dict[str, float]]) -> None:
    """Refuse a shape whose `coordinates` exceed :data:`MAX_LENGTH` in magnitude or one of whose
    `lengths` (name: value, computed once the coordinates pass) lies outside
    [:data:`MIN_LENGTH`, :data:`MAX_LENGTH`] or below :data:`MIN_RELATIVE_LENGTH` of the largest
    coordinate (ValueError naming the shape, the length and the limit)."""
    largest = float(np.max(np.abs(coordinates))) if coordinates.size else 0.0
    if largest > MAX_LENGTH:
        raise ValueError(f"{shape}: coordinates must be at most {MAX_LENGTH:g} in magnitude, got {largest:g}")
    for name, length in lengths().items():
        if not MIN_LENGTH <= length <= MAX_LENGTH:
            raise ValueError(
                f"{shape}: {name} {length:g} is outside the lengths a shape takes, {MIN_LENGTH:g} to {MAX_LENGTH:g}"
            )
        if length < MIN_RELATIVE_LENGTH * largest:
            raise ValueError(
                f"{shape}: {name} {length:g} is below {MIN_RELATIVE_LENGTH:g} of its largest coordinate ({largest:g}): "
                "float64 cannot place particles on it; move the shape toward the origin or scale it up"
            )


def _vector(value, name: str, dim: int | None = None) -> np.ndarray:
    v = real_array(value, name).reshape(-1)
    if dim is not None and v.shape != (dim,):
        raise ValueError(f"{name} must have {dim} entries, got {v.shape[0]}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    return v


def _dimension(center: np.ndarray, name: str) -> int:
    if len(center) not in (2, 3):
        raise ValueError(f"{name} must be a 2D or 3D point, got {len(center)} entries")
    return len(center)


def along_curve(at, length: float, spacing: SpacingField, smallest: float, closed: bool, span=None):
    """Points (and normals) of the curve ``at(t)``, t in [0, 1], placed so that consecutive
    points are one local spacing apart in arc length (both ends kept on an open curve).

    With `span` (t0, t1), only the points with t in it (on a closed curve t wraps: the span may
    start below 0). Where the spacing is uniform along the span they are made there alone, as
    equal steps of t (`at` moves at a constant speed, as a segment and a circle do): the whole
    curve's points there, to rounding, when the spacing is uniform along all of it. Where it
    varies along the span, the whole curve's arc length in local spacings places them (it fixes
    where each point falls), and those in the span are made."""
    m = max(64, int(np.ceil(CURVE_RESOLUTION * length / smallest)))
    if span is None:
        return at(_curve_steps(at, m, spacing, closed))
    t0, t1 = span
    if closed and t1 - t0 >= 1:  # all of it
        return at(_curve_steps(at, m, spacing, closed))
    first = np.floor(t0 * m)
    fine = np.arange(first, max(np.ceil(t1 * m), first + 1) + 1) / m  # the whole curve's fine steps over the span
    p, _ = at(fine)
    mid = 0.5 * (p[1:] + p[:-1])
    if _uniform(spacing, mid):
        # the whole curve's count of steps, from its fine steps' chords (all equal at constant speed)
        units = m * float(np.mean(np.linalg.norm(np.diff(p, axis=0), axis=1))) / float(spacing(mid[:1])[0])
        k = max(int(np.round(units)), 3 if closed else 1)
        i = np.arange(np.ceil(t0 * k), np.floor(t1 * k) + 1)
        tk = np.sort(np.mod(i, k)) / k if closed else i / k  # in the whole curve's order
    else:
        tk = _curve_steps(at, m, spacing, closed)
        tk = tk[np.mod(tk - t0, 1.0) <= t1 - t0] if closed else tk[(tk >= t0) & (tk <= t1)]
    return at(tk)


def _curve_steps(at, m: int, spacing: SpacingField, closed: bool) -> np.ndarray:
    """The parameters t of :func:`along_curve`'s points on the whole curve, from `m` fine steps."""
    t = np.linspace(0.0, 1.0, m + 1)
    p, _ = at(t)
    mid = 0.5 * (p[1:] + p[:-1])
    units = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1) / spacing(mid))])
    k = max(int(np.round(units[-1])), 3 if closed else 1)
    u = np.linspace(0.0, units[-1], k + 1)
    tk = np.interp(u[:-1] if closed else u, units, t)
    if not closed:
        tk[0], tk[-1] = 0.0, 1.0
    return tk


def _segment(a: np.ndarray, b: np.ndarray, normal: np.ndarray):
    """The segment a -> b as a curve with a constant normal; exact at both ends."""

    def at(t):
        t = t[:, None]
        return (1.0 - t) * a + t * b, np.tile(normal, (len(t), 1))

    return at


def _clip(a: np.ndarray, b: np.ndarray, window: Window) -> tuple[float, float] | None:
    """The interval of t in [0, 1] where the segment a + t (b - a) lies in the box `window`
    (Liang-Barsky), or None where it misses the box."""
    lo, hi = window
    d = b - a
    t0, t1 = 0.0, 1.0
    for axis in range(len(a)):
        if d[axis] == 0:
            if not lo[axis] <= a[axis] <= hi[axis]:
                return None
            continue
        u, v = (lo[axis] - a[axis]) / d[axis], (hi[axis] - a[axis]) / d[axis]
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
    return (t0, t1) if t0 <= t1 else None


def _misses(center: np.ndarray, radius: float, window: Window) -> bool:
    """Whether the circle or sphere of `center` and `radius` has no point in the box `window`:
    the box lies wholly outside it, or wholly inside."""
    lo, hi = window
    nearest = np.linalg.norm(np.clip(center, lo, hi) - center)
    farthest = np.linalg.norm(np.maximum(np.abs(lo - center), np.abs(hi - center)))
    return bool(nearest > radius or farthest < radius)


def _arc(center: np.ndarray, radius: float, window: Window) -> tuple[float, float] | None:
    """An interval of the circle's parameter t (angle / 2 pi; it may start below 0) that holds
    its points in the box `window`: the angles the box subtends from the centre (all of them
    when the centre is in the box); None where the circle misses the box."""
    if _misses(center, radius, window):
        return None
    lo, hi = window
    toward = np.clip(center, lo, hi) - center
    if not np.any(toward):
        return 0.0, 1.0
    # the box lies on the side of its point nearest the centre: its corners within a quarter
    # turn of that direction, so their angles relative to it do not wrap
    corners = lattice([[lo[0], hi[0]], [lo[1], hi[1]]]) - center
    relative = np.arctan2(_cross(toward, corners), corners @ toward)
    base = np.arctan2(toward[1], toward[0])
    return (base + relative.min()) / (2 * np.pi), (base + relative.max()) / (2 * np.pi)


def _circle(center: np.ndarray, radius: float, sign: float):
    def at(t):
        angle = 2 * np.pi * t
        unit = np.stack([np.cos(angle), np.sin(angle)], axis=1)
        return center + radius * unit, sign * unit

    return at


def _sphere(
    center: np.ndarray, radius: float, sign: float, spacing: SpacingField, smallest: float, window: Window | None
):
    """A Fibonacci lattice on the sphere at the smallest spacing (hexagonal packing's density),
    thinned to the local spacing where it is larger. In a `window`, only the lattice's points
    in the window's z-band are made (point j sits at z = 1 - (2j + 1) / n), then those in the
    window kept."""
    # 0.8: the Fibonacci lattice's nearest neighbours sit closer than a hexagonal packing's
    n = max(12, int(np.round(0.8 * 4 * np.pi * radius**2 / (smallest**2 * np.sqrt(3) / 2))))
    if window is None:
        j = np.arange(n)
    elif _misses(center, radius, window):
        j = np.arange(0)
    else:
        top, bottom = (window[1][2] - center[2]) / radius, (window[0][2] - center[2]) / radius
        first = max(0, int(np.floor((n * (1 - top) - 1) / 2)) - 1)  # one more each way: rounding
        j = np.arange(first, min(n, int(np.ceil((n * (1 - bottom) - 1) / 2)) + 2))
    z = 1 - (2 * j + 1) / n
    rho = np.sqrt(1 - z**2)
    theta = np.pi * (3 - np.sqrt(5)) * j
    unit = np.stack([rho * np.cos(theta), rho * np.sin(theta), z], axis=1)
    points = center + radius * unit
    if window is not None:
        inside = in_window(points, window)
        points, unit = points[inside], unit[inside]
    keep = np.arange(len(points))
    if len(points) and not _unthinned(spacing, points, smallest):
        keep = _native.thin(np.ascontiguousarray(points), 0.9 * spacing(points))
    return points[keep], sign * unit[keep]


def _round_size(center: np.ndarray, radius: float, window: Window | None) -> float:
    """The length of the circle, or the area of the sphere, that :func:`_round_boundary` places
    points on in `window`: the arc the box subtends, the sphere's band between its z-bounds."""
    if window is None:
        return float(2 * np.pi * radius) if len(center) == 2 else float(4 * np.pi * radius**2)
    if len(center) == 2:
        span = _arc(center, radius, window)
        return 0.0 if span is None else float(2 * np.pi * radius * (span[1] - span[0]))
    if _misses(center, radius, window):
        return 0.0
    top = min(1.0, (window[1][2] - center[2]) / radius)
    bottom = max(-1.0, (window[0][2] - center[2]) / radius)
    return float(2 * np.pi * radius**2 * max(0.0, top - bottom))  # Archimedes: a band's area is its height's


def _uniform(spacing: SpacingField, points: np.ndarray) -> bool:
    """Whether the spacing is the same at every one of `points` (to 1e-9)."""
    s = spacing(points)
    return bool(np.ptp(s) <= 1e-9 * s.max())


def _unthinned(spacing: SpacingField, points: np.ndarray, smallest: float) -> bool:
    """Whether a lattice made at the `smallest` spacing (a face's, a sphere's) is kept as it is
    at `points`: where the spacing there is the smallest everywhere (a spacing uniform on a face
    but larger than the smallest, as beyond a refinement, thins it to that spacing)."""
    return bool(np.all(np.abs(spacing(points) - smallest) <= 1e-9 * smallest))


class Box(Domain):
    """The box [lo, hi] in 2D or 3D, with the sides of :data:`sphkit.boundary.SIDES`
    (``left``/``right`` on x, ``bottom``/``top`` on y, ``back``/``front`` on z)."""

    def __init__(self, lo, hi):
        self.lo, self.hi = _vector(lo, "lo"), _vector(hi, "hi")
        self.dim = _dimension(self.lo, "lo")
        if self.hi.shape != self.lo.shape or np.any(self.hi <= self.lo):
            raise ValueError(f"box: needs hi > lo on every axis, got lo {self.lo.tolist()}, hi {self.hi.tolist()}")
        check_scale(
            "box", np.concatenate([self.lo, self.hi]), lambda: {"the shortest side": float(np.min(self.hi - self.lo))}
        )
        self.parts = tuple(s for axis in SIDES[: self.dim] for s in axis)

    def distance(self, points):
        x = self._points(points)
        q = np.abs(x - 0.5 * (self.lo + self.hi)) - 0.5 * (self.hi - self.lo)
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    @property
    def measure(self):
        return float(np.prod(self.hi - self.lo))

    def boundary_size(self, smallest, window=None):
        window = self._window(window)
        lo, hi = self.lo, self.hi
        if window is not None:
            lo, hi = np.maximum(lo, window[0]), np.minimum(hi, window[1])
        sides = np.maximum(hi - lo, 0.0)  # the box's part in the window
        size = 0.0
        for axis in range(self.dim):
            face = float(np.prod(np.delete(sides, axis)))
            for wall in (self.lo[axis], self.hi[axis]):
                size += face if window is None or window[0][axis] <= wall <= window[1][axis] else 0.0
        return size

    def sample_boundary(self, spacing, smallest, window=None):
        window = self._window(window)
        pts, nrm, part = [], [], []
        for axis in range(self.dim):
            for hi in (0, 1):
                normal = np.zeros(self.dim)
                normal[axis] = 1.0 if hi else -1.0
                points = self._face(axis, hi, spacing, smallest, window)
                pts.append(points)
                nrm.append(np.tile(normal, (len(points), 1)))
                part.append(np.full(len(points), 2 * axis + hi, dtype=np.int64))
        return BoundarySample(np.vstack(pts), np.vstack(nrm), np.concatenate(part), self.parts)

    def _face(self, axis: int, hi: int, spacing, smallest, window: Window | None) -> np.ndarray:
        """The points of the face at `hi` (0 or 1) across `axis` (those in `window`)."""
        wall = self.hi[axis] if hi else self.lo[axis]
        others = [a for a in range(self.dim) if a != axis]
        if window is not None and not window[0][axis] <= wall <= window[1][axis]:
            return np.empty((0, self.dim))
        if self.dim == 2:
            (b,) = others
            a0, a1 = np.zeros(2), np.zeros(2)
            a0[axis] = a1[axis] = wall
            a0[b], a1[b] = self.lo[b], self.hi[b]
            span = None if window is None else _clip(a0, a1, window)
            if window is not None and span is None:
                return np.empty((0, 2))
            side = _segment(a0, a1, np.zeros(2))
            points, _ = along_curve(side, self.hi[b] - self.lo[b], spacing, smallest, False, span)
            return points[in_window(points, window)]
        lines = [
            np.linspace(self.lo[b], self.hi[b], int(np.ceil((self.hi[b] - self.lo[b]) / smallest)) + 1) for b in others
        ]
        if window is not None:  # the whole face's lattice lines, cut to the window
            lines = [
                line[(line >= window[0][b]) & (line <= window[1][b])] for line, b in zip(lines, others, strict=True)
            ]
        g = np.meshgrid(*lines, indexing="ij")
        points = np.empty((g[0].size, 3))
        points[:, axis] = wall
        for b, grid in zip(others, g, strict=True):
            points[:, b] = grid.ravel()
        if len(points) == 0 or _unthinned(spacing, points, smallest):
            return points
        # edges first, so that faces sharing an edge thin it alike
        on_edge = np.zeros(len(points), dtype=bool)
        for b in others:
            on_edge |= (points[:, b] == self.lo[b]) | (points[:, b] == self.hi[b])
        order = np.argsort(~on_edge, kind="stable")
        keep = _native.thin(np.ascontiguousarray(points[order]), 0.9 * spacing(points[order]))
        return points[order][np.sort(keep)]

    def describe(self):
        return {"shape": "box", "lo": self.lo.tolist(), "hi": self.hi.tolist()}


class Disc(Domain):
    """The disc (2D) of `center` and `radius`; one part, ``outer``. In 3D use :class:`Ball`."""

    shape = "disc"

    def __init__(self, center, radius):
        self.center = _vector(center, "center")
        self.dim = _dimension(self.center, "center")
        self.radius = positive_scalar(radius, "radius")
        self.parts = ("outer",)
        if self.dim != self._dim:
            raise ValueError(f"{self.shape}: center must be a {self._dim}D point, got {self.dim}D")
        check_scale(self.shape, self.center, lambda: {"radius": self.radius})

    _dim = 2

    def distance(self, points):
        return np.linalg.norm(self._points(points) - self.center, axis=1) - self.radius

    def bounds(self):
        return self.center - self.radius, self.center + self.radius

    @property
    def measure(self):
        return float(np.pi * self.radius**2) if self.dim == 2 else float(4 / 3 * np.pi * self.radius**3)

    def boundary_size(self, smallest, window=None):
        return _round_size(self.center, self.radius, self._window(window))

    def sample_boundary(self, spacing, smallest, window=None):
        points, normals = _round_boundary(self.center, self.radius, 1.0, spacing, smallest, self._window(window))
        return BoundarySample(points, normals, np.zeros(len(points), dtype=np.int64), self.parts)

    def describe(self):
        return {"shape": self.shape, "center": self.center.tolist(), "radius": self.radius}


class Ball(Disc):
    """The ball (3D) of `center` and `radius`; one part, ``outer``."""

    shape = "ball"
    _dim = 3


def _round_boundary(center, radius, sign, spacing, smallest, window: Window | None):
    """The points and normals of the circle or sphere (normals times `sign`), those in `window`."""
    if len(center) == 3:
        return _sphere(center, radius, sign, spacing, smallest, window)
    if window is None:
        return along_curve(_circle(center, radius, sign), 2 * np.pi * radius, spacing, smallest, True)
    span = _arc(center, radius, window)
    if span is None:
        return np.empty((0, 2)), np.empty((0, 2))
    points, normals = along_curve(_circle(center, radius, sign), 2 * np.pi * radius, spacing, smallest, True, span)
    inside = in_window(points, window)
    return points[inside], normals[inside]


class Annulus(Domain):
    """The annulus (2D) between `inner_radius` and `outer_radius` about `center`; parts
    ``outer`` and ``inner`` (whose normals point toward the centre). In 3D use :class:`Shell`."""

    shape = "annulus"
    _dim = 2

    def __init__(self, center, inner_radius, outer_radius):
        self.center = _vector(center, "center")
        self.dim = _dimension(self.center, "center")
        if self.dim != self._dim:
            raise ValueError(f"{self.shape}: center must be a {self._dim}D point, got {self.dim}D")
        self.inner = positive_scalar(inner_radius, "inner_radius")
        self.outer = positive_scalar(outer_radius, "outer_radius")
        if not self.inner < self.outer:
            raise ValueError(f"{self.shape}: needs inner_radius < outer_radius, got {self.inner} and {self.outer}")
        widths = {"inner_radius": self.inner, "outer_radius": self.outer, "the width": self.outer - self.inner}
        check_scale(self.shape, self.center, lambda: widths)
        self.parts = ("outer", "inner")

    def distance(self, points):
        r = np.linalg.norm(self._points(points) - self.center, axis=1)
        return np.maximum(r - self.outer, self.inner - r)

    def bounds(self):
        return self.center - self.outer, self.center + self.outer

    @property
    def measure(self):
        if self.dim == 2:
            return float(np.pi * (self.outer**2 - self.inner**2))
        return float(4 / 3 * np.pi * (self.outer**3 - self.inner**3))

    def boundary_size(self, smallest, window=None):
        window = self._window(window)
        return _round_size(self.center, self.outer, window) + _round_size(self.center, self.inner, window)

    def sample_boundary(self, spacing, smallest, window=None):
        window = self._window(window)
        po, no = _round_boundary(self.center, self.outer, 1.0, spacing, smallest, window)
        pi, ni = _round_boundary(self.center, self.inner, -1.0, spacing, smallest, window)
        part = np.concatenate([np.zeros(len(po), dtype=np.int64), np.ones(len(pi), dtype=np.int64)])
        return BoundarySample(np.vstack([po, pi]), np.vstack([no, ni]), part, self.parts)

    def describe(self):
        return {
            "shape": self.shape,
            "center": self.center.tolist(),
            "inner_radius": self.inner,
            "outer_radius": self.outer,
        }


class Shell(Annulus):
    """The spherical shell (3D) between `inner_radius` and `outer_radius`; parts ``outer`` and
    ``inner``."""

    shape = "shell"
    _dim = 3


def _ring(vertices, name: str) -> np.ndarray:
    v = point_array(vertices, name, 2)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite")
    if len(v) > 3 and np.array_equal(v[0], v[-1]):
        v = v[:-1]  # the closing vertex repeated: the closing edge is implied anyway
    if len(v) < 3:
        raise ValueError(f"{name}: a polygon needs at least 3 vertices, got {len(v)}")
    check_scale("polygon", v, dict)
    size = np.abs(np.roll(v, -1, axis=0) - v).max(axis=1)  # no square to underflow
    short = np.flatnonzero(size == 0)
    if short.size:
        raise ValueError(f"{name}: vertices {short[0]} and {(short[0] + 1) % len(v)} coincide (a zero-length edge)")
    k = int(np.argmin(size))
    check_scale("polygon", v, lambda: {f"edge {k} of {name}": float(size[k])})
    return v


def _signed_area(v: np.ndarray) -> float:
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _crossing_pairs(starts: np.ndarray, ends: np.ndarray, adjacent: np.ndarray) -> np.ndarray:
    """Pairs (i, j), i < j, of segments that touch or cross, other than the `adjacent` pairs
    (a boolean matrix) meeting only at their shared vertex."""
    e = len(starts)
    i, j = np.triu_indices(e, 1)
    a0, a1, b0, b1 = starts[i], ends[i], starts[j], ends[j]
    o1, o2 = np.sign(_cross(a1 - a0, b0 - a0)), np.sign(_cross(a1 - a0, b1 - a0))
    o3, o4 = np.sign(_cross(b1 - b0, a0 - b0)), np.sign(_cross(b1 - b0, a1 - b0))

    def within(p, q, r):  # r on the segment p-q, given collinear
        return np.all((np.minimum(p, q) <= r) & (r <= np.maximum(p, q)), axis=1)

    hit = (o1 * o2 < 0) & (o3 * o4 < 0)
    hit |= (o1 == 0) & within(a0, a1, b0)
    hit |= (o2 == 0) & within(a0, a1, b1)
    hit |= (o3 == 0) & within(b0, b1, a0)
    hit |= (o4 == 0) & within(b0, b1, a1)
    adj = adjacent[i, j]
    # adjacent edges share one vertex; they fail only if they fold back over each other
    fold = adj & (o1 == 0) & (o2 == 0) & (np.sum((a1 - a0) * (b1 - b0), axis=1) < 0)
    return np.stack([i, j], axis=1)[(hit & ~adj) | fold]


class Polygon(Domain):
    """A polygon (2D) with optional holes. Edge ``k`` runs from vertex ``k`` to ``k + 1`` (the
    last back to the first) and is the part ``edge<k>``, or ``labels[k]`` (labels may repeat:
    edges sharing a label are one part); hole ``k`` (all its edges) is the part ``hole<k>``.
    Vertices go in either orientation; an open list is closed by its last edge. Self-
    intersecting outlines, holes crossing the outline or each other, and holes outside it are
    refused."""

    def __init__(self, vertices, holes=(), labels=None):
        self.dim = 2
        self.vertices = _ring(vertices, "vertices")
        self.holes = [_ring(h, f"holes[{k}]") for k, h in enumerate(holes)]
        n = len(self.vertices)
        if labels is None:
            labels = [f"edge{k}" for k in range(n)]
        labels = list(labels)
        if len(labels) != n:
            raise ValueError(f"labels: one per edge ({n}), got {len(labels)}")
        for lab in labels:
            if not isinstance(lab, str) or not lab.isidentifier():
                raise ValueError(f"labels: each must be an identifier, got {lab!r}")
        hole_names = [f"hole{k}" for k in range(len(self.holes))]
        clash = sorted(set(labels) & set(hole_names))
        if clash:
            raise ValueError(f"labels: {clash[0]!r} is the name of a hole's part; choose another label")
        self.labels = labels
        self.parts = tuple(dict.fromkeys(labels + hole_names))
        self._check_simple()  # a simple outline has a non-zero area, and a sign for the normals
        starts, ends, normals, part = [], [], [], []
        for ring, names in [(self.vertices, labels)] + [
            (h, [hole_names[k]] * len(h)) for k, h in enumerate(self.holes)
        ]:
            # outward from the domain: away from the outline's inside, into each hole
            outward = np.sign(_signed_area(ring)) * (1.0 if ring is self.vertices else -1.0)
            edge = np.roll(ring, -1, axis=0) - ring
            nrm = outward * np.stack([edge[:, 1], -edge[:, 0]], axis=1) / np.linalg.norm(edge, axis=1)[:, None]
            starts.append(ring)
            ends.append(np.roll(ring, -1, axis=0))
            normals.append(nrm)
            part += [self.parts.index(nm) for nm in names]
        self._starts, self._ends = np.vstack(starts), np.vstack(ends)
        self._normals, self._part = np.vstack(normals), np.array(part, dtype=np.int64)

    def _check_simple(self):
        rings = [self.vertices, *self.holes]
        starts = np.vstack(rings)
        ends = np.vstack([np.roll(r, -1, axis=0) for r in rings])
        owner = np.concatenate([np.full(len(r), k) for k, r in enumerate(rings)])
        local = np.concatenate([np.arange(len(r)) for r in rings])
        size = np.array([len(r) for r in rings])[owner]
        same = owner[:, None] == owner[None, :]
        gap = np.abs(local[:, None] - local[None, :])
        adjacent = same & ((gap == 1) | (gap == size[:, None] - 1))
        bad = _crossing_pairs(starts, ends, adjacent)
        if len(bad):
            i, j = bad[0]

            def where(k):
                ring = "the outline" if owner[k] == 0 else f"holes[{owner[k] - 1}]"
                return f"edge {local[k]} of {ring}"

            raise ValueError(f"polygon: {where(i)} touches or crosses {where(j)}: the outline must be simple")
        for k, h in enumerate(self.holes):
            if not _inside_ring(h[:1], self.vertices)[0]:
                raise ValueError(f"holes[{k}] lies outside the polygon's outline")
            for m, other in enumerate(self.holes):
                if m != k and _inside_ring(h[:1], other)[0]:
                    raise ValueError(f"holes[{k}] lies inside holes[{m}]")

    def distance(self, points):
        x = np.ascontiguousarray(self._points(points))
        return _native.polygon_distance(x, np.ascontiguousarray(self._starts), np.ascontiguousarray(self._ends))

    def bounds(self):
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @property
    def measure(self):
        return abs(_signed_area(self.vertices)) - sum(abs(_signed_area(h)) for h in self.holes)

    def boundary_size(self, smallest, window=None):
        window = self._window(window)
        lengths = np.linalg.norm(self._ends - self._starts, axis=1)
        if window is None:
            return float(lengths.sum())
        spans = [_clip(a, b, window) for a, b in zip(self._starts, self._ends, strict=True)]
        return float(sum(length * (s[1] - s[0]) for length, s in zip(lengths, spans, strict=True) if s is not None))

    def sample_boundary(self, spacing, smallest, window=None):
        window = self._window(window)
        pts, nrm, part = [np.empty((0, 2))], [np.empty((0, 2))], [np.empty(0, dtype=np.int64)]
        for a, b, n, k in zip(self._starts, self._ends, self._normals, self._part, strict=True):
            span = None if window is None else _clip(a, b, window)
            if window is not None and span is None:
                continue
            p, q = along_curve(_segment(a, b, n), float(np.linalg.norm(b - a)), spacing, smallest, False, span)
            inside = in_window(p, window)
            pts.append(p[inside])
            nrm.append(q[inside])
            part.append(np.full(int(inside.sum()), k, dtype=np.int64))
        return BoundarySample(np.vstack(pts), np.vstack(nrm), np.concatenate(part), self.parts)

    def describe(self):
        out = {"shape": "polygon", "vertices": self.vertices.tolist()}
        if self.holes:
            out["holes"] = [h.tolist() for h in self.holes]
        if self.labels != [f"edge{k}" for k in range(len(self.vertices))]:
            out["labels"] = self.labels
        return out


def _inside_ring(p: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Whether each point lies inside the closed ring."""
    edges = np.ascontiguousarray(ring), np.ascontiguousarray(np.roll(ring, -1, axis=0))
    return _native.polygon_distance(np.ascontiguousarray(p), *edges) < 0


class Implicit(Domain):
    """The domain where ``function(points) < 0``: `function` takes (N, d) points and returns a
    signed distance (or any function with the same sign and about unit slope at the boundary)
    for each; `bounds` ([lo, hi] per axis) must hold the whole domain. One part, `part`
    (``boundary``). Normals are the function's normalised gradient (central differences)."""

    def __init__(self, function: Callable[[np.ndarray], np.ndarray], bounds, part: str = "boundary", *, text=None):
        if not callable(function):
            raise TypeError(f"function must be callable, got {type(function).__name__}")
        b = real_array(bounds, "bounds")
        if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] not in (2, 3) or not np.all(np.isfinite(b)):
            raise ValueError(f"bounds must be finite [lo, hi] pairs, one per axis (2 or 3), got {b.tolist()}")
        if np.any(b[:, 1] <= b[:, 0]):
            raise ValueError(f"bounds: needs hi > lo on every axis, got {b.tolist()}")
        check_scale("sdf", b, lambda: {"the shortest side of bounds": float(np.min(b[:, 1] - b[:, 0]))})
        if not isinstance(part, str) or not part.isidentifier():
            raise ValueError(f"part must be an identifier, got {part!r}")
        self.function, self.dim, self.parts, self.text = function, b.shape[0], (part,), text
        self.lo, self.hi = b[:, 0].copy(), b[:, 1].copy()
        self._check_interior()

    def _check_interior(self):
        m = INTERIOR_SAMPLES[self.dim]
        axes = [np.linspace(self.lo[a], self.hi[a], m) for a in range(self.dim)]
        grid = lattice(axes)
        d = self.distance(grid)
        if not np.any(d < 0):
            raise ValueError(
                f"the signed-distance function is >= 0 at every one of {len(grid)} points sampled in bounds: "
                "the domain is empty (negative values are inside)"
            )
        on_edge = np.any((grid == self.lo) | (grid == self.hi), axis=1)
        if np.any(d[on_edge] < 0):
            raise ValueError("the signed-distance function is negative on the edge of bounds: enlarge bounds")

    def distance(self, points):
        x = self._points(points)
        d = real_array(self.function(x), "the signed-distance function's values")
        if d.shape != (len(x),):
            raise ValueError(f"the signed-distance function must return one value per point ({len(x)},), got {d.shape}")
        if not np.all(np.isfinite(d)):
            bad = int(np.flatnonzero(~np.isfinite(d))[0])
            raise ValueError(f"the signed-distance function is not finite at {x[bad].tolist()}")
        return d

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def gradient(self, points: np.ndarray, step: float) -> np.ndarray:
        """The function's gradient at `points` by central differences of `step`."""
        g = np.empty_like(points)
        for a in range(self.dim):
            e = np.zeros(self.dim)
            e[a] = step
            g[:, a] = (self.distance(points + e) - self.distance(points - e)) / (2 * step)
        return g

    def sample_boundary(self, spacing, smallest, window=None):
        # grid nodes near the boundary (found on a grid BAND_COARSENING times coarser first, so
        # the fine grid is never built whole), refined by 2 per axis, projected onto it, thinned;
        # in a window, from the nodes within two coarse cells of it, thinned there
        window = self._window(window)
        cell = smallest
        coarse = BAND_COARSENING * cell
        axes = [np.arange(self.lo[a], self.hi[a] + coarse, coarse) for a in range(self.dim)]
        if window is not None:
            axes = [x[(x >= window[0][a] - 2 * coarse) & (x <= window[1][a] + 2 * coarse)] for a, x in enumerate(axes)]
        grid = lattice(axes)
        if len(grid) == 0:  # the window misses the bounds
            return BoundarySample.empty(self.dim, self.parts)
        band = grid[np.abs(self.distance(grid)) < coarse * np.sqrt(self.dim)]
        block = lattice([cell * (np.arange(BAND_COARSENING) - 0.5 * (BAND_COARSENING - 1))] * self.dim)
        fine = (band[:, None, :] + block[None, :, :]).reshape(-1, self.dim)
        near = fine[np.abs(self.distance(fine)) < cell * np.sqrt(self.dim)]
        offsets = lattice([[-0.25 * cell, 0.25 * cell]] * self.dim)
        p = (near[:, None, :] + offsets[None, :, :]).reshape(-1, self.dim)
        step = 1e-6 * float(np.max(self.hi - self.lo))
        for _ in range(PROJECTION_STEPS):
            g = self.gradient(p, step)
            p = p - (self.distance(p) / np.maximum(np.sum(g * g, axis=1), 1e-300))[:, None] * g
        good = (np.abs(self.distance(p)) < 1e-6 * cell) & in_window(p, window)
        p = np.ascontiguousarray(p[good])
        if len(p) == 0:
            return BoundarySample.empty(self.dim, self.parts)
        keep = _native.thin(p, 0.9 * spacing(p))
        p = p[keep]
        g = self.gradient(p, step)
        norm = np.linalg.norm(g, axis=1)
        if np.any(norm == 0):
            raise ValueError("the signed-distance function has a zero gradient on its boundary: no normal there")
        return BoundarySample(p, g / norm[:, None], np.zeros(len(p), dtype=np.int64), self.parts)

    def describe(self):
        out = {"shape": "sdf", "bounds": np.stack([self.lo, self.hi], axis=1).tolist()}
        if self.text is not None:
            out["expression"] = self.text
        return out
