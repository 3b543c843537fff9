"""The distributed system and its solve: a PETSc MPIAIJ matrix built from each rank's rows
(exact preallocation: PETSc takes the rows' CSR arrays), and PETSc's KSP.

The Krylov solves match the serial iterative path: preconditioned on the right by algebraic
multigrid (hypre's BoomerAMG), stopped when the true residual ``||b - A u||_2 <= rtol ||b||_2``. The
method's ``solver`` picks the settings (:data:`SETTINGS`): ``"auto"`` runs GMRES for at most
:func:`sphkit.linalg.auto_maxiter` iterations and, when it does not converge, factorises with
SuperLU_DIST if the system has at most :data:`AUTO_DIRECT_MAX` unknowns (a
:class:`sphkit.ConvergenceError` otherwise). ``options`` and then the command line
(``-ksp_type cg``, ``-pc_type hypre``, ...) override the settings; see docs/distributed.md.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError, SingularSystemError
from ..linalg import auto_maxiter

#: PETSc settings (option names without the dash) per method solver on the distributed path.
#: The Krylov methods take hypre's BoomerAMG with HMIS coarsening and extended+i
#: interpolation, kept sparse: strong connections from 0.5, aggressive coarsening on the finest
#: level, at most 4 interpolation weights a row, smoothed by hypre's symmetric sweeps. On 2D
#: Poisson at 1000^2, degree 3, end to end, that takes 17 iterations on 2 ranks where HMIS and
#: ext+i alone take 8, and 0.80x their time (setup 0.7-0.9 s against 1.8-2.1 s); GAMG took 22
#: and longer still, its setup alone 2.3-3.0 s. One l1 Gauss-Seidel sweep each way took 0.78x
#: the time on that lattice but 334 iterations where the symmetric sweeps take 104 on a disc's
#: generated particles at 171,000 (docs/distributed.md)
KRYLOV = {
    "pc_type": "hypre",
    "pc_hypre_type": "boomeramg",
    "pc_hypre_boomeramg_coarsen_type": "HMIS",
    "pc_hypre_boomeramg_interp_type": "ext+i",
    "pc_hypre_boomeramg_strong_threshold": "0.5",
    "pc_hypre_boomeramg_agg_nl": "1",
    "pc_hypre_boomeramg_P_max": "4",
    "ksp_gmres_restart": "40",
}
SETTINGS: dict[str, dict[str, str]] = {
    "gmres": {"ksp_type": "gmres", **KRYLOV},
    "bicgstab": {"ksp_type": "bcgs", **KRYLOV},
    "cg": {"ksp_type": "cg", **KRYLOV},
    # GMRES on the factors refines the solve to the same true-residual test
    "sparse_lu": {"ksp_type": "gmres", "pc_type": "lu", "pc_factor_mat_solver_type": "superlu_dist"},
}
#: over the Krylov settings when the multigrid is built from the low-order surrogate
#: (:mod:`sphkit.pipeline.surrogate`) rather than the system: V-cycles per application
SURROGATE = {"pc_hypre_boomeramg_max_iter": "2"}
#: solvers the distributed path takes (``"auto"``: GMRES, then SuperLU_DIST when small enough)
DISTRIBUTED_SOLVERS: tuple[str, ...] = ("auto", *SETTINGS)
#: the largest system ``auto`` factorises when GMRES does not converge
AUTO_DIRECT_MAX = 50_000
#: the most iterations an explicitly asked-for Krylov method takes
MAXITER = 1000


@dataclass(frozen=True)
class DistributedSolution:
    """A rank's part of the solution (its owned rows) and what the solve reports: the same on
    every rank but ``u``. ``fallback`` says why ``auto`` factorised (``""`` otherwise)."""

    u: np.ndarray
    iterations: int
    relative_residual: float
    backward_error: float
    solver: str
    preconditioner: str
    fallback: str = ""
    times: dict[str, float] = field(default_factory=dict)


def equilibrated(A: sp.csr_array, b: np.ndarray) -> tuple[sp.csr_array, np.ndarray]:
    """The rows of ``A u = b`` scaled in place so each row's largest entry is 1, as the serial
    solve stage does (an empty or zero row is a :class:`sphkit.SingularSystemError` naming it)."""
    scale = row_scales(A)
    return scaled_rows(A, scale), b * scale


def row_scales(A: sp.csr_array) -> np.ndarray:
    """One over the largest magnitude in each row of `A`; an empty or zero row is a
    :class:`sphkit.SingularSystemError` naming it."""
    counts = np.diff(A.indptr)
    if counts.size and counts.min() == 0:
        raise SingularSystemError(f"row {int(np.argmin(counts))} of this rank's rows is empty: the system is singular")
    largest = np.maximum.reduceat(np.abs(A.data), A.indptr[:-1]) if counts.size else np.zeros(0)
    zero = np.flatnonzero(largest == 0)
    if zero.size:
        raise SingularSystemError(f"row {int(zero[0])} of this rank's rows is zero: the system is singular")
    return 1.0 / largest


def scaled_rows(A: sp.csr_array, scale: np.ndarray) -> sp.csr_array:
    """`A` with row i scaled by ``scale[i]``, in place."""
    A.data *= np.repeat(scale, np.diff(A.indptr))
    return A


def global_rows(A: sp.csr_array, columns: np.ndarray, n_total: int) -> sp.csr_array:
    """This rank's rows with their columns renumbered to the global numbers ``columns[j]`` of
    local column j, sorted within each row (as PETSc's CSR preallocation wants them)."""
    G = sp.csr_array((A.data, columns[A.indices], A.indptr), shape=(A.shape[0], n_total))
    G.sort_indices()
    return G


def check_solver(solver: str) -> str:
    """`solver` if the distributed path takes it, else ValueError naming those it takes."""
    if solver not in DISTRIBUTED_SOLVERS:
        raise ValueError(
            f"method.solver: {solver!r} is serial only; the distributed path takes {', '.join(DISTRIBUTED_SOLVERS)}"
        )
    return solver


def matrix(comm, PETSc, G: sp.csr_array):
    """The PETSc MPIAIJ matrix whose consecutive rows this rank holds in `G` (global columns),
    preallocated exactly from them; PETSc copies the values, so `G` may go once it is made."""
    n_own, n_total = G.shape
    index = PETSc.IntType
    if n_total >= np.iinfo(index).max:
        raise ValueError(f"{n_total} unknowns exceed this PETSc build's index type ({np.dtype(index).name})")
    A = PETSc.Mat().createAIJ(
        size=((n_own, n_total), (n_own, n_total)),
        csr=(G.indptr.astype(index), G.indices.astype(index), G.data),
        comm=comm,
    )
    A.assemble()
    return A


def solve(
    comm,
    PETSc,
    A,
    b: np.ndarray,
    solver: str,
    rtol: float,
    options: dict[str, str],
    times: dict[str, float],
    surrogate=None,
):
    """Solve the distributed system `A` (a PETSc matrix from :func:`matrix`, which this
    destroys, as it does `surrogate`; `b` this rank's rows of the right-hand side) by `solver`
    (one of :data:`DISTRIBUTED_SOLVERS`), with `options` (PETSc option names without the dash)
    over its :data:`SETTINGS`, adding the setup and solve seconds to `times`;
    :class:`sphkit.ConvergenceError` on every rank when it does not converge. A `surrogate`
    matrix is the one the Krylov methods' multigrid is built from (:data:`SURROGATE`)."""
    reused = Solver(comm, PETSc, A, solver, rtol, options, times, surrogate)
    try:
        u, outcome = reused.solve(b)
    finally:
        reused.destroy()
        A.destroy()
        if surrogate is not None:
            surrogate.destroy()
    return DistributedSolution(
        u,
        outcome.iterations,
        outcome.relative,
        outcome.backward,
        outcome.solver,
        outcome.preconditioner,
        reused.fallback,
        times,
    )


@dataclass(frozen=True)
class Outcome:
    """What one KSP solve reports: PETSc's converged reason (negative: it did not converge),
    the iterations, the true relative residual and the backward error, the KSP and PC types."""

    reason: int
    iterations: int
    relative: float
    backward: float
    solver: str
    preconditioner: str


class Solver:
    """The solves of one distributed matrix `A` (from :func:`matrix`; the caller destroys it)
    by `solver`, for any number of right-hand sides: the KSP and its preconditioner are set up
    at the first solve and reused. ``auto`` runs GMRES and, the first time it does not
    converge, factorises with SuperLU_DIST for this and every later solve when the system has
    at most :data:`AUTO_DIRECT_MAX` unknowns (``fallback`` then says why). Setup and solve
    seconds add to `times`; a solve that does not converge is a
    :class:`sphkit.ConvergenceError` on every rank."""

    def __init__(
        self,
        comm,
        PETSc,
        A,
        solver: str,
        rtol: float,
        options: dict[str, str],
        times: dict[str, float],
        surrogate=None,
    ):
        self.comm, self.PETSc, self.A, self.solver, self.surrogate = comm, PETSc, A, solver, surrogate
        self.rtol, self.options, self.times = rtol, options, times
        self.n_total = A.getSize()[0]
        self.x, self.rhs = A.createVecs()
        self.ksp: Any = None  # made at the first solve
        self.fallback = ""
        self.settings = SETTINGS["gmres" if solver == "auto" else solver]
        self.cap = auto_maxiter(self.n_total) if solver == "auto" else MAXITER

    def solve(self, b: np.ndarray) -> tuple[np.ndarray, Outcome]:
        """This rank's rows of the solution of ``A u = b`` (`b` this rank's rows), from zero,
        and what the solve reports."""
        self.rhs.setArray(b)
        outcome = self._attempt()
        if outcome.reason < 0 and self.solver == "auto" and not self.fallback and self.n_total <= AUTO_DIRECT_MAX:
            self.fallback = (
                f"gmres did not converge in {outcome.iterations} iterations (relative residual "
                f"{outcome.relative:.1e}); factorised with superlu_dist instead ({self.n_total} unknowns)"
            )
            self.ksp.destroy()
            self.ksp, self.settings, self.cap = None, SETTINGS["sparse_lu"], MAXITER
            outcome = self._attempt()
        if outcome.reason < 0:  # the same reason on every rank: each raises
            raise ConvergenceError(
                f"PETSc {outcome.solver} with {outcome.preconditioner} did not converge (reason {outcome.reason}) in "
                f"{outcome.iterations} iterations: relative residual {outcome.relative:.2e}, asked for "
                f"{self.rtol:.0e}"
                + (f" (above the {AUTO_DIRECT_MAX} unknowns auto factorises)" if self.solver == "auto" else "")
                + "; try method.solver='sparse_lu', options such as {'pc_type': 'hypre'}, or a lower degree",
                outcome.iterations,
                outcome.relative,
            )
        return self.x.getArray().copy(), outcome

    def _attempt(self) -> Outcome:
        t0 = time.perf_counter()
        if self.ksp is None:
            # the multigrid from the surrogate; a factorisation of the system itself
            direct = self.settings is SETTINGS["sparse_lu"]
            P = None if direct else self.surrogate
            settings = self.settings if P is None else {**self.settings, **SURROGATE}
            self.ksp = configured_ksp(self.comm, self.PETSc, self.A, settings, self.rtol, self.cap, self.options, P)
        t1 = time.perf_counter()
        self.x.set(0.0)
        outcome = solved(self.PETSc, self.ksp, self.A, self.x, self.rhs)
        t2 = time.perf_counter()
        self.times["setup"] = self.times.get("setup", 0.0) + (t1 - t0)
        self.times["solve"] = self.times.get("solve", 0.0) + (t2 - t1)
        return outcome

    def destroy(self) -> None:
        """Free the KSP and the vectors (not `A`)."""
        for obj in (self.ksp, self.x, self.rhs):
            if obj is not None:
                obj.destroy()


def configured_ksp(
    comm, PETSc, A, settings: dict[str, str], rtol: float, maxiter: int, options: dict[str, str], P=None
):
    """A KSP for `A`, its preconditioner built from `P` (None: `A`) and set up with `settings`,
    then `options`, then the command line; it solves any number of right-hand sides with
    :func:`solved`."""
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOperators(A, A if P is None else P)
    ksp.setTolerances(rtol=rtol, atol=0.0, max_it=maxiter)
    # the serial path's stopping test: the true residual, preconditioned on the right
    ksp.setPCSide(PETSc.PC.Side.RIGHT)
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    # settings and `options` enter PETSc's global database for this solve only; a name the
    # command line sets is left to it
    database = PETSc.Options()
    given = {**settings, **options}
    added = [key for key in given if not database.hasName(key)]
    for key in added:
        database[key] = given[key]
    try:
        ksp.setFromOptions()
        ksp.setUp()  # the multigrid's levels read their options here
    finally:
        for key in added:
            database.delValue(key)
    return ksp


def solved(PETSc, ksp, A, x, rhs) -> Outcome:
    """Solve ``A x = rhs`` from `x` with `ksp` (made by :func:`configured_ksp` for `A`), and
    measure the true residual."""
    ksp.solve(rhs, x)
    residual = rhs.duplicate()
    A.mult(x, residual)
    residual.aypx(-1.0, rhs)  # b - A x
    b_norm = rhs.norm()
    relative = residual.norm() / b_norm if b_norm > 0 else 0.0
    inf = PETSc.NormType.INFINITY
    denominator = A.norm(inf) * x.norm(inf) + rhs.norm(inf)
    backward = residual.norm(inf) / denominator if denominator > 0 else 0.0
    residual.destroy()
    return Outcome(
        ksp.getConvergedReason(),
        ksp.getIterationNumber(),
        relative,
        backward,
        ksp.getType(),
        ksp.getPC().getType(),
    )
