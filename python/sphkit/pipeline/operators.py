"""The operators stage: the equation at the rows that carry it, the Neumann rows' normal
derivatives and the residual damping, each assembled on its pattern from the neighbours stage."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .. import boundary as bc
from ..damping import damping_strength, residual_damping
from ..errors import InsufficientNeighboursError
from ..operators import Assembly, diagonal_shares, equation_operator, replaced_rows
from .method import default_hdx
from .neighbours import Neighbourhoods
from .particles import Placed
from .plan import WEAK_ROW_SHARE, NeighbourRequest, Plan
from .run import Record


@dataclass(frozen=True)
class Operators:
    """The operators stage's product: the equation operator at the rows that carry it
    (``equations``; all rows with ghosts) and the Neumann rows' normal derivatives (None
    without them)."""

    equations: np.ndarray
    equation: sp.csr_array
    neumann: sp.csr_array | None
    #: the Neumann rows closed by their condition (None for the one-sided derivative alone)
    closed: bc.ClosedRows | None = None

    def neumann_values(self, rows: bc.BoundaryRows, rhs: np.ndarray) -> np.ndarray:
        """The system's values at the Neumann rows: the condition's, or for closed rows the
        equation's right-hand side `rhs` (one per particle) closed by it."""
        if self.closed is None:
            return rows.neumann_values
        return self.closed.values(rhs[rows.neumann], rows.neumann_values)


def assemble_operators(p: Plan, placed: Placed, nb: Neighbourhoods) -> tuple[Operators, list[Record]]:
    """The operators stage: a lap u + b . grad u + c u at the equation rows, assembling only the
    non-zero terms (and the residual damping where the plan damps), and the one-sided normal
    derivative at the Neumann rows."""
    ps, m = placed.particles, p.method
    n = len(ps.points)
    equations = placed.equations
    subset = None if len(equations) == n else equations
    try:
        L, details = equation_operator(nb.equations, p.problem.coefficients, m.form, m.degree, 0.1, rows=subset)
    except InsufficientNeighboursError as exc:
        raise InsufficientNeighboursError(f"{exc}; {_wider(p)}", exc.particle) from None
    request = p.request("equations")
    if request is not None and request.widenings and not request.needed:
        L, widened = _widened_weak_rows(p, placed, L, equations, request)
        details["widened"] = widened
    if nb.damping is not None:
        spacing = p.spacing if ps.spacings is None else ps.spacings
        gamma = damping_strength(p.kernel, m.degree, p.hdx)
        # L + a S at the equation rows, in one pass (S acts on the particles alone, not ghosts)
        L = residual_damping(
            ps.points,
            ps.volumes,
            p.kernel,
            p.hdx,
            m.degree,
            spacing,
            gamma=gamma,
            neighbourhoods=nb.damping,
            rows=equations,
            added_to=L,
            scale=p.problem.coefficients.a,
        )
        details["damping"] = {"kind": "residual", "gamma": gamma}
    form = (
        f"corrected (degree {m.degree}) for {' + '.join(details['terms'])}"
        if m.form == "corrected"
        else _pairwise_text(details)
    )
    damped = f", residual damping (gamma {details['damping']['gamma']:.3g})" if "damping" in details else ""
    if details.get("widened"):
        damped += f"; {details['widened']} weak rows refitted wider"
    records = [
        Record(
            "operators",
            {**details, "rows": len(equations)},
            f"operator: {form}{damped}; kernel orders {details['kernel_orders']}",
        )
    ]
    N, closed = None, None
    rows = placed.rows
    if nb.neumann is not None and rows is not None and p.neumann_degree is not None:
        k = len(rows.neumann)
        try:
            if p.neumann_closed:
                spacing = p.spacing if ps.spacings is None else ps.spacings[rows.neumann]
                closed = bc.closed_neumann_rows(
                    nb.neumann,
                    ps.volumes,
                    rows.neumann,
                    rows.normals,
                    np.broadcast_to(spacing, (k,)),
                    p.problem.coefficients,
                    p.neumann_degree,
                )
                N = closed.rows
            else:
                N = bc.normal_derivative(nb.neumann, np.arange(k), rows.normals, p.neumann_degree)
        except InsufficientNeighboursError as exc:  # name the particle, not the row among the Neumann rows
            particle = int(rows.neumann[exc.particle]) if exc.particle is not None else None
            raise InsufficientNeighboursError(
                f"Neumann row at particle {particle} ({ps.points[particle].tolist()}): {exc}; the rows use hdx = "
                f"{p.neumann_hdx:.3g}: raise hdx or lower the degree",
                particle,
            ) from None
        records.append(
            Record(
                "operators",
                {
                    "form": "normal derivative",
                    "degree": p.neumann_degree,
                    "hdx": p.neumann_hdx,
                    "rows": k,
                    "closed": p.neumann_closed,
                    "kernel_orders": [0],
                },
                f"operator: {'the equation closed by the ' if p.neumann_closed else ''}normal derivative "
                f"(reproducing degree {p.neumann_degree}, hdx = {p.neumann_hdx:.3g}) at {k} rows",
            )
        )
    return Operators(equations, L, N, closed), records


def _widened_weak_rows(
    p: Plan, placed: Placed, L: sp.csr_array, equations: np.ndarray, request: NeighbourRequest
) -> tuple[sp.csr_array, int]:
    """`L` with its weak rows refitted at a wider h, and how many rows were. A narrow fit on
    irregular particles (the advancing front's, given ones) leaves a few rows whose diagonal
    holds almost nothing of the row (5e-4 of its l1 norm, against 0.5 for a lattice row),
    which no multigrid smoother handles: GMRES took 18 to 84 iterations from 27k to 171k
    particles on a disc, against 14 to 16 once its 26 to 96 weak rows were refitted. A row is
    weak below WEAK_ROW_SHARE of an interior lattice row's share (a threshold of the plan, the
    same on every rank of a distributed run); each pass refits the weak rows at ``request.widen``
    times the h of the last, at most ``request.widenings`` passes."""
    ps, m = placed.particles, p.method
    shares = diagonal_shares(L, equations)
    threshold = WEAK_ROW_SHARE * _lattice_share(p)
    spacing = p.spacing if ps.spacings is None else ps.spacings[equations]
    h = np.broadcast_to(p.hdx * spacing, equations.shape)
    weak = np.flatnonzero(shares < threshold)
    refitted = np.zeros(len(equations), dtype=bool)
    for k in range(1, request.widenings + 1):
        if len(weak) == 0:
            break
        refitted[weak] = True
        wider = Assembly(
            ps.points[equations[weak]], None, p.kernel, h[weak] * request.widen**k, sources=ps.points,
            source_volumes=ps.volumes,
        )  # fmt: skip
        R, _ = equation_operator(wider, p.problem.coefficients, m.form, m.degree, 0.1)
        L = replaced_rows(L, weak, R)
        weak = weak[diagonal_shares(R, equations[weak]) < threshold]
    return L, int(refitted.sum())


def _lattice_share(p: Plan) -> float:
    """The share of its l1 norm the diagonal holds in the plan's equation row at an interior
    particle of the lattice of spacing ``p.spacing``."""
    dim, reach = p.problem.dim, p.reach / p.spacing
    side = np.arange(-math.ceil(reach), math.ceil(reach) + 1, dtype=float)
    points = np.stack(np.meshgrid(*[side] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    points = points[np.linalg.norm(points, axis=1) <= reach + 0.5]
    centre = int(np.flatnonzero(np.all(points == 0, axis=1))[0])
    points = points * p.spacing
    row = Assembly(
        points[[centre]], None, p.kernel, p.h, sources=points, source_volumes=np.full(len(points), p.spacing**dim)
    )
    R, _ = equation_operator(row, p.problem.coefficients, p.method.form, p.method.degree, 0.1)
    return float(diagonal_shares(R, np.array([centre]))[0])


def _wider(p: Plan) -> str:
    """What h to try when the method's leaves a particle too few neighbours."""
    degree = p.method.degree if p.method.form == "corrected" else 3
    default = default_hdx(degree, p.kernel.support)
    better = default if default > p.hdx * 1.05 else 1.5 * p.hdx
    return f"the method has hdx = {p.hdx:g}: try hdx = {better:.3g}" + (
        f" (the default for degree {degree})" if better == default else ""
    )


def _pairwise_text(details: dict) -> str:
    parts = [f"laplacian: {details['form']}"]
    if "grad" in details["terms"]:
        parts.append("gradient: plain")
    if "identity" in details["terms"]:
        parts.append("identity")
    return " + ".join(parts)
