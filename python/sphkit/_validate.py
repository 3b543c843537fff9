"""Argument checks shared by the public API: one place that turns input into what Rust takes."""

from __future__ import annotations

import numbers

import numpy as np


def real_array(value, name: str) -> np.ndarray:
    """`value` as a C-contiguous float64 array (ints, float32 and strided views are converted)."""
    arr = np.asarray(value)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name} must be an array of real numbers, got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def positive_scalar(value, name: str) -> float:
    """`value` as a finite float > 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real | np.floating | np.integer):
        raise TypeError(f"{name} must be a real scalar, got {type(value).__name__}")
    x = float(value)
    if not (np.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be finite and > 0, got {x}")
    return x
