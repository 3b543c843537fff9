"""Partition particles over ranks: recursive coordinate bisection, and each part's halo.

Each rank owns the particles of one part, a box of space: the particle set is split along the
longest side of its bounding box at the count that gives each side its share of the ranks,
then each side is split again, until there is one part per rank. Parts hold equal counts to
within one particle, and their boxes are compact (a part's halo grows with its surface, which
bisection keeps small). A part's halo is every particle of the other parts within `width` of
its box: a superset of the neighbours any of its rows can reach when `width` covers the
widest neighbour search the plan makes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Partition:
    """``parts[r]``: the (sorted) indices rank r owns; ``halos[r]``: the indices of other
    ranks' particles within ``width`` of part r's box. Global numbers follow the parts: rank r
    owns ``offsets[r]:offsets[r + 1]``, in the order of ``parts[r]``."""

    parts: list[np.ndarray]
    halos: list[np.ndarray]
    width: float

    @property
    def offsets(self) -> np.ndarray:
        """Where each rank's global numbers start, and the total at the end."""
        return np.concatenate([[0], np.cumsum([len(p) for p in self.parts])]).astype(np.int64)

    def global_numbers(self) -> np.ndarray:
        """The global number of each particle (by its index in the partitioned set)."""
        n = int(self.offsets[-1])
        numbers = np.empty(n, dtype=np.int64)
        for r, part in enumerate(self.parts):
            numbers[part] = self.offsets[r] + np.arange(len(part))
        return numbers


def bisect(points: np.ndarray, parts: int) -> list[np.ndarray]:
    """`parts` sorted index arrays of about equal size, each a box of space (recursive
    coordinate bisection; deterministic). ValueError when there are fewer points than parts."""
    n = len(points)
    if parts < 1:
        raise ValueError(f"parts must be >= 1, got {parts}")
    if n < parts:
        raise ValueError(
            f"partition: {n} particles cannot give each of {parts} ranks a particle (a rank would be empty): "
            "use fewer ranks or more particles"
        )
    out: list[np.ndarray] = []
    pending = [(np.arange(n), parts)]
    while pending:
        idx, k = pending.pop()
        if k == 1:
            out.append(np.sort(idx))
            continue
        sub = points[idx]
        axis = int(np.argmax(sub.max(axis=0) - sub.min(axis=0)))
        left = k // 2
        m = len(idx) * left // k
        # stable order along the axis, ties broken by index: the same split on every run
        order = np.lexsort((idx, sub[:, axis]))
        # the right side is pushed first so the parts come out in order, left to right
        pending.append((idx[order[m:]], k - left))
        pending.append((idx[order[:m]], left))
    return out


def halos(points: np.ndarray, parts: list[np.ndarray], width: float) -> list[np.ndarray]:
    """For each part, the (sorted) indices of the other parts' particles within `width` of its
    bounding box, along every axis."""
    owner = np.empty(len(points), dtype=np.int64)
    for r, part in enumerate(parts):
        owner[part] = r
    out = []
    for r, part in enumerate(parts):
        own = points[part]
        lo, hi = own.min(axis=0) - width, own.max(axis=0) + width
        near = np.all((points >= lo) & (points <= hi), axis=1) & (owner != r)
        out.append(np.flatnonzero(near))
    return out


def partition(points: np.ndarray, ranks: int, width: float) -> Partition:
    """The parts of :func:`bisect` and their halos of `width`."""
    parts = bisect(points, ranks)
    return Partition(parts, halos(points, parts, width), width)
