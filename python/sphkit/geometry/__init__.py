"""Domains beyond boxes, and particles on them.

Domains (2D and 3D) with named boundary parts and outward unit normals: :class:`Box` (the sides
``left``, ``right``, ...), :class:`Disc` and :class:`Ball` (``outer``), :class:`Annulus` and
:class:`Shell` (``outer``, ``inner``), :class:`Polygon` with holes (``edge0``, ``edge1``, ...
and ``hole0``, ...), :class:`Implicit` (a signed-distance function; ``boundary``), and their
union ``a | b``, intersection ``a & b`` and difference ``a - b`` (parts keep their operands'
names; :meth:`Domain.rename` renames). :func:`generate_particles` puts particles on any of them
and :func:`quality` measures how well they fill it; :func:`read_particles` takes them from a
mesh file instead (meshio)::

    plate = geometry.Box([0, 0], [1, 1]) - geometry.Disc([0.5, 0.5], 0.2).rename(outer="hole")
    ps = geometry.generate_particles(plate, 0.02)
"""

from .domain import BoundarySample, Difference, Domain, Intersection, Union
from .files import PointCloud, read_particles
from .generate import LAYOUTS, Quality, Refinement, generate_particles, quality, spacing_field, spacing_range
from .shapes import Annulus, Ball, Box, Disc, Implicit, Polygon, Shell

__all__ = [
    "LAYOUTS",
    "Annulus",
    "Ball",
    "BoundarySample",
    "Box",
    "Difference",
    "Disc",
    "Domain",
    "Implicit",
    "Intersection",
    "PointCloud",
    "Polygon",
    "Quality",
    "Refinement",
    "Shell",
    "Union",
    "generate_particles",
    "quality",
    "read_particles",
    "spacing_field",
    "spacing_range",
]
