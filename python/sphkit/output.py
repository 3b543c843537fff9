"""Results as files ParaView opens, written through meshio (the optional ``mesh`` extra).

The particles are a point cloud (one meshio ``vertex`` cell per particle; 1D and 2D points
padded with zeros to the three coordinates VTK wants) with point data:

============  ===============================================================================
name          value at each particle
============  ===============================================================================
``u``         the solution
``exact``     the exact solution (when the problem has one)
``error``     ``u - exact`` (when the problem has an exact solution)
``part``      the boundary part it lies on, an index into ``particles.boundary.parts`` (for a
              box, into its sides ``left, right, bottom, top, back, front``); -1 inside. A
              particle on several parts (a corner) takes the lowest index
``normal``    the outward unit normal (three components); zero inside; at a corner the
              normalised mean of its parts' normals
``volume``    the particle's volume
============  ===============================================================================

:func:`write_particles` writes one solution (``.vtu``, or ``.xdmf`` with an HDF5 file beside
it, which needs h5py); :func:`write_series` writes a solution at several times as one series:
a ``.pvd`` collection of one ``.vtu`` per time, or one ``.xdmf`` time series with its data
inline. :meth:`sphkit.BvpResult.save` and :meth:`sphkit.EvolveResult.save` call them.
"""

from __future__ import annotations

import types
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .boundary import SIDES
from .particles import BoundaryNodes, ParticleSet

__all__ = [
    "SERIES_SUFFIXES",
    "STEADY_SUFFIXES",
    "padded",
    "particle_fields",
    "require_meshio",
    "write_particles",
    "write_series",
]

#: the suffixes :func:`write_particles` takes (the first is the default)
STEADY_SUFFIXES = (".vtu", ".xdmf")
#: the suffixes :func:`write_series` takes (the first is the default)
SERIES_SUFFIXES = (".pvd", ".xdmf")


def require_meshio(purpose: str) -> types.ModuleType:
    """The meshio module, or an ImportError saying that `purpose` (e.g. "reading mesh
    files") needs it and how to install it."""
    try:
        import meshio
    except ImportError:
        raise ImportError(f'{purpose} needs meshio: pip install "sphkit[mesh]"') from None
    return meshio


def padded(values: np.ndarray) -> np.ndarray:
    """(N, d) coordinates or vectors as (N, 3), zeros in the missing components (VTK's points
    and vectors have three)."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    out = np.zeros((len(values), 3))
    out[:, : values.shape[1]] = values
    return out


def particle_fields(particles: ParticleSet) -> dict[str, np.ndarray]:
    """The point data of `particles` that does not change with the solution: ``part`` (int,
    -1 inside), ``normal`` (N, 3; zero inside) and ``volume``. See the module docs for corners."""
    n, dim = particles.points.shape
    part = np.full(n, -1, dtype=np.int64)
    normal = np.zeros((n, dim))
    nodes = _boundary_nodes(particles)
    if nodes is not None and len(nodes.index):
        index = np.asarray(nodes.index, dtype=np.int64)
        entry_part = np.asarray(nodes.part, dtype=np.int64)
        part[index] = np.iinfo(np.int64).max
        np.minimum.at(part, index, entry_part)
        np.add.at(normal, index, np.asarray(nodes.normals, dtype=float))
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        normal /= np.where(length > 1e-12, length, 1.0)
        normal[length[:, 0] <= 1e-12] = 0.0
    return {"part": part, "normal": padded(normal), "volume": np.asarray(particles.volumes, dtype=float)}


def _boundary_nodes(particles: ParticleSet) -> BoundaryNodes | None:
    """The boundary entries of `particles`: ``boundary``, or a box's walls (``on_wall``, whose
    part indices are the sides in :data:`sphkit.boundary.SIDES` order); None when neither."""
    if particles.boundary is None and particles.on_wall is None:
        return None
    dim = particles.points.shape[1]
    return particles.boundary_nodes(tuple(s for axis in SIDES[:dim] for s in axis))


def solution_fields(u: np.ndarray, exact: np.ndarray | None) -> dict[str, np.ndarray]:
    """``u``, and with `exact` also ``exact`` and ``error`` (``u - exact``)."""
    u = np.asarray(u, dtype=float)
    if exact is None:
        return {"u": u}
    exact = np.asarray(exact, dtype=float)
    return {"u": u, "exact": exact, "error": u - exact}


def checked_path(path, suffixes: tuple[str, ...]) -> Path:
    """`path` as a Path, with the first of `suffixes` added when it has none; ValueError naming
    `path` when its suffix is not one of them."""
    if not isinstance(path, str | Path):
        raise TypeError(f"path must be a str or a pathlib.Path, got {type(path).__name__}")
    out = Path(path)
    if not out.name or out.name in (".", ".."):
        raise ValueError(f"path: give a file name, got {str(path)!r}")
    if not out.suffix:
        return out.with_name(out.name + suffixes[0])
    if out.suffix.lower() not in suffixes:
        raise ValueError(f"path: unsupported suffix {out.suffix!r} in {str(path)!r}; use one of {', '.join(suffixes)}")
    return out


def _cells(n: int) -> list[tuple[str, np.ndarray]]:
    return [("vertex", np.arange(n, dtype=np.int64)[:, None])]


def write_particles(
    path, points: np.ndarray, u: np.ndarray, exact: np.ndarray | None, particles: ParticleSet | None
) -> Path:
    """Write the solution `u` (and `exact`, and the error, when given) at `points` with the
    fields of `particles` (none when it is None) to `path`: ``.vtu`` (the default when `path`
    has no suffix) or ``.xdmf`` (with meshio's HDF5 file beside it: needs h5py). Returns the
    path written. ValueError naming `path` for another suffix."""
    target = checked_path(path, STEADY_SUFFIXES)
    meshio = require_meshio(f"writing {target.suffix}")
    if target.suffix.lower() == ".xdmf":
        _require_h5py()
    data = solution_fields(u, exact)
    if particles is not None:
        data.update(particle_fields(particles))
    meshio.Mesh(padded(points), _cells(len(points)), point_data=data).write(target)
    return target


def _require_h5py() -> None:
    try:
        import h5py  # noqa: F401
    except ImportError:
        raise ImportError(
            "writing .xdmf needs h5py (meshio writes its data as HDF5): pip install h5py, or save as .vtu"
        ) from None


def write_series(
    path,
    points: np.ndarray,
    t: np.ndarray,
    history: np.ndarray,
    exact: np.ndarray | None,
    particles: ParticleSet | None,
) -> Path:
    """Write the solutions ``history[k]`` at the times ``t[k]`` (and ``exact[k]`` and the
    error, when `exact` is given: one row per time) at `points` as one series ParaView opens
    with its time steps: ``.pvd`` (the default when `path` has no suffix), a collection file
    referring to one ``.vtu`` per time beside it (``<stem>_<k>.vtu``), or ``.xdmf``, one
    temporal collection with its data inline (no HDF5 file). Returns the path of the
    collection. ValueError naming `path` for another suffix."""
    target = checked_path(path, SERIES_SUFFIXES)
    meshio = require_meshio(f"writing {target.suffix}")
    t = np.asarray(t, dtype=float)
    history = np.asarray(history, dtype=float)
    if history.shape != (len(t), len(points)) or (exact is not None and np.shape(exact) != history.shape):
        raise ValueError(
            f"history (and exact) must have one row per time and one column per point, got {history.shape}"
        )
    static = {} if particles is None else particle_fields(particles)
    fields = [{**solution_fields(history[k], None if exact is None else exact[k]), **static} for k in range(len(t))]
    xyz, cells = padded(points), _cells(len(points))
    if target.suffix.lower() == ".xdmf":
        # inline XML data: meshio 5.3's TimeSeriesWriter opens its HDF5 file in the working
        # directory rather than beside the .xdmf file it refers to it from
        with meshio.xdmf.TimeSeriesWriter(target, data_format="XML") as writer:
            writer.write_points_cells(xyz, cells)
            for time, data in zip(t, fields, strict=True):
                writer.write_data(float(time), point_data=data)
        return target
    steps = step_paths(target, len(t), ".vtu")
    for step, data in zip(steps, fields, strict=True):
        meshio.Mesh(xyz, cells, point_data=data).write(step)
    write_collection(target, t, steps)
    return target


def step_paths(target: Path, count: int, suffix: str) -> list[Path]:
    """The files of a series' `count` steps beside its collection `target`:
    ``<stem>_0000<suffix>``, ..."""
    width = max(4, len(str(count - 1)))
    return [target.with_name(f"{target.stem}_{k:0{width}d}{suffix}") for k in range(count)]


def write_collection(target: Path, t: np.ndarray, steps: list[Path]) -> None:
    """The ``.pvd`` collection `target` of the datasets `steps` (beside it) at the times `t`."""
    collection = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    datasets = ET.SubElement(collection, "Collection")
    for time, step in zip(t, steps, strict=True):
        ET.SubElement(datasets, "DataSet", timestep=repr(float(time)), group="", part="0", file=step.name)
    ET.indent(collection)
    ET.ElementTree(collection).write(target, encoding="utf-8", xml_declaration=True)
