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
    if arr.dtype.kind not in "fiu":  # floats and (unsigned) integers; not bool, complex or objects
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


def particles(
    points, volumes=None, *, name: str = "points", dim: int | None = None, periodic: list[float] | None = None
) -> _native.Particles:
    """Positions (and volumes: an array of one per particle, or one number for all) as checked
    native particles; with `periodic` (a box length per axis, inf for an open axis) the
    coordinates are wrapped into the box and the operators use minimum images."""
    arr = point_array(points, name, dim)
    if periodic is not None:
        arr = arr.copy()
        for a, length in enumerate(periodic):
            if np.isfinite(length):
                arr[:, a] = np.mod(arr[:, a], length)
    if volumes is None:
        return _native.Particles(arr, name=name, periodic=periodic)
    vol = real_array(volumes, "volumes")
    if vol.ndim == 0:
        vol = np.full(arr.shape[0], float(vol))
    if vol.shape != (arr.shape[0],):
        raise ValueError(f"volumes must have shape ({arr.shape[0]},), got {vol.shape}")
    return _native.Particles(arr, vol, name=name, periodic=periodic)


def choice(value, name: str, choices) -> str:
    """`value`, a str among `choices` (TypeError for a non-str, ValueError listing the choices)."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, got {type(value).__name__}")
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; choose one of {list(choices)}")
    return value


def periodic_box(value, dim: int) -> list[float] | None:
    """Box lengths per axis as floats (inf for an open axis), or None."""
    if value is None:
        return None
    if isinstance(value, numbers.Real | np.floating | np.integer) and not isinstance(value, bool):
        return [float(value)] * dim
    try:
        entries = list(value)
    except TypeError:
        raise TypeError(f"periodic must be None, a box length or one per axis, got {type(value).__name__}") from None
    if len(entries) != dim:
        raise ValueError(f"periodic needs one box length per axis ({dim}), got {len(entries)}")
    out = []
    for a, e in enumerate(entries):
        if e is None:
            out.append(float("inf"))
        elif isinstance(e, bool) or not isinstance(e, numbers.Real | np.floating | np.integer):
            raise TypeError(f"periodic[{a}] must be a real box length or None, got {type(e).__name__}")
        else:
            out.append(float(e))
    return out
