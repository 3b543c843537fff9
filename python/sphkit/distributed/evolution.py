"""A time-dependent run over MPI ranks: the serial stages on each rank's share of the
particles, the semi-discrete operator S in a PETSc matrix, and the steps of the serial
integrators on each rank's owned values.

Stages, each timed as in the serial run: ``plan``, ``particles``, ``neighbours`` and
``operators`` as in :func:`sphkit.distributed.solve_bvp`; ``system``: the owned rows of S in a
PETSc MPIAIJ matrix (a product ``S u`` exchanges the halo's values); ``spectrum``: an estimate
of the largest eigenvalues by Arnoldi's iteration over the ranks (:func:`largest_eigenvalues`),
which bounds an explicit step; ``integrate``: the serial integrate stage, whose products, boundary
values and implicit systems are the distributed ones here (:class:`Ranks`). A failure on any
rank raises on every rank.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from .. import boundary as bc
from ..estimate import reference_method
from ..evolution import EvolveResult, check_estimate_run, checked_arguments, kept_steps, time_independent_exact
from ..output import SERIES_SUFFIXES, checked_path, step_paths, write_collection
from ..particles import ParticleSet
from ..pipeline.integrate import Stepping, integrate
from ..pipeline.method import Method
from ..pipeline.plan import Plan, plan
from ..pipeline.problem import Problem
from ..pipeline.result import issue_warnings
from ..pipeline.run import Record, Run
from ..pipeline.step import DEFAULT_CFL, choose_step
from ..pipeline.system import SemiDiscrete, semi_discrete
from ..spectra import Spectrum
from . import petsc_solve
from .bvp import checked_options, errors_over, operators_on, particles_stage, planned
from .comm import collectively, mpi, petsc, resolve
from .local import Share, placed_of
from .output import write_pieces

#: Arnoldi steps of the distributed spectrum estimate
ARNOLDI_STEPS = 60
#: the Ritz values the estimate keeps: those of at least this fraction of the largest magnitude
OUTER = 0.5


@dataclass
class DistributedEvolveResult(EvolveResult):
    """An :class:`~sphkit.evolution.EvolveResult` on one rank: ``points``, ``u``, ``history``,
    ``exact`` and ``particles`` are those of the particles this rank owns (``original`` gives
    their indices in the placed set), ``errors``, ``dt``, ``steps`` and ``spectrum`` are global,
    ``times`` this rank's. :meth:`gather` makes the whole result on one rank."""

    comm: Any = field(default=None, repr=False)
    #: the index of each owned particle in the set the serial particles stage places
    original: np.ndarray | None = None
    ranks: int = 1
    #: the particles of every rank
    n_particles: int = 0

    @property
    def owned(self) -> ParticleSet:
        """The particles this rank owns."""
        return self.particles

    def save(self, path) -> Path:
        """Write the solution at every output time to `path` for ParaView, collectively: a
        ``.pvd`` series (the suffix is added when missing) whose steps are ``.pvtu`` files
        beside it, each listing one ``.vtu`` piece per rank (as
        :meth:`sphkit.distributed.DistributedBvpResult.save` writes them), with point data
        ``u``, ``exact`` and ``error`` (when known) and ``volume``. Every rank calls it;
        returns the ``.pvd`` path. ValueError for another suffix (``.xdmf`` is serial only)."""
        target = Path(path) if Path(path).suffix else Path(path).with_suffix(".pvd")
        if target.suffix.lower() != ".pvd":
            checked_path(target, SERIES_SUFFIXES)  # the suffixes a series takes, named
            raise ValueError(f"path: a distributed series is written as .pvd, got {str(path)!r}")
        steps = step_paths(target, len(self.t), ".pvtu")
        volumes = self.owned.volumes
        for k, step in enumerate(steps):
            exact = None if self.exact_history is None else self.exact_history[k]
            write_pieces(step, self.comm, self.points, self.history[k], exact, volumes)
        if self.comm.Get_rank() == 0:
            collectively(self.comm, write_collection, target, self.t, steps)
        else:
            collectively(self.comm, lambda: None)
        return target

    def gather(self, root: int = 0) -> EvolveResult | None:
        """The whole run in one serial :class:`~sphkit.evolution.EvolveResult` on rank `root`
        (None on the others), its particles in the order of the serial particles stage.
        Collective: every rank calls it."""
        mine = (self.original, self.points, self.history, self.exact_history, self.owned.volumes)
        parts = self.comm.gather(mine, root=root)
        if self.comm.Get_rank() != root:
            return None
        n, dim, times = self.n_particles, self.points.shape[1], len(self.t)
        points, volumes, history = np.empty((n, dim)), np.empty(n), np.empty((times, n))
        exact_history = None if self.exact_history is None else np.empty((times, n))
        for original, p, h, e, vol in parts:
            points[original], volumes[original], history[:, original] = p, vol, h
            if exact_history is not None:
                exact_history[:, original] = e
        return EvolveResult(
            points=points,
            u=history[-1].copy(),
            exact=None if exact_history is None else exact_history[-1].copy(),
            errors=dict(self.errors),
            t=self.t,
            history=history,
            dt=self.dt,
            steps=self.steps,
            integrator=self.integrator,
            spectrum=self.spectrum,
            times=dict(self.times),
            warnings=list(self.warnings),
            built=list(self.built),
            particles=ParticleSet(points, volumes, self.owned.spacing),
            exact_history=exact_history,
        )


def evolve(
    problem: Problem,
    method: Method | None,
    t_end: float,
    *,
    dt: float | None = None,
    cfl: float | None = None,
    integrator: str = "bdf2",
    outputs=None,
    check: bool | str = "auto",
    particles: ParticleSet | None = None,
    estimate="auto",
    progress=None,
    comm=None,
    options: dict | None = None,
) -> DistributedEvolveResult:
    """Integrate `problem` over the ranks of `comm` (an mpi4py communicator;
    ``MPI.COMM_WORLD`` when None), as :func:`sphkit.evolve` does in one process: every rank
    calls it with the same problem and arguments, and each gets a
    :class:`DistributedEvolveResult` for the particles it owns. ``options`` are PETSc options
    for the implicit steps' KSP (as in :func:`sphkit.distributed.solve_bvp`).

    ``check="auto"`` estimates the spectrum for an explicit integrator: the largest
    eigenvalues (Arnoldi's iteration, :func:`largest_eigenvalues`), which bound its step; the
    rightmost ones, which show a growing mode, are not searched (the residual damping, the
    default of time-dependent runs, removes them). ``estimate`` is the serial run's: the
    difference to a run two degrees higher with half the step, on the same shares (whose halo
    serves both). ``progress`` reports on rank 0 only. Raises on every rank what the serial
    run raises."""
    method = Method() if method is None else method
    a = checked_arguments(problem, method, t_end, dt, cfl, integrator, outputs, check, progress)
    if estimate not in (True, False, "auto"):
        raise ValueError(f"estimate must be True, False or 'auto', got {estimate!r}")
    estimating = estimate is True or (estimate == "auto" and problem.exact is None)
    comm, how = resolve(comm)
    if comm is None:
        comm, how = mpi().COMM_WORLD, "MPI.COMM_WORLD"
    checked = {} if options is None else checked_options(options)
    ranks = Ranks(comm, petsc(), checked, method)
    run = Run()
    p = planned(comm, run, problem, method, particles, steady=False)
    reference = None
    if estimating:
        ref = reference_method(method, p.kernel)
        reference = collectively(comm, lambda: plan(problem, ref, particles, steady=False)[0])
    # a time-dependent run's rows take their conditions' values at t = 0
    plans = [p] if reference is None else [p, reference]
    share = run.stage("particles", particles_stage, comm, plans, particles, 0.0)
    semi, dt, steps, spec, step_warnings = _stepped(comm, run, ranks, p, share, a, a.dt, a.cfl, a.check)
    if estimating:  # before the main run, not after it
        collectively(comm, check_estimate_run, problem, p, particles, a.t_end, dt, a.scheme)
    keep, t = kept_steps(a.outputs, dt, steps)
    ps = semi.particles
    u0 = collectively(comm, bc.evaluate, problem.initial, ps.points, "initial", 0.0)
    report = a.progress if comm.Get_rank() == 0 else None
    integrated = (semi, a.scheme, u0, dt, steps, keep, report, ranks.stepping)
    u, history = collectively(comm, run.stage, "integrate", integrate, *integrated)
    ranks.destroy()
    exact = exact_history = None
    if problem.exact is not None:
        exact_history = collectively(
            comm, lambda: np.array([bc.evaluate(problem.exact, ps.points, "exact", float(tk)) for tk in t])
        )
        exact = exact_history[-1]
    errors = errors_over(comm, u, exact, ps.volumes)
    exact_warnings = time_independent_exact(problem, ps.points, u0, u, exact, a.t_end, ranks.largest)
    if reference is not None:
        entries = run.stage("estimate", _estimate, comm, checked, reference, share, a, dt, u0, u)
        errors.update(entries)
        if exact is not None:
            errors["effectivity"] = entries["estimate"] / errors["max"] if errors["max"] > 0 else math.inf
    run.built.append(Record("communicator", {"ranks": comm.Get_size(), "communicator": how}, f"communicator: {how}"))
    return issue_warnings(
        DistributedEvolveResult(
            points=ps.points,
            u=u,
            exact=exact,
            errors=errors,
            t=t,
            history=history,
            dt=dt,
            steps=steps,
            integrator=a.scheme.name,
            spectrum=spec,
            times=run.finish(),
            warnings=[*p.warnings, *step_warnings, *exact_warnings],
            built=run.built,
            particles=ps,
            exact_history=exact_history,
            comm=comm,
            original=share.original[: share.owned],
            ranks=comm.Get_size(),
            n_particles=share.n_total,
        )
    )


def _stepped(comm, run: Run, ranks: Ranks, p: Plan, share: Share, a, dt, cfl, check):
    """The stages from the neighbours to the spectrum, of the plan `p` on this rank's share:
    the semi-discrete system, the step, the number of steps, the spectrum and its warnings."""
    ops, _ = operators_on(comm, run, p, share)
    semi = run.stage("system", _owned_semi_discrete, ranks, p, share, ops)
    del ops
    wanted = check if isinstance(check, bool) else not a.scheme.implicit
    step = (semi, a.scheme, a.t_end, dt, cfl, wanted, ranks.largest_eigenvalues)
    return semi, *collectively(comm, run.stage, "spectrum", choose_step, *step)


def _estimate(comm, options: dict[str, str], reference: Plan, share: Share, a, dt: float, u0, u):
    """The estimate stage over the ranks: the reference run (two degrees higher, half the
    step; an explicit one at the same fraction of its own limit) on the same share, and the
    difference at t_end by reductions."""
    ranks = Ranks(comm, petsc(), options, reference.method)
    half, cfl = (dt / 2, None) if a.scheme.implicit else (None, a.cfl or DEFAULT_CFL)
    sub = Run()
    semi, high_dt, steps, _, _ = _stepped(comm, sub, ranks, reference, share, a, half, cfl, not a.scheme.implicit)
    integrated = (semi, a.scheme, u0, high_dt, steps, np.array([steps]), None, ranks.stepping)
    high, _ = collectively(comm, sub.stage, "integrate", integrate, *integrated)
    ranks.destroy()
    difference = errors_over(comm, u, high, semi.particles.volumes)
    entries = {"estimate": difference["max"], "estimate_l2": difference["l2"]}
    degree = reference.method.degree
    details = {"estimator": f"difference to degree {degree}, dt {high_dt:.4g}", "degree": degree, "dt": high_dt}
    text = f"estimate: difference to degree {degree} at dt = {high_dt:.4g}, {entries['estimate']:.2e}"
    return entries, [Record("estimate", details, text)]


@dataclass(frozen=True)
class OwnedRows:
    """S's rows at this rank's owned particles: ``rows`` (scipy CSR, global columns), the
    same in the PETSc matrix ``matrix``, ``first``, the global number of the first (the owned
    particles' numbers are consecutive), and ``original``, their indices in the placed set.
    ``S @ u`` takes and gives owned values."""

    rows: sp.csr_array
    matrix: Any
    first: int
    original: np.ndarray
    vectors: tuple[Any, Any]

    def __matmul__(self, u: np.ndarray) -> np.ndarray:
        x, y = self.vectors
        x.setArray(u)
        self.matrix.mult(x, y)  # PETSc brings the halo's values
        return y.getArray().copy()

    def combined(self, identity: np.ndarray, operator: np.ndarray) -> sp.csr_array:
        """The rows ``diag(identity) I + diag(operator) S`` (global columns)."""
        n = self.rows.shape[0]
        eye = sp.csr_array((identity, (np.arange(n), self.first + np.arange(n))), shape=self.rows.shape)
        return sp.csr_array(eye + sp.diags_array(operator) @ self.rows)


def _owned_semi_discrete(ranks: Ranks, p: Plan, share: Share, ops) -> tuple[SemiDiscrete, list[Record]]:
    """The system stage on a share: the serial stage's S, f(t) and g(t), at the owned rows.
    Its local work runs collectively (a failure on one rank raises on all); the PETSc matrix
    and the reduction after it run on every rank once that has passed."""
    local, records = collectively(ranks.comm, semi_discrete, p, placed_of(share), ops)
    owned = share.owned
    G = petsc_solve.global_rows(local.S, share.global_numbers, share.n_total)
    A = petsc_solve.matrix(ranks.comm, ranks.PETSc, G)
    first = int(share.global_numbers[0]) if owned else 0
    S = OwnedRows(G, A, first, share.original[:owned], A.createVecs())
    ranks.keep(A, *S.vectors)
    timed_rhs = bc.takes_time(p.problem.rhs)
    timed_values = any(bc.takes_time(c.value) for c in p.problem.boundary.values())

    # a time-dependent f or g is evaluated at every stage: collectively, so that a function
    # failing on one rank's particles stops every rank rather than leaving them waiting
    def source(t: float) -> np.ndarray:
        return (collectively(ranks.comm, local.source, t) if timed_rhs else local.source(t))[:owned]

    def values(t: float) -> np.ndarray:
        return (collectively(ranks.comm, local.values, t) if timed_values else local.values(t))[:owned]

    dirichlet_only = ranks.comm.allreduce(local.dirichlet_only, op=mpi().LAND)
    ps = ParticleSet(share.points[:owned], share.volumes[:owned], share.spacing)
    semi = SemiDiscrete(S, local.equations, local.boundary, source, values, dirichlet_only, None, p, ps)
    return semi, records


class Ranks:
    """A distributed run's parts of the steps (:attr:`stepping`) on `comm`: the boundary
    values from the boundary rows, the implicit steps' systems, the finite check and the
    spectrum estimate, each a collective operation over the ranks; the PETSc objects they
    make live until :meth:`destroy`."""

    def __init__(self, comm, PETSc, options: dict[str, str], method: Method):
        self.comm, self.PETSc, self.options, self.method = comm, PETSc, options, method
        self.stepping = Stepping(self.boundary, self.implicit, self.finite)
        self._boundary: Boundary | None = None
        self._made: list[Any] = []
        #: setup and solve seconds of the PETSc solves
        self.times: dict[str, float] = {}

    def keep(self, *objects) -> None:
        """PETSc objects to destroy with the run."""
        self._made.extend(objects)

    def boundary(self, semi: SemiDiscrete) -> Boundary:
        """The boundary values' projection, made once."""
        if self._boundary is None:
            self._boundary = Boundary(self, semi)
        return self._boundary

    def implicit(self, semi: SemiDiscrete, method: Method) -> Implicit:
        return Implicit(self, semi, method)

    def finite(self, u: np.ndarray) -> bool:
        """Whether the solution is finite on every rank."""
        return self.comm.allreduce(bool(np.all(np.isfinite(u))), op=mpi().LAND)

    def largest(self, values: np.ndarray) -> float:
        """The largest of `values` over every rank (0 for none)."""
        return self.comm.allreduce(float(np.max(values, initial=0.0)), op=mpi().MAX)

    def dot(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``a.T @ b`` summed over the ranks (`a` a vector or the columns of a matrix)."""
        local = np.atleast_1d(a.T @ b).astype(float)
        total = np.empty_like(local)
        self.comm.Allreduce(local, total, op=mpi().SUM)
        return total

    def solver(self, rows: sp.csr_array, name: str) -> tuple[petsc_solve.Solver, np.ndarray]:
        """A reused solver (``name``, one of :data:`~sphkit.distributed.petsc_solve.DISTRIBUTED_SOLVERS`)
        of the system with these owned rows, equilibrated, and the rows' scale."""
        scaled, scale = petsc_solve.equilibrated(rows, np.ones(rows.shape[0]))
        A = petsc_solve.matrix(self.comm, self.PETSc, scaled)
        solver = petsc_solve.Solver(self.comm, self.PETSc, A, name, self.method.rtol, self.options, self.times)
        self.keep(solver, A)
        return solver, scale

    def largest_eigenvalues(self, semi: SemiDiscrete) -> Spectrum:
        """The spectrum stage's estimate, :func:`largest_eigenvalues` of the operator the
        integration steps."""
        return largest_eigenvalues(self, semi)

    def destroy(self) -> None:
        """Free every PETSc object the run made."""
        for obj in reversed(self._made):
            obj.destroy()
        self._made.clear()


class Boundary:
    """The boundary values from the boundary rows, u_B = B_BB^-1 (g_B - B_BE u_E), on every
    rank: with Dirichlet rows alone, u_B = g_B; with Neumann rows, the solve of the rows that
    are the identity at the equation rows and S's at the boundary rows, factorised once with
    SuperLU_DIST (the boundary block is all it fills)."""

    def __init__(self, ranks: Ranks, semi: SemiDiscrete):
        self.semi = semi
        self.mask = np.zeros(semi.particles.points.shape[0])
        self.mask[semi.equations] = 1.0
        self.solver = None
        if not semi.dirichlet_only:
            self.solver, self.scale = ranks.solver(semi.S.combined(self.mask, 1.0 - self.mask), "sparse_lu")

    def project(self, u: np.ndarray, t: float) -> np.ndarray:
        """`u` with its boundary values set from the rows at time `t`."""
        return self.fill(u, self.semi.values(t))

    def fill(self, u: np.ndarray, g: np.ndarray) -> np.ndarray:
        """`u` with the boundary values the rows give for the boundary data `g`."""
        B = self.semi.boundary
        if self.solver is None:
            u[B] = g[B]
            return u
        x, _ = self.solver.solve(self.scale * np.where(self.mask > 0, u, g))
        u[B] = x[B]
        return u


class Implicit:
    """The implicit steps' systems on every rank: equation rows ``u - gamma dt S u``, boundary
    rows S's, equilibrated, one reused solver (the method's; ``auto``: GMRES with BoomerAMG,
    SuperLU_DIST when it does not converge on a small system) per gamma dt."""

    def __init__(self, ranks: Ranks, semi: SemiDiscrete, method: Method):
        self.ranks, self.semi, self.method = ranks, semi, method
        self.mask = np.zeros(semi.particles.points.shape[0])
        self.mask[semi.equations] = 1.0
        self.solvers: dict[float, tuple[petsc_solve.Solver, np.ndarray]] = {}
        self.steps = self.iterations = 0

    def solve(self, gamma_dt: float, rhs: np.ndarray) -> np.ndarray:
        if gamma_dt not in self.solvers:
            rows = self.semi.S.combined(self.mask, np.where(self.mask > 0, -gamma_dt, 1.0))
            self.solvers[gamma_dt] = self.ranks.solver(rows, self.method.solver)
        solver, scale = self.solvers[gamma_dt]
        u, outcome = solver.solve(scale * rhs)
        self.steps += 1
        self.iterations += outcome.iterations
        self.last = outcome
        return u

    def describe(self) -> tuple[dict, str]:
        """What solved the steps, for the record."""
        name = f"PETSc {self.last.solver} with {self.last.preconditioner}" if self.steps else "no solve"
        fallback = [s.fallback for s, _ in self.solvers.values() if s.fallback]
        details = {
            "solver": name,
            "systems": len(self.solvers),
            "solves": {"steps": self.steps, "iterations": self.iterations},
            "fallback": fallback,
            "times": dict(self.ranks.times),
        }
        text = f"{name} on {self.steps} step(s), {self.iterations / max(self.steps, 1):.3g} iterations a step"
        return details, text + (f"; {fallback[0]}" if fallback else "")


def largest_eigenvalues(ranks: Ranks, semi: SemiDiscrete, steps: int = ARNOLDI_STEPS) -> Spectrum:
    """The eigenvalues of largest magnitude of the operator a time integration steps (S on
    the equation rows, the boundary values following from the boundary rows), by `steps` of
    Arnoldi's iteration over the ranks, from a start that is the same on any number of ranks.
    Each Ritz value is moved outwards by its residual bound, which bounds the distance to an
    eigenvalue for a normal operator: the step limits err safe. The rightmost eigenvalues are
    not searched (``rightmost_found`` is False)."""
    boundary = ranks.boundary(semi)
    mask = boundary.mask
    zero = np.zeros_like(mask)

    def apply(x: np.ndarray) -> np.ndarray:
        return mask * (semi.S @ boundary.fill(x.copy(), zero))

    n = int(ranks.comm.allreduce(int(mask.sum())))
    m = max(1, min(steps, n))
    # a start the same whatever the partition: a function of each particle's serial index
    V = np.zeros((len(mask), m + 1))
    H = np.zeros((m + 1, m))
    v = mask * np.cos(1.0 + 2.399963229728653 * semi.S.original)
    V[:, 0] = v / np.sqrt(ranks.dot(v, v)[0])
    size = m
    for j in range(m):
        w = apply(V[:, j])
        for _ in range(2):  # classical Gram-Schmidt, twice: one reduction a pass
            c = ranks.dot(V[:, : j + 1], w)
            w -= V[:, : j + 1] @ c
            H[: j + 1, j] += c
        H[j + 1, j] = np.sqrt(ranks.dot(w, w)[0])
        if H[j + 1, j] <= 1e-12 * np.abs(H[: j + 2, : j + 1]).max():  # an invariant subspace: exact
            size = j + 1
            break
        V[:, j + 1] = w / H[j + 1, j]
    theta, Y = np.linalg.eig(H[:size, :size])
    residual = abs(H[size, size - 1]) * np.abs(Y[-1, :]) / np.linalg.norm(Y, axis=0)
    magnitude = np.abs(theta)
    if not magnitude.max() > 0:
        theta, residual, magnitude = np.zeros(1, dtype=complex), np.zeros(1), np.zeros(1)
    # the outer Ritz values, which converge first and bound the step; inner ones, unconverged,
    # would stray anywhere in the operator's field of values
    outer = magnitude >= OUTER * magnitude.max()
    theta, residual, magnitude = theta[outer], residual[outer], magnitude[outer]
    moved = theta * (1 + residual / np.where(magnitude > 0, magnitude, 1.0))
    order = np.argsort(-moved.real, kind="stable")
    radius = float(np.max(np.abs(moved), initial=0.0))
    algorithm = f"arnoldi over {ranks.comm.Get_size()} rank(s), {size} steps: the largest eigenvalues"
    return Spectrum(moved[order], radius, complete=False, algorithm=algorithm, rightmost_found=False)
