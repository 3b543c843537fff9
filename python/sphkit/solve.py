"""Temporary stand-in until the faer solve layer lands (scipy SuperLU)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl


@dataclass
class Solution:
    x: np.ndarray
    residual: float
    condition: float
    method: str
    timings: dict


def solve(A, b, *, method="auto"):
    t0 = time.perf_counter()
    x = spl.spsolve(sp.csc_matrix(A), b)
    t = time.perf_counter() - t0
    r = np.linalg.norm(A @ x - b) / max(np.linalg.norm(b), 1e-300)
    return Solution(x, float(r), float("nan"), "sparse_lu(scipy)", {"factorise": t, "solve": 0.0})
