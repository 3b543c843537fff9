"""The boundary stage: the system ``A u = b``, from boundary rows or folded ghosts."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .. import boundary as bc
from .operators import Operators
from .particles import Placed
from .plan import Plan
from .run import Record


def apply_boundary(p: Plan, placed: Placed, ops: Operators) -> tuple[tuple[sp.csr_array, np.ndarray], list[Record]]:
    """The boundary stage: the system A u = b, from boundary rows or folded ghosts."""
    ps = placed.particles
    n = len(ps.points)
    rhs = bc.evaluate(p.problem.rhs, ps.points, "rhs")
    if placed.ghosts is not None:
        A, shift = bc.fold_ghosts(ops.equation, placed.ghosts, n)
        details = {"treatment": "ghost", "ghosts": len(placed.ghosts)}
        return (A, rhs - shift), [Record("boundary", details, f"ghosts folded into the operator: {len(placed.ghosts)}")]
    rows = placed.rows
    assert rows is not None  # boundary rows whenever there are no ghosts (the particles stage)
    A, b = bc.system(n, ops.equations, ops.equation, rows, ops.neumann, rhs, ops.neumann_values(rows, rhs))
    records = []
    if len(rows.dirichlet):
        k = len(rows.dirichlet)
        records.append(Record("boundary", {"kind": "dirichlet", "rows": k}, f"boundary rows: {k} dirichlet"))
    if len(rows.neumann):
        k = len(rows.neumann)
        details = {"kind": "neumann", "rows": k, "degree": p.neumann_degree, "closed": p.neumann_closed}
        how = "the equation closed by the condition, " if p.neumann_closed else ""
        records.append(
            Record("boundary", details, f"boundary rows: {k} neumann ({how}reproducing degree {p.neumann_degree})")
        )
    return (A, b), records
