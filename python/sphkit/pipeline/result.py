"""What a boundary value solve returns: :class:`BvpResult`."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import output
from ..errors import SphkitWarning
from ..particles import ParticleSet
from .run import Record


@dataclass
class BvpResult:
    """The solution ``u`` at ``points`` (and ``exact`` there when known), ``errors`` (absolute
    ``max`` and volume-weighted ``l2``, with ``exact`` only), ``times`` per stage (seconds),
    the solve's ``backward_error`` and ``condition`` estimate (NaN after an iterative solve,
    which does not estimate it), the linear ``solver`` used and its ``iterations`` (0 for a
    factorisation), ``warnings``, ``built`` and the ``particles`` (a
    :class:`~sphkit.particles.ParticleSet`, boundary parts and normals included).
    ``print(result)`` shows a short summary."""

    points: np.ndarray
    u: np.ndarray
    exact: np.ndarray | None
    errors: dict
    times: dict
    backward_error: float
    condition: float
    warnings: list
    built: list[Record]
    n_unknowns: int
    solver: str = ""
    iterations: int = 0
    #: the particles solved on (with their boundary parts and normals)
    particles: ParticleSet | None = None
    #: the estimate's reference solve: two degrees higher on the same particles, or with
    #: ``tolerance`` the coarser solve its Richardson estimate compares with (None without an
    #: estimate)
    reference: BvpResult | None = None
    #: with ``tolerance``: every configuration tried (n, degree, hdx, particles, estimate (inf
    #: for the first: nothing to compare with), the Richardson difference, spacing ratio and
    #: observed order, time, and the true error when ``exact`` is given); ``answer`` is True on
    #: the one returned
    attempts: list = field(default_factory=list)

    def save(self, path) -> Path:
        """Write the particles and the solution to `path` for ParaView (through meshio, the
        ``mesh`` extra): ``.vtu`` (the default when `path` has no suffix) or ``.xdmf`` (needs
        h5py). A point cloud with point data ``u``, ``exact`` and ``error`` (``u - exact``)
        when the exact solution is known, ``part`` (the boundary part, an index into
        ``particles.boundary.parts`` or a box's sides; -1 inside), ``normal`` (outward, zero
        inside) and ``volume``; 1D and 2D points are padded to three coordinates
        (:mod:`sphkit.output`). Returns the path written; ValueError naming `path` for another
        suffix, ImportError without meshio."""
        return output.write_particles(path, self.points, self.u, self.exact, self.particles)

    def __str__(self) -> str:
        return "\n".join(
            summary(
                f"boundary value solve: {self.n_unknowns:,} unknowns",
                self.built,
                self.errors,
                self.times,
                self.warnings,
            )
        )


def summary(title: str, built: list[Record], errors: dict, times: dict, warnings: list) -> list[str]:
    """The lines ``print`` shows for a run: what each stage built, the errors, the stage times
    and the warnings."""
    lines = [title]
    lines += [f"  {r.text}" for r in built]
    if errors:
        lines.append("  errors: " + ", ".join(f"{k} {_short(v)}" for k, v in errors.items()))
    if times:
        total = times.get("total")
        parts = ", ".join(f"{k} {v * 1e3:.3g}" for k, v in times.items() if k != "total")
        lines.append(f"  times (ms): {parts}" + (f"; total {total * 1e3:.3g}" if total is not None else ""))
    lines += [f"  warning: {w}" for w in warnings]
    return lines


def _short(value) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def issue_warnings(result):
    """Issue each of `result`'s ``warnings`` through :mod:`warnings` (as a
    :class:`sphkit.SphkitWarning`, from the caller of the public function); returns `result`."""
    for message in result.warnings:
        warnings.warn(message, SphkitWarning, stacklevel=3)
    return result
