"""Temporary stand-in until the cell-list neighbour search lands (scipy cKDTree)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


class _Result:
    def __init__(self, indptr, indices):
        self.indptr, self.indices = indptr, indices


class _Search:
    def __init__(self, points, radius):
        self.tree, self.radius = cKDTree(points), radius

    def query(self, other):
        lists = self.tree.query_ball_point(other, self.radius * (1 + 1e-12), return_sorted=True)
        indptr = np.zeros(len(lists) + 1, dtype=np.int64)
        indptr[1:] = np.cumsum([len(x) for x in lists])
        indices = (
            np.concatenate([np.asarray(x, dtype=np.int64) for x in lists]) if len(lists) else np.zeros(0, np.int64)
        )
        return _Result(indptr, indices)


def neighbours(points, radius):
    return _Search(points, radius)
