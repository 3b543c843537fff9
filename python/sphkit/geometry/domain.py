"""The domain interface, boundary samples, and constructive solid geometry.

A :class:`Domain` knows its dimension, its named boundary parts, a signed distance (negative
inside) and how to place particles on its boundary at a given spacing, each with its outward
unit normal and its part. ``a | b``, ``a & b`` and ``a - b`` combine domains
(:class:`Union`, :class:`Intersection`, :class:`Difference`); the parts keep their operands'
names, and :meth:`Domain.rename` resolves a clash. A combination asks its operands for boundary
samples only within its own bounding box (a *window*), so that a large shape cut down to a small
region costs the region, not its whole boundary.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validate import point_array, real_array

#: a spacing field: the wanted particle spacing (a length) at each of (N, d) points
SpacingField = Callable[[np.ndarray], np.ndarray]
#: an axis-aligned box, its lower and upper corners: the region boundary samples are wanted in
Window = tuple[np.ndarray, np.ndarray]
#: a boundary sample within this many spacings of another domain's boundary is on it
ON_BOUNDARY = 1e-9
#: points per axis of the grid that estimates the measure of a combined or implicit domain
MEASURE_GRID = {2: 512, 3: 96}
#: the most grid points the measure evaluates the signed distance at in one call
MEASURE_CHUNK = 1 << 18
#: a union of at most this many operands evaluates each at every point (more: near its box)
DIRECT_OPERANDS = 16
#: the deepest nesting of combinations of different kinds (``(a | b) - c``, alternating) that
#: is evaluated (each level is a Python call; chains of one kind are flat, of any length)
MAX_NESTING = 250
#: smallest spacings a combination grows its bounding box by before asking its operands for the
#: samples within it (the samples it keeps lie in the box itself: the margin only keeps rounding
#: at the box's faces from dropping one)
WINDOW_MARGIN = 2.0


def lattice(axes) -> np.ndarray:
    """The points (N, d) of the tensor grid of `axes` (one coordinate array per axis)."""
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def in_window(points: np.ndarray, window: Window | None) -> np.ndarray:
    """Whether each of (N, d) `points` lies in the closed box `window` (all of them for None)."""
    if window is None:
        return np.ones(len(points), dtype=bool)
    return np.all((points >= window[0]) & (points <= window[1]), axis=1)


@dataclass(frozen=True)
class BoundarySample:
    """Points on a domain's boundary: ``points`` (B, d), their outward unit ``normals`` and
    ``part`` (B,), an index into ``parts``. A point shared by two parts (a polygon's vertex,
    a box's edge) appears once per part, with that part's normal."""

    points: np.ndarray
    normals: np.ndarray
    part: np.ndarray
    parts: tuple[str, ...]

    def select(self, keep: np.ndarray, flip: bool = False) -> BoundarySample:
        """The samples where `keep` holds (normals reversed with `flip`)."""
        n = self.normals[keep]
        return BoundarySample(self.points[keep], -n if flip else n, self.part[keep], self.parts)

    @staticmethod
    def empty(dim: int, parts: tuple[str, ...]) -> BoundarySample:
        """No samples, of a `dim`-dimensional domain with `parts`."""
        return BoundarySample(np.empty((0, dim)), np.empty((0, dim)), np.empty(0, dtype=np.int64), parts)

    @staticmethod
    def join(first: BoundarySample, second: BoundarySample) -> BoundarySample:
        """Both samples, the second's parts numbered after the first's."""
        return BoundarySample(
            np.vstack([first.points, second.points]),
            np.vstack([first.normals, second.normals]),
            np.concatenate([first.part, second.part + len(first.parts)]),
            first.parts + second.parts,
        )


class Domain:
    """A region of 2D or 3D space with a named, oriented boundary.

    Subclasses give ``dim``, ``parts`` (the boundary part names, in order), :meth:`distance`,
    :meth:`bounds`, :meth:`sample_boundary` and :meth:`describe`, and :attr:`measure` where
    it is known in closed form.
    """

    dim: int
    parts: tuple[str, ...]

    def distance(self, points) -> np.ndarray:
        """The signed distance to the boundary at (N, d) `points`: negative inside, positive
        outside (exact for the primitives; for combined domains a bound with the right sign)."""
        raise NotImplementedError

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The lower and upper corners of a box holding the domain."""
        raise NotImplementedError

    def sample_boundary(self, spacing: SpacingField, smallest: float, window: Window | None = None) -> BoundarySample:
        """Points on the boundary about `spacing` apart (`smallest`: the spacing's minimum); with
        `window` (lo, hi), only those in that box, placed there alone rather than everywhere and
        then selected. Where the spacing is uniform they are the points the whole boundary's
        sample has in the box (to rounding); where it varies, a sample of the boundary in the box
        with the same spacing (thinned within the box)."""
        raise NotImplementedError

    def describe(self) -> dict:
        """The domain as a JSON-ready dict (its shape and parameters), for records."""
        raise NotImplementedError

    def boundary_size(self, smallest: float, window: Window | None = None) -> float | None:
        """The length (2D) or area (3D) of the boundary that :meth:`sample_boundary` at the
        spacing `smallest` places points on before keeping those in `window` (all of it without
        one; for a sphere, the band of it between the window's z-bounds); None where it is not
        known in closed form."""
        return None

    def _window(self, window) -> Window | None:
        """`window` (None, or a box's corners ``(lo, hi)``) as two float arrays of the domain's
        dimension, checked: finite or infinite, never NaN, lo <= hi on every axis."""
        if window is None:
            return None
        try:
            lo, hi = window
        except (TypeError, ValueError):
            raise ValueError(f"window must be None or a pair (lo, hi) of corners, got {window!r}") from None
        lo, hi = real_array(lo, "window lo").reshape(-1), real_array(hi, "window hi").reshape(-1)
        if lo.shape != (self.dim,) or hi.shape != (self.dim,):
            raise ValueError(f"window: lo and hi must have {self.dim} entries each, got {len(lo)} and {len(hi)}")
        if np.any(np.isnan(lo) | np.isnan(hi)) or np.any(hi < lo):
            raise ValueError(f"window: needs lo <= hi on every axis, got lo {lo.tolist()}, hi {hi.tolist()}")
        return lo, hi

    @property
    def measure(self) -> float:
        """Area (2D) or volume (3D), estimated on a grid when not known exactly."""
        lo, hi = self.bounds()
        m = MEASURE_GRID[self.dim]
        axes = [lo[a] + (hi[a] - lo[a]) * (np.arange(m) + 0.5) / m for a in range(self.dim)]
        cell = float(np.prod((hi - lo) / m))
        inside = 0
        base = lattice(axes[:-1])
        slabs = max(1, MEASURE_CHUNK // len(base))
        for k in range(0, m, slabs):  # a few slabs at a time: memory stays at MEASURE_CHUNK points
            last = np.repeat(axes[-1][k : k + slabs], len(base))[:, None]
            pts = np.hstack([np.tile(base, (len(last) // len(base), 1)), last])
            inside += int(np.count_nonzero(self.distance(pts) < 0))
        return inside * cell

    def contains(self, points) -> np.ndarray:
        """Whether each of (N, d) `points` lies inside (signed distance < 0)."""
        return self.distance(points) < 0

    def rename(self, **names: str) -> Domain:
        """The same domain with boundary parts renamed, ``old=new`` (several old names may share
        a new one)."""
        return Renamed(self, names)

    def _points(self, points) -> np.ndarray:
        return point_array(points, "points", self.dim)

    def __or__(self, other: Domain) -> Domain:
        return Union(self, other)

    def __and__(self, other: Domain) -> Domain:
        return Intersection(self, other)

    def __sub__(self, other: Domain) -> Domain:
        return Difference(self, other)

    def __repr__(self) -> str:
        return f"<sphkit.geometry {self.describe()}>"


class Renamed(Domain):
    """`base` with its parts renamed by `names` (old -> new)."""

    def __init__(self, base: Domain, names: dict[str, str]):
        self.depth = getattr(base, "depth", 0)
        unknown = sorted(set(names) - set(base.parts))
        if unknown:
            raise ValueError(f"rename: no part named {unknown[0]!r}; the parts are {list(base.parts)}")
        for old, new in names.items():
            if not isinstance(new, str) or not new.isidentifier():
                raise ValueError(f"rename: the new name for {old!r} must be an identifier, got {new!r}")
        self.base, self.names = base, dict(names)
        self.dim = base.dim
        renamed = [names.get(p, p) for p in base.parts]
        self.parts = tuple(dict.fromkeys(renamed))
        self._index = np.array([self.parts.index(p) for p in renamed], dtype=np.int64)

    def distance(self, points):
        return self.base.distance(points)

    def bounds(self):
        return self.base.bounds()

    def sample_boundary(self, spacing, smallest, window=None):
        s = self.base.sample_boundary(spacing, smallest, window)
        return BoundarySample(s.points, s.normals, self._index[s.part], self.parts)

    @property
    def measure(self):
        return self.base.measure

    def boundary_size(self, smallest, window=None):
        return self.base.boundary_size(smallest, window)

    def describe(self):
        return {**self.base.describe(), "rename": self.names}


def _near_box(x: np.ndarray, order: np.ndarray, first: np.ndarray, lo, hi, pad: float) -> np.ndarray:
    """The indices of the points `x` within `pad` of the box [lo, hi] (`order` sorts x by its
    first coordinate, `first` is that coordinate sorted)."""
    a, b = np.searchsorted(first, lo[0] - pad, "left"), np.searchsorted(first, hi[0] + pad, "right")
    idx = order[a:b]
    sub = x[idx]
    return idx[np.all((sub >= lo - pad) & (sub <= hi + pad), axis=1)]


class _Combined(Domain):
    """Domains combined; the parts are the operands', in order. A combination of the same kind
    as its first operand (``a | b | c``, ``a - b - c``) holds the operands in one flat list
    (and a union or intersection flattens any operand of its kind), so that a combination of
    many shapes is evaluated in one loop, never by recursion. With more than
    :data:`DIRECT_OPERANDS` operands, an operand's distance is evaluated only at the points
    near its bounding box (see :meth:`Union.distance`)."""

    shape = ""
    #: whether (a op b) op c == a op (b op c), so that an operand of the same kind may be flattened
    _associative = True

    def __init__(self, *operands: Domain):
        if len(operands) < 2:
            raise ValueError(f"{self.shape}: needs at least two operands, got {len(operands)}")
        flat: list[Domain] = []
        for k, d in enumerate(operands):
            if not isinstance(d, Domain):
                raise TypeError(f"{self.shape}: operands must be sphkit.geometry domains, got {type(d).__name__}")
            if type(d) is type(self) and (k == 0 or self._associative):
                flat.extend(d.operands)  # type: ignore[attr-defined]
            else:
                flat.append(d)
        dims = {d.dim for d in flat}
        if len(dims) != 1:
            raise ValueError(f"{self.shape}: the operands are {' and '.join(f'{n}D' for n in sorted(dims))}")
        first = operands[0]
        seen: set[str] = set(first.parts) if type(first) is type(self) else set()
        for d in flat[len(first.operands) if type(first) is type(self) else 0 :]:  # type: ignore[attr-defined]
            clash = sorted(seen & set(d.parts))
            if clash:
                raise ValueError(
                    f"{self.shape}: {'both' if len(flat) == 2 else 'two'} operands have a boundary part named "
                    f"{clash[0]!r}; rename one first, "
                    f"e.g. second.rename({clash[0]}='hole')"
                )
            seen.update(d.parts)
        self.operands: tuple[Domain, ...] = tuple(flat)
        self.depth = 1 + max(getattr(d, "depth", 0) for d in flat)
        if self.depth > MAX_NESTING:
            raise ValueError(
                f"{self.shape}: combinations nested {self.depth} deep, more than the {MAX_NESTING} evaluated "
                "(geometry.domain.MAX_NESTING); combine shapes of one kind first (a | b | c is one flat union), "
                "e.g. subtract one union of all the holes"
            )
        self.dim = flat[0].dim
        self.parts = tuple(p for d in flat for p in d.parts)
        self._boxes: list[tuple[np.ndarray, np.ndarray]] | None = None

    def _operand_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        if self._boxes is None:
            self._boxes = [d.bounds() for d in self.operands]
        return self._boxes

    def _least(self, operands: range, points: np.ndarray) -> np.ndarray:
        """The least distance to the operands at `points`: exact with few operands; with more
        than :data:`DIRECT_OPERANDS`, capped at :meth:`_cap` (each operand evaluated only within
        the cap of its bounding box, its distance being at least the box's beyond it)."""
        if len(operands) <= DIRECT_OPERANDS:
            out = self.operands[operands[0]].distance(points)
            for k in operands[1:]:
                out = np.minimum(out, self.operands[k].distance(points))
            return out
        x = self._points(points)
        boxes = self._operand_boxes()
        cap = self._cap(operands)
        out = np.full(len(x), cap)
        order = np.argsort(x[:, 0], kind="stable")
        first = x[order, 0]
        for k in operands:
            idx = _near_box(x, order, first, *boxes[k], cap)
            if len(idx):
                out[idx] = np.minimum(out[idx], self.operands[k].distance(x[idx]))
        return out

    def _cap(self, operands: range) -> float:
        """The largest distance :meth:`_least` reports: the largest operand's bounding-box
        diagonal, and at least 1/64 of the diagonal of all of them."""
        boxes = [self._operand_boxes()[k] for k in operands]
        lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
        largest = max(float(np.linalg.norm(b[1] - b[0])) for b in boxes)
        return max(largest, float(np.linalg.norm(hi - lo)) / 64)

    def _own_window(self, smallest: float, window) -> Window | None:
        """The box the combination's boundary samples are asked for in: its bounding box grown by
        :data:`WINDOW_MARGIN` `smallest` spacings, within `window`; None when that is empty."""
        lo, hi = self.bounds()
        pad = WINDOW_MARGIN * smallest
        lo, hi = lo - pad, hi + pad
        checked = self._window(window)
        if checked is not None:
            lo, hi = np.maximum(lo, checked[0]), np.minimum(hi, checked[1])
        return (lo, hi) if np.all(lo <= hi) else None

    def _samples(self, spacing, smallest, window, inside: list[bool], flip: list[bool]) -> BoundarySample:
        """Each operand's boundary samples in the combination's window (:meth:`_own_window`),
        kept where they lie strictly outside every other operand (``inside[j]``: strictly inside
        operand j instead), normals reversed for the operands with ``flip``."""
        box = self._own_window(smallest, window)
        if box is None:
            return BoundarySample.empty(self.dim, self.parts)
        samples = [d.sample_boundary(spacing, smallest, box) for d in self.operands]
        points = np.vstack([s.points for s in samples])
        normals = np.vstack([-s.normals if f else s.normals for s, f in zip(samples, flip, strict=True)])
        owner = np.concatenate([np.full(len(s.points), k, dtype=np.int64) for k, s in enumerate(samples)])
        offsets = np.cumsum([0] + [len(d.parts) for d in self.operands])
        part = np.concatenate([s.part + offsets[k] for k, s in enumerate(samples)]).astype(np.int64)
        keep = np.ones(len(points), dtype=bool)
        tol = ON_BOUNDARY * smallest
        order = np.argsort(points[:, 0], kind="stable")
        first = points[order, 0]
        boxes = self._operand_boxes()
        for j, other in enumerate(self.operands):
            near = np.zeros(len(points), dtype=bool)
            near[_near_box(points, order, first, *boxes[j], 2 * tol)] = True
            if inside[j]:  # beyond the box is outside the operand
                keep &= near | (owner == j)
            at = np.flatnonzero(keep & near & (owner != j))
            if len(at):
                d = other.distance(points[at])
                keep[at[~(d < -tol if inside[j] else d > tol)]] = False
        return BoundarySample(points[keep], normals[keep], part[keep], self.parts)

    def describe(self):
        return {"shape": self.shape, "operands": [d.describe() for d in self.operands]}

    def boundary_size(self, smallest, window=None):
        """The operands' within the combination's window together: a combination samples its
        operands' boundaries there, then keeps the samples on its own."""
        box = self._own_window(smallest, window)
        if box is None:
            return 0.0
        sizes = [d.boundary_size(smallest, box) for d in self.operands]
        return None if any(s is None for s in sizes) else float(sum(sizes))  # type: ignore[arg-type]


class Union(_Combined):
    """Points in any operand."""

    shape = "union"

    def distance(self, points):
        """The least of the operands' distances; with more than :data:`DIRECT_OPERANDS` operands
        capped at the largest operand's bounding-box diagonal (at least 1/64 of the union's):
        a bound with the right sign, exact within the cap."""
        return self._least(range(len(self.operands)), points)

    def bounds(self):
        corners = self._operand_boxes()
        return np.min([c[0] for c in corners], axis=0), np.max([c[1] for c in corners], axis=0)

    def sample_boundary(self, spacing, smallest, window=None):
        n = len(self.operands)
        return self._samples(spacing, smallest, window, [False] * n, [False] * n)


class Intersection(_Combined):
    """Points in every operand. Operands whose bounding boxes do not overlap are refused when
    combined; an intersection empty otherwise when particles are generated on it."""

    shape = "intersection"

    def __init__(self, *operands: Domain):
        super().__init__(*operands)
        self.bounds()

    def distance(self, points):
        out = self.operands[0].distance(points)
        for d in self.operands[1:]:
            out = np.maximum(out, d.distance(points))
        return out

    def bounds(self):
        corners = self._operand_boxes()
        lo, hi = np.max([c[0] for c in corners], axis=0), np.min([c[1] for c in corners], axis=0)
        if np.any(hi <= lo):
            raise ValueError("intersection: the operands' bounding boxes do not overlap: the domain is empty")
        return lo, hi

    def sample_boundary(self, spacing, smallest, window=None):
        n = len(self.operands)
        return self._samples(spacing, smallest, window, [True] * n, [False] * n)


class Difference(_Combined):
    """Points in the first operand and in none of the others (a hole's normals point into it);
    ``a - b - c`` is one difference of three operands."""

    shape = "difference"
    _associative = False

    def distance(self, points):
        holes = self._least(range(1, len(self.operands)), points)
        return np.maximum(self.operands[0].distance(points), -holes)

    def bounds(self):
        return self.operands[0].bounds()

    def sample_boundary(self, spacing, smallest, window=None):
        n = len(self.operands)
        return self._samples(spacing, smallest, window, [True] + [False] * (n - 1), [False] + [True] * (n - 1))
