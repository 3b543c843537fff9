"""The problem a solve discretises: an equation, its domain, a condition on every part of the
boundary, and the exact solution when it is known."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import boundary as bc
from .. import geometry
from ..boundary import SIDES, Condition
from ..operators import Coefficients


@dataclass
class Problem:
    """A linear boundary value problem (or, with ``initial``, a time-dependent one).

    The equation is ``a u'' + b u' + c u = rhs`` in 1D and ``a lap u + b . grad u + c u = rhs``
    in 2D and 3D (``b`` one number per axis there), with the sign as written: Poisson's
    ``-lap u = f`` is ``a = -1, rhs = f`` or ``a = 1, rhs = -f``. For :func:`sphkit.evolve` the
    same operator drives ``u_t = a lap u + b . grad u + c u + rhs``.

    ``domain`` is one ``[lo, hi]`` per axis (a box, whose sides are
    :data:`sphkit.boundary.SIDES`) or a :mod:`sphkit.geometry` domain (whose ``parts`` name its
    boundary); ``boundary`` maps every side or part to a :class:`~sphkit.boundary.Condition`.
    ``rhs``, the conditions' values, ``exact`` and ``initial`` are numbers or functions of the
    points (``f(points)``, points of shape (N, dim); ``f(points, t)`` in time)."""

    dim: int
    domain: list | geometry.Domain
    rhs: bc.Field | float
    boundary: dict
    a: float = 1.0
    b: float | tuple = 0.0
    c: float = 0.0
    exact: bc.Field | None = None
    name: str = "problem"
    #: the initial condition u(x, 0) of a time-dependent problem (:func:`sphkit.evolve`)
    initial: bc.Field | float | None = None

    def __post_init__(self):
        if isinstance(self.dim, bool) or self.dim not in (1, 2, 3):
            raise ValueError(f"dim must be 1, 2 or 3, got {self.dim!r}")
        if isinstance(self.domain, geometry.Domain):
            if self.domain.dim != self.dim:
                raise ValueError(f"domain is {self.domain.dim}D but dim is {self.dim}")
            self.parts = self.domain.parts
            lo, hi = self.domain.bounds()
            self.bounds = [[float(a), float(b)] for a, b in zip(lo, hi, strict=True)]
            what = "part"
        else:
            if len(self.domain) != self.dim:
                raise ValueError(f"domain needs one [lo, hi] per axis ({self.dim}), got {len(self.domain)}")
            for lo, hi in self.domain:
                if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                    raise ValueError(f"domain axis [{lo}, {hi}] must be finite with hi > lo")
            self.parts = tuple(s for axis in SIDES[: self.dim] for s in axis)
            self.bounds = [[float(lo), float(hi)] for lo, hi in self.domain]
            what = "side"
        for side, cond in self.boundary.items():
            if side not in self.parts:
                where = "the domain" if what == "part" else f"{self.dim}D"
                raise ValueError(f"boundary {what} {side!r} does not exist in {where}; {what}s: {list(self.parts)}")
            if not isinstance(cond, Condition):
                raise TypeError(f"boundary[{side!r}] must be a Condition, got {type(cond).__name__}")
        missing = [s for s in self.parts if s not in self.boundary]
        if missing:
            raise ValueError(f"boundary conditions missing for {what}s {missing}")
        self.coefficients = Coefficients.of(self.a, self.b, self.c, self.dim)
        if self.coefficients.a == 0:
            raise ValueError("a must be non-zero: the equation must be second order")

    @property
    def geometry(self) -> geometry.Domain | None:
        """The geometry domain, or None for a box given as [lo, hi] per axis."""
        return self.domain if isinstance(self.domain, geometry.Domain) else None

    @property
    def has_neumann(self) -> bool:
        """Whether some part of the boundary has a Neumann condition."""
        return any(c.kind == "neumann" for c in self.boundary.values())
