"""Argument checks shared by the public API: one place that turns input into what Rust takes.

Shapes and types are checked here; values (finite coordinates, positive volumes) are checked
once, in Rust, when the particles are copied into a ``_native.Particles``.
"""

from __future__ import annotations

import numbers

import numpy as np

from . import _native


def real_array(value, name: str) -> np.ndarray:
    """`value` as a C-contiguous float64 array of the same shape (ints, float32 and strided views
    are converted; a scalar stays 0-d)."""
    arr = np.asarray(value)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name} must be an array of real numbers, got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=np.float64).reshape(arr.shape)


def positive_scalar(value, name: str) -> float:
    """`value` as a finite float > 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real | np.floating | np.integer):
        raise TypeError(f"{name} must be a real scalar, got {type(value).__name__}")
    x = float(value)
    if not (np.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be finite and > 0, got {x}")
    return x


def point_array(value, name: str, dim: int | None = None) -> np.ndarray:
    """`value` as a C-contiguous float64 array of shape (N, d), d in 1..3 (or d == dim); a 1-D
    array is N points in 1D."""
    arr = real_array(value, name)
    if arr.ndim == 0:
        raise ValueError(f"{name} must have shape (N,) or (N, d), got a scalar")
    if arr.ndim == 1 and dim in (None, 1):
        arr = arr.reshape(-1, 1)
    if dim is None:
        if arr.ndim != 2 or not 1 <= arr.shape[1] <= 3:
            raise ValueError(f"{name} must have shape (N,) or (N, d) with 1 <= d <= 3, got {arr.shape}")
    elif arr.ndim != 2 or arr.shape[1] != dim:
        expected = "(M,) or (M, 1)" if dim == 1 else f"(M, {dim})"
        raise ValueError(f"{name} must have shape {expected} to match the data, got {arr.shape}")
    return arr


def particles(points, volumes=None, *, name: str = "points", dim: int | None = None) -> _native.Particles:
    """Positions (and volumes: an array of one per particle, or one number for all) as checked
    native particles."""
    arr = point_array(points, name, dim)
    if volumes is None:
        return _native.Particles(arr, name=name)
    vol = real_array(volumes, "volumes")
    if vol.ndim == 0:
        vol = np.full(arr.shape[0], float(vol))
    if vol.shape != (arr.shape[0],):
        raise ValueError(f"volumes must have shape ({arr.shape[0]},), got {vol.shape}")
    return _native.Particles(arr, vol, name=name)


def choice(value, name: str, choices) -> str:
    """`value`, a str among `choices` (TypeError for a non-str, ValueError listing the choices)."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, got {type(value).__name__}")
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; choose one of {list(choices)}")
    return value
