"""Particles read from a mesh file (meshio, the optional ``mesh`` extra): the mesh's nodes are
the particles, its boundary facets give the boundary parts (gmsh physical groups by name, or one
part ``boundary``) and the outward normals."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np

from ..output import require_meshio
from ..particles import BoundaryNodes, ParticleSet
from .domain import Domain
from .shapes import MAX_LENGTH

#: the volume cells of each dimension, and their boundary facets
CELLS = {2: ("triangle", "line"), 3: ("tetra", "triangle")}


class PointCloud(Domain):
    """The domain of particles read from a file: its dimension, boundary parts and bounding box,
    and the measure of its mesh. It has no signed distance: its particles are given (pass them
    to :func:`sphkit.bvp.solve_bvp` as ``particles=``), not generated."""

    def __init__(self, dim: int, parts: tuple[str, ...], lo, hi, measure: float, source: str):
        self.dim, self.parts, self.source = dim, parts, source
        self._lo, self._hi, self._measure = np.asarray(lo, float), np.asarray(hi, float), float(measure)

    def distance(self, points):
        raise ValueError(
            f"the particles read from {self.source} have no signed distance to generate more on: "
            "solve on them with solve_bvp(problem, method, particles=...)"
        )

    def sample_boundary(self, spacing, smallest, window=None):
        return self.distance(None)

    def bounds(self):
        return self._lo.copy(), self._hi.copy()

    @property
    def measure(self):
        return self._measure

    def describe(self):
        return {"shape": "file", "path": self.source, "parts": list(self.parts)}


def read_particles(path) -> tuple[PointCloud, ParticleSet]:
    """The domain and the particles of the 2D (triangles) or 3D (tetrahedra) mesh at `path`,
    in any format meshio reads. Volumes are each element's measure shared among its vertices;
    the spacing is the mean edge length. Boundary parts are the facet cells' gmsh physical
    groups (named from the file's field data, else ``tag<n>``), or one part ``boundary`` made of
    the facets only one element has. A node's normal on a part is the mean of the outward
    normals of its facets there.

    Refused with a ``ValueError`` naming the file: a file meshio cannot read, a cell index
    outside ``0 .. nodes - 1``, a node with a non-finite coordinate or one above
    :data:`~sphkit.geometry.shapes.MAX_LENGTH` in magnitude, a triangle mesh whose nodes
    do not lie in one plane z = const (a surface in 3D is not a 2D domain), and a degenerate
    element (zero area or volume, to rounding)."""
    meshio = require_meshio("reading mesh files")
    source = str(path)
    if not Path(source).is_file():
        raise ValueError(f"path: no file {source!r}")
    said = io.StringIO()
    try:
        # meshio prints why a reader failed (to stdout) before exiting: keep it for the message,
        # off the caller's output (sphkit run --json prints only JSON there)
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            mesh = meshio.read(source)
    except (Exception, SystemExit) as exc:  # meshio exits on some unreadable files
        why = " ".join(said.getvalue().split()) if isinstance(exc, SystemExit) else f"{type(exc).__name__}: {exc}"
        raise ValueError(f"path: meshio cannot read {source!r} as a mesh ({why or type(exc).__name__})") from None
    dim = 3 if "tetra" in mesh.cells_dict else 2
    volume_type, facet_type = CELLS[dim]
    if volume_type not in mesh.cells_dict:
        raise ValueError(f"{source}: no {volume_type} cells: sphkit reads triangle (2D) and tetrahedron (3D) meshes")
    all_points = np.asarray(mesh.points, dtype=float)
    cells = _checked_cells(mesh.cells_dict[volume_type], len(all_points), volume_type, source)
    if len(cells) == 0:
        raise ValueError(f"{source}: the mesh has no {volume_type} cells")
    used = np.unique(cells)
    bad = used[~np.all(np.isfinite(all_points[used]), axis=1)]
    if len(bad):
        raise ValueError(f"{source}: node {int(bad[0])} has a non-finite coordinate {all_points[bad[0]].tolist()}")
    far = used[np.abs(all_points[used]).max(axis=1) > MAX_LENGTH]
    if len(far):
        raise ValueError(
            f"{source}: node {int(far[0])} at {all_points[far[0]].tolist()} is beyond the coordinates sphkit's "
            f"geometry takes (at most {MAX_LENGTH:g} in magnitude)"
        )
    if dim == 2 and all_points.shape[1] > 2:
        z = all_points[used, 2]
        extent = float(np.ptp(all_points[used, :2], axis=0).max())
        if np.ptp(z) > 1e-10 * max(extent, np.abs(z).max()):
            raise ValueError(
                f"{source}: the triangles' nodes span z in [{z.min():g}, {z.max():g}]: sphkit reads a triangle "
                "mesh as a 2D domain in a plane z = const, not a surface in 3D"
            )
    renumber = np.full(len(all_points), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    points = np.ascontiguousarray(all_points[used, :dim])
    cells = renumber[cells]
    corners = points[cells]  # (E, d + 1, d)
    edges = corners[:, 1:] - corners[:, :1]
    measure = np.abs(np.linalg.det(edges)) / (2.0 if dim == 2 else 6.0)
    longest = np.linalg.norm(edges, axis=2).max(axis=1)
    flat = np.flatnonzero(~(measure > 1e-12 * longest**dim))
    if len(flat):
        raise ValueError(
            f"{source}: {volume_type} cell {int(flat[0])} has zero {'area' if dim == 2 else 'volume'} "
            f"({len(flat)} degenerate cells): remove them from the mesh"
        )
    volumes = np.zeros(len(points))
    np.add.at(volumes, cells.ravel(), np.repeat(measure / (dim + 1), dim + 1))
    pairs = [(a, b) for a in range(dim + 1) for b in range(a + 1, dim + 1)]
    spacing = float(np.mean([np.linalg.norm(corners[:, a] - corners[:, b], axis=1).mean() for a, b in pairs]))
    facets, tags, names = _facets(mesh, facet_type, cells, renumber, dim, source)
    normals = _outward(points, facets, cells, dim)
    part_names = tuple(names[t] for t in np.unique(tags))
    index, part, normal = [], [], []
    for k, name in enumerate(part_names):
        mine = np.flatnonzero(np.array([names[t] for t in tags]) == name)
        nodes = facets[mine].ravel()
        sums = np.zeros((len(points), dim))
        np.add.at(sums, nodes, np.repeat(normals[mine], dim, axis=0))
        on = np.unique(nodes)
        n = sums[on] / np.linalg.norm(sums[on], axis=1)[:, None]
        index.append(on)
        part.append(np.full(len(on), k, dtype=np.int64))
        normal.append(n)
    boundary = BoundaryNodes(np.concatenate(index), np.concatenate(part), np.vstack(normal), part_names)
    lo, hi = points.min(axis=0), points.max(axis=0)
    cloud = PointCloud(dim, part_names, lo, hi, float(measure.sum()), source)
    n_boundary = len(np.unique(boundary.index))
    report = {"generator": "file", "path": source, "boundary": n_boundary, "interior": len(points) - n_boundary}
    return cloud, ParticleSet(points, volumes, spacing, boundary=boundary, report=report)


def _checked_cells(cells, n_nodes: int, kind: str, source: str) -> np.ndarray:
    """`cells` as an int64 array, every index a node of the file (no negative index counting
    from the end)."""
    cells = np.asarray(cells)
    if not np.issubdtype(cells.dtype, np.integer):
        raise ValueError(f"{source}: the {kind} cells' node indices must be integers, got dtype {cells.dtype}")
    cells = cells.astype(np.int64)
    out = np.flatnonzero(np.any((cells < 0) | (cells >= n_nodes), axis=1))
    if len(out):
        k = int(out[0])
        raise ValueError(f"{source}: {kind} cell {k} has node indices {cells[k].tolist()} outside 0 .. {n_nodes - 1}")
    return cells


def _facets(mesh, facet_type, cells, renumber, dim, mesh_source):
    """The boundary facets (F, d) in the particles' numbering, their tags and the tags' names."""
    dict_ = mesh.cells_dict
    physical = mesh.cell_data_dict.get("gmsh:physical", {})
    if facet_type in dict_ and (dim == 2 or "tetra" in dict_):
        facets = renumber[_checked_cells(dict_[facet_type], len(renumber), facet_type, mesh_source)]
        if np.any(facets < 0):
            raise ValueError("a boundary facet uses a node no element has")
        tags = np.asarray(physical.get(facet_type, np.zeros(len(facets), dtype=int)))
        names = {int(t): f"tag{int(t)}" for t in np.unique(tags)}
        for name, (tag, fdim) in getattr(mesh, "field_data", {}).items():
            if int(fdim) == dim - 1 and int(tag) in names:
                names[int(tag)] = name
        if len(names) == 1 and not physical:
            names = {int(tags[0]): "boundary"}
        return facets, tags.astype(int), names
    # no facet cells: the facets only one element has
    faces, _ = _cell_facets(cells, dim)
    unique, counts = np.unique(faces, axis=0, return_counts=True)
    facets = unique[counts == 1]
    return facets, np.zeros(len(facets), dtype=int), {0: "boundary"}


def _cell_facets(cells: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Every element's facets (nodes sorted) and the element each belongs to."""
    local = [[b for b in range(dim + 1) if b != a] for a in range(dim + 1)]
    faces = np.sort(np.vstack([cells[:, f] for f in local]), axis=1)
    return faces, np.tile(np.arange(len(cells)), dim + 1)


def _outward(points, facets, cells, dim):
    """Unit normals of the facets, each pointing away from the element it bounds."""
    p = points[facets]
    if dim == 2:
        e = p[:, 1] - p[:, 0]
        n = np.stack([e[:, 1], -e[:, 0]], axis=1)
    else:
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    # the element holding each facet: the one with the same nodes among all elements' facets
    faces, element = _cell_facets(cells, dim)
    _, inverse = np.unique(np.vstack([faces, np.sort(facets, axis=1)]), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    holder = np.full(inverse.max() + 1, -1, dtype=np.int64)
    holder[inverse[: len(faces)]] = element
    owner = holder[inverse[len(faces) :]]
    if np.any(owner < 0):
        raise ValueError("a boundary facet belongs to no element: the mesh's facets and elements disagree")
    away = p.mean(axis=1) - points[cells[owner]].mean(axis=1)
    return np.where((np.sum(n * away, axis=1) < 0)[:, None], -n, n)
