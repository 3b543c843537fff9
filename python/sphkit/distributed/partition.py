"""Partition particles over ranks: recursive coordinate bisection, and each part's halo.

Each rank owns the particles of one part, a cell of space: the particle set is split along the
longest side of its bounding box at the count that gives each side its share of the ranks,
then each side is split again, until there is one part per rank. Parts hold equal counts to
within one particle, and their cells are compact boxes (a part's halo grows with its surface,
which bisection keeps small). A part's halo is every particle of the other parts within
`width` of its cell, found while splitting: a particle within `width` of a cut goes down both
sides, so the work is O(N log P), not a pass over every particle per part. It holds every
neighbour any of the part's rows can reach when `width` covers the widest neighbour search
the plan makes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Partition:
    """``parts[r]``: the (sorted) indices rank r owns; ``halos[r]``: the (sorted) indices of
    other ranks' particles within ``width`` of part r's cell. Global numbers follow the parts:
    rank r owns ``offsets[r]:offsets[r + 1]``, in the order of ``parts[r]``."""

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


def partition(points: np.ndarray, ranks: int, width: float) -> Partition:
    """`ranks` parts of about equal size by recursive coordinate bisection (deterministic),
    with their halos of `width`. ValueError when a rank would be empty."""
    n = len(points)
    if ranks < 1:
        raise ValueError(f"ranks must be >= 1, got {ranks}")
    if n < ranks:
        raise ValueError(
            f"partition: {n} particles cannot give each of {ranks} ranks a particle (a rank would be empty): "
            "use fewer ranks or more particles"
        )
    parts: list[np.ndarray] = []
    halos: list[np.ndarray] = []
    # (owned indices, indices within `width` of the cell, ranks to split them over)
    pending = [(np.arange(n), np.arange(n), ranks)]
    while pending:
        own, near, k = pending.pop()
        if k == 1:
            own = np.sort(own)
            parts.append(own)
            halos.append(np.setdiff1d(near, own, assume_unique=True))
            continue
        sub = points[own]
        axis = int(np.argmax(sub.max(axis=0) - sub.min(axis=0)))
        left = k // 2
        m = len(own) * left // k
        # stable order along the axis, ties broken by index: the same split on every run
        order = np.lexsort((own, sub[:, axis]))
        cut = sub[order[m], axis]  # the left cell is x <= cut, the right x >= cut
        x = points[near, axis]
        # the right side is pushed first so the parts come out in order, left to right
        pending.append((own[order[m:]], near[x >= cut - width], k - left))
        pending.append((own[order[:m]], near[x <= cut + width], left))
    return Partition(parts, halos, width)
