"""The solve stage: the rows equilibrated and the linear solve, with the sparse LU's column
ordering taken from the particles."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import SingularSystemError
from ..linalg import CONDITION_WARNING, KRYLOV_SOLVERS, Solution
from ..linalg import solve as linear_solve
from ..operators import Assembly
from ..ordering import nested_dissection
from .particles import Placed
from .plan import Plan
from .run import Record
from .surrogate import SURROGATE_CYCLES, SURROGATE_SWEEPS, build_surrogate, surrogate_reason

SINGULAR_ADVICE = (
    "check that hdx >= 1, that no two particles coincide, that a Neumann-only problem has a Dirichlet side, and "
    "that c is not an eigenvalue (resonance)"
)


def column_ordering(points: np.ndarray, radius: float, spacing: float) -> tuple[object, str]:
    """The sparse LU's column ordering from the particles (a function computing it when the
    sparse LU runs, for :func:`sphkit.solve`), and how to describe it.

    Row and column i of the system belong to particle i, coupled to particles within `radius`.
    1D: sorted particles make a band matrix (the band LU's, or the natural order's), else the
    sorting permutation. 2D/3D: nested dissection with separators `radius` either side of each
    cut (the reach of A^T A, which bounds the fill under partial pivoting); measured against
    COLAMD in docs/solve.md."""
    if points.shape[1] == 1:
        x = points[:, 0]
        if (x[1:] >= x[:-1]).all():
            return "natural", "natural ordering (sorted particles)"
        return (lambda: np.argsort(x, kind="stable")), "ordering by position"
    text = f"nested dissection ordering (separators {radius / spacing:.3g} dx either side of each cut)"
    return (lambda: nested_dissection(points, radius)), text


def solve_system(
    p: Plan, placed: Placed, system: tuple[sp.csr_array, np.ndarray], surrogate_search: Assembly | None = None
) -> tuple[tuple[Solution, list[str]], list[Record]]:
    """The solve stage: the rows equilibrated (each row's largest entry 1: boundary rows ~1 and
    equation rows ~a/dx^2 otherwise make the condition grow with 1/dx^2, e.g. 1e22 on a 1e-8
    domain) and the linear solve, by the solver ``auto`` chooses unless the method names one;
    singular systems raise :class:`sphkit.SingularSystemError` and unconverged iterative solves
    :class:`sphkit.ConvergenceError`, saying what to change; ill-conditioned ones add a warning.
    `surrogate_search` is the neighbours stage's search for the low-order surrogate (None when
    the plan makes none)."""
    A, b = system
    m, ps = p.method, placed.particles
    ordering, ordering_text = column_ordering(ps.points, p.reach, ps.spacing)
    # a wide or high-order system's own multigrid may not converge: build it from the surrogate
    A = A if isinstance(A, sp.csr_array) else sp.csr_array(A)  # scipy's checks cost a small solve 5%
    reason = surrogate_reason(p, surrogate_search, A)
    surrogate = None if reason or surrogate_search is None else build_surrogate(p, placed, surrogate_search, A)
    if not reason and surrogate is None:
        reason = "the particles leave a surrogate row too few neighbours"
    # its hierarchy wants several V-cycles per iteration (docs/solve.md, "Low-order surrogate")
    smoother, sweeps, cycles = "auto", 1, 1
    if surrogate is not None:
        smoother, sweeps, cycles = "gauss_seidel", SURROGATE_SWEEPS, SURROGATE_CYCLES
    try:
        sol = linear_solve(
            A, b, solver=m.solver, ordering=ordering, equilibrate=True, preconditioner=m.preconditioner, rtol=m.rtol,
            preconditioner_matrix=None if surrogate is None else surrogate.matrix, smoother=smoother, sweeps=sweeps,
            cycles=cycles,
        )  # fmt: skip
    except SingularSystemError as exc:
        raise SingularSystemError(f"{exc}; {SINGULAR_ADVICE}") from None
    details: dict[str, object] = {
        "solver": sol.solver,
        "chosen_by": "auto" if m.solver == "auto" else "method.solver",
        "equilibrated": True,
        "backward_error": sol.backward_error,
        "times": sol.times,
    }
    warnings = [sol.fallback] if sol.fallback_kind == "failed" else []
    if sol.solver in KRYLOV_SOLVERS:
        details.update(
            preconditioner=sol.preconditioner,
            levels=sol.levels,
            smoother=sol.smoother,
            escalated_after=sol.escalated_after,
            iterations=sol.iterations,
            rtol=m.rtol,
            relative_residual=sol.relative_residual,
        )
        if surrogate is not None:
            details["surrogate"] = {
                "degree": surrogate.degree,
                "hdx": surrogate.hdx,
                "cycles": SURROGATE_CYCLES,
                "sweeps": SURROGATE_SWEEPS,
            }
        else:
            details["surrogate"] = None
            details["surrogate_not_used"] = reason
        smoothing = ""
        if sol.levels:
            smoothing = f" ({sol.levels} levels, {sol.smoother.replace('_', '-')} smoothing"
            if sol.escalated_after is not None:
                smoothing += f" from iteration {sol.escalated_after}, Gauss-Seidel before"
            smoothing += ")"
        if surrogate is not None:
            smoothing += f" built from the {surrogate.describe()}, {SURROGATE_CYCLES} V-cycles per iteration"
        text = (
            f"iterative: {sol.solver}, preconditioner {sol.preconditioner}{smoothing}"
            + f", {sol.iterations} iterations to relative residual {sol.relative_residual:.1e}"
        )
        return (sol, warnings), [Record("solve", details, text)]
    if sol.fallback:
        details.update(fallback=sol.fallback, fallback_kind=sol.fallback_kind)
        if surrogate is not None:
            details["surrogate"] = {"degree": surrogate.degree, "hdx": surrogate.hdx, "tried": True}
    details.update(ordering=sol.ordering, condition=sol.condition)
    if sol.condition > CONDITION_WARNING:
        warnings.append(
            f"ill-conditioned system (1-norm condition estimate {sol.condition:.2e} > {CONDITION_WARNING:.0e}): results may "
            "carry rounding error of about condition x 1e-16; use fewer particles, hdx of 1.2-2, the corrected form, or a "
            "domain scaled to order 1"
        )
    text = f"factorisation: {sol.solver}" + (f", {ordering_text}" if sol.ordering else "")
    return (sol, warnings), [Record("solve", details, text)]
