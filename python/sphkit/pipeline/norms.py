"""Error norms over the particles: the max and the volume-weighted l2."""

from __future__ import annotations

import numpy as np


def norms(values: np.ndarray, volumes: np.ndarray) -> tuple[float, float]:
    """The max and the volume-weighted l2 norm of `values`, without overflow in the squares."""
    size = np.abs(values)
    largest = float(size.max())
    if not (largest > 0 and np.isfinite(largest)):
        return largest, largest
    return largest, largest * float(np.sqrt(np.sum(volumes * (size / largest) ** 2) / np.sum(volumes)))


def errors_against(u: np.ndarray, exact: np.ndarray | None, volumes: np.ndarray) -> dict:
    """The absolute ``max`` error and the volume-weighted ``l2`` error of `u` (empty without
    an exact solution)."""
    if exact is None:
        return {}
    largest, l2 = norms(u - exact, volumes)
    return {"max": largest, "l2": l2}
