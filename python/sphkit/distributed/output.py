"""A distributed solution as one dataset ParaView opens: each rank writes its owned particles
as a ``.vtu`` piece (a point cloud, as :func:`sphkit.output.write_particles` writes), and rank
0 writes the parallel ``.pvtu`` file that lists the pieces and their point data."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..output import checked_path, padded, require_meshio, solution_fields
from .comm import collectively


def write_pieces(path, comm, points: np.ndarray, u: np.ndarray, exact: np.ndarray | None, volumes: np.ndarray) -> Path:
    """Write `path` (``.pvtu``; the suffix is added when missing) and its pieces
    ``<stem>/<stem>_<rank>.vtu`` beside it, one per rank of `comm`, with point data ``u``,
    ``exact`` and ``error`` (when the exact solution is known) and ``volume``. Collective;
    returns the ``.pvtu`` path on every rank. ValueError naming `path` for another suffix."""
    target = checked_path(path, (".pvtu",))
    folder = target.with_suffix("")
    rank = comm.Get_rank()
    if rank == 0:
        folder.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    piece = folder / f"{folder.name}_{rank}.vtu"
    collectively(comm, _write_piece, piece, points, u, exact, volumes)
    names = [*solution_fields(u, exact), "volume"]
    if rank == 0:
        collectively(comm, _write_index, target, folder, comm.Get_size(), names)
    else:
        collectively(comm, lambda: None)
    return target


def _write_piece(piece: Path, points, u, exact, volumes) -> None:
    meshio = require_meshio("writing .pvtu")
    data = {**solution_fields(u, exact), "volume": np.asarray(volumes, dtype=float)}
    cells = [("vertex", np.arange(len(points), dtype=np.int64)[:, None])]
    meshio.Mesh(padded(points), cells, point_data=data).write(piece)


def _write_index(target: Path, folder: Path, ranks: int, names: list[str]) -> None:
    root = ET.Element("VTKFile", type="PUnstructuredGrid", version="1.0", byte_order="LittleEndian")
    grid = ET.SubElement(root, "PUnstructuredGrid", GhostLevel="0")
    data = ET.SubElement(grid, "PPointData", Scalars="u")
    for name in names:
        ET.SubElement(data, "PDataArray", type="Float64", Name=name, NumberOfComponents="1")
    points = ET.SubElement(grid, "PPoints")
    ET.SubElement(points, "PDataArray", type="Float64", NumberOfComponents="3")
    for r in range(ranks):
        ET.SubElement(grid, "Piece", Source=f"{folder.name}/{folder.name}_{r}.vtu")
    ET.indent(root)
    ET.ElementTree(root).write(target, xml_declaration=True, encoding="utf-8")
