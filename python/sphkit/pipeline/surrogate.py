"""The low-order surrogate: the equation operator at degree 3 and a narrow h on the same
particles, with the system's own boundary rows, from which the iterative solve builds its
multigrid hierarchy when the system itself is too wide or too high-order for one.

A corrected operator of degree 5 or 7 on a wide stencil is spectrally close to the degree-3 one
on smooth modes, and the narrow degree-3 operator is what smoothed aggregation handles best (10
iterations on the 2D lattice). GMRES solves the real system, preconditioned by
:data:`SURROGATE_CYCLES` V-cycles on the surrogate: one V-cycle is too rough an inverse of it
(the undamped degree-7 square stalls at 4e-8 after 300 iterations), eight reach rtol 1e-10 in
14-73 iterations where the system's own hierarchy does not converge (docs/solve.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from ..errors import InsufficientNeighboursError
from ..linalg import KRYLOV_SOLVERS, choose_solver
from ..operators import Assembly, equation_operator

if TYPE_CHECKING:  # the plan makes the surrogate's neighbour request: no import cycle
    from .method import Method
    from .particles import Placed
    from .plan import Plan

#: the surrogate's degree and h (in spacings): the narrowest stencil the multigrid suits best
SURROGATE_DEGREE = 3
SURROGATE_HDX = 1.3
#: a system gets the surrogate from this degree and this many entries per row (in the measured
#: grid it wins from about 110 entries per row at degree 5 and 7, ties at 70 and loses at degree 3)
SURROGATE_MIN_DEGREE = 5
SURROGATE_MIN_ENTRIES = 100
#: the multigrid's work per GMRES iteration on the surrogate: V-cycles, and Gauss-Seidel sweeps
#: before and after each coarse correction
SURROGATE_CYCLES = 8
SURROGATE_SWEEPS = 2


@dataclass(frozen=True)
class Surrogate:
    """The surrogate system matrix (rows not equilibrated, like the system's) and what it is."""

    matrix: sp.csr_array
    degree: int
    hdx: float

    def describe(self) -> str:
        """``"degree-3 surrogate at hdx 1.3"``."""
        return f"degree-{self.degree} surrogate at hdx {self.hdx:g}"


def planned_reason(m: Method, dim: int, neumann: bool) -> str:
    """Why a solve with method `m` in `dim` dimensions (with Neumann rows or not) cannot get a
    surrogate, known before anything is built (``""``: it may, and the plan asks for its
    neighbours). Measured in docs/solve.md: the surrogate helps degree 5 and 7 on wide
    stencils; Neumann rows make its multigrid diverge (the plate with a hole at degree 5);
    ghosts and 1D are not handled (1D goes to the band LU)."""
    if m.solver != "auto" or m.preconditioner != "amg":
        return "the method names its solver or preconditioner"
    if dim < 2:
        return "1D"
    if m.form != "corrected" or m.degree < SURROGATE_MIN_DEGREE:
        return f"degree below {SURROGATE_MIN_DEGREE}"
    if m.boundary == "ghost":
        return "ghost boundary"
    if neumann:
        return "Neumann rows"
    return ""


def surrogate_reason(p: Plan, found: Assembly | None, A: sp.csr_array) -> str:
    """Why the system gets no surrogate (``""``: it does): what the plan knew
    (:func:`planned_reason`; `found` is then the surrogate's neighbours, None otherwise), and
    what the system shows: too few entries per row, or a size and shape ``auto`` solves
    directly (small or banded)."""
    if found is None:
        return planned_reason(p.method, p.problem.dim, p.problem.has_neumann) or "not planned"
    if A.nnz < SURROGATE_MIN_ENTRIES * A.shape[0]:
        return f"fewer than {SURROGATE_MIN_ENTRIES} entries per row"
    if choose_solver(A) not in KRYLOV_SOLVERS:
        return "auto solves it directly"
    return ""


def build_surrogate(p: Plan, placed: Placed, assembly: Assembly, A: sp.csr_array) -> Surrogate | None:
    """The surrogate of the system ``A``: its equation rows replaced by the equation operator at
    :data:`SURROGATE_DEGREE` on `assembly` (the neighbours stage's search at
    :data:`SURROGATE_HDX`), its boundary rows kept as they are. None when the particles leave a
    surrogate row too few neighbours (generated particles at the narrow h)."""
    n = placed.row_count
    equations = placed.equations
    subset = None if len(equations) == len(placed.particles.points) else equations
    try:
        L, _ = equation_operator(assembly, p.problem.coefficients, "corrected", SURROGATE_DEGREE, 0.1, rows=subset)
    except InsufficientNeighboursError:
        return None
    is_equation = np.zeros(n, dtype=bool)
    is_equation[equations] = True
    boundary = np.flatnonzero(~is_equation)
    stacked = sp.vstack([sp.csr_array(L), sp.csr_array(A)[boundary]], format="csr")
    position = np.empty(n, dtype=np.int64)
    position[np.concatenate([equations, boundary])] = np.arange(n)
    S = sp.csr_array(stacked[position])
    S.sort_indices()
    return Surrogate(S, SURROGATE_DEGREE, SURROGATE_HDX)


def surrogate_assembly(p: Plan, placed: Placed) -> Assembly:
    """The inputs of the surrogate's assembly at :data:`SURROGATE_HDX`, its pattern not yet
    found (the neighbours stage finds it, for the plan's "surrogate" request)."""
    ps = placed.particles
    h = SURROGATE_HDX * p.spacing if ps.spacings is None else SURROGATE_HDX * ps.spacings
    return Assembly(ps.points, ps.volumes, p.kernel, h)
