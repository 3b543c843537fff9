"""The domain interface, boundary samples, and constructive solid geometry.

A :class:`Domain` knows its dimension, its named boundary parts, a signed distance (negative
inside) and how to place particles on its boundary at a given spacing, each with its outward
unit normal and its part. ``a | b``, ``a & b`` and ``a - b`` combine domains
(:class:`Union`, :class:`Intersection`, :class:`Difference`); the parts keep their operands'
names, and :meth:`Domain.rename` resolves a clash.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validate import point_array

#: a spacing field: the wanted particle spacing (a length) at each of (N, d) points
SpacingField = Callable[[np.ndarray], np.ndarray]
#: a boundary sample within this many spacings of another domain's boundary is on it
ON_BOUNDARY = 1e-9
#: points per axis of the grid that estimates the measure of a combined or implicit domain
MEASURE_GRID = {2: 512, 3: 96}


def lattice(axes) -> np.ndarray:
    """The points (N, d) of the tensor grid of `axes` (one coordinate array per axis)."""
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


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

    def sample_boundary(self, spacing: SpacingField, smallest: float) -> BoundarySample:
        """Points on the boundary about `spacing` apart (`smallest`: the spacing's minimum)."""
        raise NotImplementedError

    def describe(self) -> dict:
        """The domain as a JSON-ready dict (its shape and parameters), for records."""
        raise NotImplementedError

    @property
    def measure(self) -> float:
        """Area (2D) or volume (3D), estimated on a grid when not known exactly."""
        lo, hi = self.bounds()
        m = MEASURE_GRID[self.dim]
        axes = [lo[a] + (hi[a] - lo[a]) * (np.arange(m) + 0.5) / m for a in range(self.dim)]
        cell = float(np.prod((hi - lo) / m))
        inside = 0
        base = lattice(axes[:-1])
        for last in axes[-1]:  # one slab at a time: memory stays at m^(d-1) points
            pts = np.hstack([base, np.full((len(base), 1), last)])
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

    def sample_boundary(self, spacing, smallest):
        s = self.base.sample_boundary(spacing, smallest)
        return BoundarySample(s.points, s.normals, self._index[s.part], self.parts)

    @property
    def measure(self):
        return self.base.measure

    def describe(self):
        return {**self.base.describe(), "rename": self.names}


class _Combined(Domain):
    """Two domains combined; parts are the first's, then the second's."""

    shape = ""

    def __init__(self, first: Domain, second: Domain):
        for d in (first, second):
            if not isinstance(d, Domain):
                raise TypeError(f"{self.shape}: operands must be sphkit.geometry domains, got {type(d).__name__}")
        if first.dim != second.dim:
            raise ValueError(f"{self.shape}: the operands are {first.dim}D and {second.dim}D")
        clash = sorted(set(first.parts) & set(second.parts))
        if clash:
            raise ValueError(
                f"{self.shape}: both operands have a boundary part named {clash[0]!r}; rename one first, "
                f"e.g. second.rename({clash[0]}='hole')"
            )
        self.first, self.second, self.dim = first, second, first.dim
        self.parts = first.parts + second.parts

    def _kept(self, own: Domain, other: Domain, spacing, smallest, inside: bool, flip: bool = False):
        """`own`'s boundary samples strictly inside (or outside) `other`."""
        s = own.sample_boundary(spacing, smallest)
        if not len(s.points):
            return s
        d = other.distance(s.points)
        tol = ON_BOUNDARY * smallest
        return s.select(d < -tol if inside else d > tol, flip)

    def describe(self):
        return {"shape": self.shape, "operands": [self.first.describe(), self.second.describe()]}


class Union(_Combined):
    """Points in either operand."""

    shape = "union"

    def distance(self, points):
        return np.minimum(self.first.distance(points), self.second.distance(points))

    def bounds(self):
        (a0, a1), (b0, b1) = self.first.bounds(), self.second.bounds()
        return np.minimum(a0, b0), np.maximum(a1, b1)

    def sample_boundary(self, spacing, smallest):
        a = self._kept(self.first, self.second, spacing, smallest, inside=False)
        b = self._kept(self.second, self.first, spacing, smallest, inside=False)
        return BoundarySample.join(a, b)


class Intersection(_Combined):
    """Points in both operands."""

    shape = "intersection"

    def distance(self, points):
        return np.maximum(self.first.distance(points), self.second.distance(points))

    def bounds(self):
        (a0, a1), (b0, b1) = self.first.bounds(), self.second.bounds()
        lo, hi = np.maximum(a0, b0), np.minimum(a1, b1)
        if np.any(hi <= lo):
            raise ValueError("intersection: the operands' bounding boxes do not overlap: the domain is empty")
        return lo, hi

    def sample_boundary(self, spacing, smallest):
        a = self._kept(self.first, self.second, spacing, smallest, inside=True)
        b = self._kept(self.second, self.first, spacing, smallest, inside=True)
        return BoundarySample.join(a, b)


class Difference(_Combined):
    """Points in the first operand and not in the second (a hole's normals point into it)."""

    shape = "difference"

    def distance(self, points):
        return np.maximum(self.first.distance(points), -self.second.distance(points))

    def bounds(self):
        return self.first.bounds()

    def sample_boundary(self, spacing, smallest):
        a = self._kept(self.first, self.second, spacing, smallest, inside=False)
        b = self._kept(self.second, self.first, spacing, smallest, inside=True, flip=True)
        return BoundarySample.join(a, b)
