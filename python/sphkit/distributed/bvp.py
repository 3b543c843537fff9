"""A boundary value solve over MPI ranks: the serial stages on each rank's share of the
particles, the system in a PETSc matrix, and a result whose solution is gathered on demand.

Stages, each timed as in the serial pipeline: ``plan`` on every rank; ``particles``: on a box
lattice, and on a geometry filled from a lattice, every rank places its own block and halo
(:mod:`sphkit.distributed.blocks`, :mod:`sphkit.distributed.region_blocks`); otherwise
the root places every particle (the serial stage), partitions them by recursive coordinate
bisection with halos as wide as the plan's widest neighbour search, and scatters each rank its
share;
``neighbours`` and ``operators``: the serial stages on the share, assembling the owned rows;
``boundary``: the owned rows of the system; ``solve``: equilibrated rows in a PETSc MPIAIJ
matrix, KSP GMRES with hypre's BoomerAMG. A failure on any rank raises on every rank.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .. import boundary as bc
from ..errors import ConvergenceError
from ..estimate import companion_failure, lower_method, not_converging, reference_method, unresolved_rhs
from ..neighbour_search import free_cached_memory
from ..particles import ParticleSet
from ..pipeline.method import Method
from ..pipeline.neighbours import find_neighbours
from ..pipeline.operators import assemble_operators
from ..pipeline.particles import place_particles, placement_record
from ..pipeline.plan import Plan, plan
from ..pipeline.problem import Problem
from ..pipeline.result import BvpResult, issue_warnings
from ..pipeline.run import Record, Run
from ..pipeline.surrogate import SURROGATE_DEGREE, SURROGATE_HDX, SURROGATE_MIN_ENTRIES, build_surrogate
from . import petsc_solve
from .blocks import lattice_share, takes_lattice
from .comm import collectively, mpi, petsc, resolve
from .local import Share, halo_width, placed_of, shares
from .output import write_pieces
from .partition import partition
from .region_blocks import region_share, takes_region_lattice

#: the degree from which a wide system's BoomerAMG is built from the low-order surrogate. On the
#: 2D box at 200^2 on 2 ranks: degree 7 at h 3.5 takes 26 iterations with it where its own
#: multigrid does not converge, and at h 5.25 the solve takes 0.7x the time; degree 5 at h 3.75
#: converges in 131 iterations without it and not with it, and 3D degree 5 at h 2.5 takes 145
#: iterations with it against 50 (docs/distributed.md)
SURROGATE_FROM_DEGREE = 7


@dataclass
class DistributedBvpResult(BvpResult):
    """A :class:`~sphkit.pipeline.result.BvpResult` on one rank: ``points``, ``u``, ``exact`` and
    ``particles`` are the particles this rank owns (``original`` gives their indices in the
    placed set), ``errors`` and ``n_unknowns`` are global (reductions over the ranks), ``times``
    this rank's. :meth:`gather` makes the whole result on one rank."""

    comm: Any = field(default=None, repr=False)
    #: the index of each owned particle in the set the serial particles stage places
    original: np.ndarray | None = None
    ranks: int = 1

    @property
    def owned(self) -> ParticleSet:
        """The particles this rank owns (``particles``, which a distributed result always has)."""
        assert self.particles is not None
        return self.particles

    def save(self, path) -> Path:
        """Write the solution to `path` for ParaView, collectively: a ``.pvtu`` (the suffix is
        added when missing) listing one ``.vtu`` piece per rank in the folder ``<stem>/``
        beside it, with point data ``u``, ``exact`` and ``error`` (when the exact solution is
        known) and ``volume``. Every rank calls it; returns the ``.pvtu`` path."""
        return write_pieces(path, self.comm, self.points, self.u, self.exact, self.owned.volumes)

    def gather(self, root: int = 0) -> BvpResult | None:
        """The whole solution in one serial :class:`BvpResult` on rank `root` (None on the
        others), its particles in the order of the serial particles stage. Collective: every rank
        calls it."""
        parts = self.comm.gather((self.original, self.points, self.u, self.exact, self.owned.volumes), root=root)
        if self.comm.Get_rank() != root:
            return None
        n = self.n_unknowns
        dim = self.points.shape[1]
        points, u, volumes = np.empty((n, dim)), np.empty(n), np.empty(n)
        exact = None if self.exact is None else np.empty(n)
        for original, p, v, e, vol in parts:
            points[original], u[original], volumes[original] = p, v, vol
            if exact is not None:
                exact[original] = e
        spacing = self.owned.spacing
        return BvpResult(
            points=points,
            u=u,
            exact=exact,
            errors=dict(self.errors),
            times=dict(self.times),
            backward_error=self.backward_error,
            condition=self.condition,
            warnings=list(self.warnings),
            built=list(self.built),
            n_unknowns=n,
            solver=self.solver,
            iterations=self.iterations,
            particles=ParticleSet(points, volumes, spacing),
        )


def solve_bvp(
    problem: Problem,
    method: Method | None = None,
    *,
    particles: ParticleSet | None = None,
    comm=None,
    options: dict | None = None,
    estimate="auto",
) -> DistributedBvpResult:
    """Solve `problem` with `method` over the ranks of `comm` (an mpi4py communicator;
    ``MPI.COMM_WORLD`` when None): every rank calls it with the same problem and method (a
    rank that disagrees is a ValueError on every rank), and each gets a
    :class:`DistributedBvpResult` for the particles it owns. `particles` replaces the
    method's layout, as in the serial solve (every rank passes the same set; rank 0's is the
    one partitioned). ``options`` are PETSc
    options for the KSP and its preconditioner (``{"pc_type": "hypre"}``; names without the
    dash) over the settings of ``method.solver``; the command line's ``-ksp_*``/``-pc_*``
    override both. ``estimate`` (True, False, or "auto": when there is no exact solution)
    adds the serial solve's error estimate (:mod:`sphkit.estimate`): its companion solves on
    the same shares, whose halo is wide enough for them, and the differences by reductions.

    Boundary rows only (``boundary="ghost"`` is refused), no tolerance loop. Raises on every
    rank what the serial solve raises, and :class:`sphkit.ConvergenceError` when the solve
    does not converge."""
    method = Method() if method is None else method
    if not isinstance(method, Method):
        raise TypeError(f"method must be a sphkit.Method, got {type(method).__name__}")
    if estimate not in (True, False, "auto"):
        raise ValueError(f"estimate must be True, False or 'auto', got {estimate!r}")
    comm, how = resolve(comm)
    if comm is None:
        comm, how = mpi().COMM_WORLD, "MPI.COMM_WORLD"
    checked = {} if options is None else checked_options(options)
    PETSc = petsc()
    run = Run()
    p = planned(comm, run, problem, method, particles, steady=True)
    estimating = estimate is True or (estimate == "auto" and problem.exact is None)
    companions = collectively(comm, _companion_plans, problem, p, particles) if estimating else []
    # the companions' operators reach further: the one share serves every plan
    share = run.stage("particles", particles_stage, comm, [p, *(q for _, q in companions)], particles, None)
    sol = _solve_share(comm, run, PETSc, p, share, checked, how)
    points = share.points[: share.owned]
    volumes = share.volumes[: share.owned]
    exact = bc.evaluate(problem.exact, points, "exact") if problem.exact is not None else None
    errors = errors_over(comm, sol.u, exact, volumes)
    warnings = list(p.warnings)
    if companions:
        entries, more = run.stage(
            "estimate", _estimate, comm, PETSc, problem, p, companions, share, sol.u, checked, how
        )
        errors.update(entries)
        if exact is not None:
            errors["effectivity"] = entries["estimate"] / errors["max"] if errors["max"] > 0 else math.inf
        warnings += more
    result = DistributedBvpResult(
        points=points,
        u=sol.u,
        exact=exact,
        errors=errors,
        times=run.finish(),
        backward_error=sol.backward_error,
        condition=float("nan"),
        warnings=warnings,
        built=run.built,
        n_unknowns=share.n_total,
        solver=sol.solver,
        iterations=sol.iterations,
        particles=ParticleSet(points, volumes, share.spacing),
        comm=comm,
        original=share.original[: share.owned],
        ranks=comm.Get_size(),
    )
    return issue_warnings(result)


def _solve_share(comm, run: Run, PETSc, p: Plan, share: Share, checked: dict[str, str], how: str):
    """The stages after the particles, on this rank's share, for the plan `p`: neighbours,
    operators, the owned rows and the PETSc solve; this rank's part of the solution."""
    ops, search = operators_on(comm, run, p, share)
    # a wide high-order system's multigrid is built from the low-order surrogate, as in the
    # serial solve (from degree 7 here: :data:`SURROGATE_FROM_DEGREE`), decided from every
    # rank's rows
    rows, entries = comm.allreduce(np.array([ops.equation.shape[0], ops.equation.nnz], dtype=np.int64))
    high = p.method.degree >= SURROGATE_FROM_DEGREE
    wide = search is not None and high and entries >= SURROGATE_MIN_ENTRIES * max(rows, 1)
    G, b, S = collectively(comm, run.stage, "boundary", _owned_system, p, share, ops, search if wide else None)
    if wide and not comm.allreduce(S is not None, op=mpi().LAND):  # a rank's surrogate failed: none
        S = None
    # the operators' memory, then the rows' once PETSc has copied them, back to the system
    # before PETSc allocates (outside sphkit's allocator, which would keep them for its own reuse)
    del ops, search
    free_cached_memory()
    matrix = collectively(comm, run.stage, "solve", _matrix, comm, PETSc, G, S)
    del G, S
    free_cached_memory()
    return collectively(comm, run.stage, "solve", _solve, comm, PETSc, p, matrix, b, checked, how)


def _companion_plans(problem: Problem, p: Plan, particles: ParticleSet | None) -> list[tuple[str, Plan]]:
    """The error estimate's solves, as the serial estimate makes them: the reference (two
    degrees up) and, where there is one, the convergence check (two down), each planned."""
    methods = [
        ("reference", reference_method(p.method, p.kernel)),
        ("convergence check", lower_method(p.method, p.kernel)),
    ]
    return [(role, plan(problem, m, particles)[0]) for role, m in methods if m is not None]


def _estimate(comm, PETSc, problem: Problem, p: Plan, companions, share: Share, u: np.ndarray, checked, how):
    """The estimate stage over the ranks: the companion solves on the same share, and the
    serial estimate's entries, warnings and record from reductions."""
    volumes = share.volumes[: share.owned]
    solved = {}
    for role, q in companions:
        try:
            solved[role] = _solve_share(comm, Run(), PETSc, q, share, checked, how).u
        except ConvergenceError as exc:
            raise companion_failure(exc, q.method, role) from exc
    difference = errors_over(comm, u, solved["reference"], volumes)
    entries = {"estimate": difference["max"], "estimate_l2": difference["l2"]}
    ref = companions[0][1].method
    details: dict[str, Any] = {"estimator": f"difference to degree {ref.degree}", "degree": ref.degree, "hdx": ref.hdx}
    # the right-hand side between each owned particle and its nearest neighbour in the share
    found = comm.allgather(unresolved_rhs(problem, share.points, share.owned))
    warnings = [next(w for w in found if w)] if any(found) else []
    if "convergence check" in solved:
        low = companions[1][1].method
        previous = errors_over(comm, u, solved["convergence check"], volumes)["max"]
        scale = comm.allreduce(float(np.abs(u).max(initial=0.0)), op=mpi().MAX)
        warnings += not_converging(entries["estimate"], previous, scale, low, p.method, ref)
        details.update(
            check_degree=low.degree, contraction=entries["estimate"] / previous if previous > 0 else math.inf
        )
    text = f"estimate: difference to degree {ref.degree} at hdx = {ref.hdx:.3g}, {entries['estimate']:.2e}"
    return (entries, warnings), [Record("estimate", details, text)]


def planned(comm, run: Run, problem: Problem, method: Method, particles: ParticleSet | None, steady: bool) -> Plan:
    """The plan stage on every rank; ranks that disagree on it are a ValueError on every rank."""
    p = collectively(comm, run.stage, "plan", _plan, comm, problem, method, particles, steady)
    disagreement = _disagreement(comm.allgather(collectively(comm, _fingerprint, p)))
    if disagreement is not None:  # every rank sees the same fingerprints, so each raises
        raise ValueError(disagreement)
    return p


def operators_on(comm, run: Run, p: Plan, share: Share) -> tuple[Any, Any]:
    """The neighbours and operators stages of the plan `p` on this rank's share: the operators
    of its owned rows, and the low-order surrogate's neighbours (None without one)."""
    placed = placed_of(share)
    nb = collectively(comm, run.stage, "neighbours", find_neighbours, p, placed)
    ops = collectively(comm, run.stage, "operators", assemble_operators, p, placed, nb)
    return ops, nb.surrogate


def takes(method: Method) -> bool:
    """Whether the distributed path solves with `method`: boundary rows and one of
    :data:`~sphkit.distributed.petsc_solve.DISTRIBUTED_SOLVERS`."""
    return method.boundary == "rows" and method.solver in petsc_solve.DISTRIBUTED_SOLVERS


def checked_options(options) -> dict[str, str]:
    """PETSc `options` as names without the dash to strings; TypeError for anything else."""
    if not isinstance(options, dict) or not all(isinstance(k, str) and k.strip("-") for k in options):
        raise TypeError("options must be a dict of PETSc option names (strings, such as 'pc_type') to values")
    return {k.lstrip("-"): str(v) for k, v in options.items()}


def _plan(
    comm, problem: Problem, method: Method, particles: ParticleSet | None, steady: bool
) -> tuple[Plan, list[Record]]:
    """The serial plan stage, on every rank, with the distributed path's refusals."""
    if method.boundary == "ghost":
        raise ValueError("method.boundary: the distributed path takes boundary rows; 'ghost' is serial only")
    petsc_solve.check_solver(method.solver)
    p, records = plan(problem, method, particles, steady=steady)
    width = halo_width(p, lattice=particles is None and takes_lattice(p))
    records.append(
        Record(
            "plan",
            {"ranks": comm.Get_size(), "halo": width},
            f"distributed over {comm.Get_size()} rank(s), halo {width / p.spacing:.3g} spacings",
        )
    )
    return p, records


def _fingerprint(p: Plan) -> tuple[tuple[str, str], ...]:
    """What every rank must agree on, as (name, text) pairs: the method's fields, the equation,
    the domain, the conditions' kinds and what the plan made of them (the functions
    themselves cannot be compared across processes)."""
    pr, m = p.problem, p.method
    domain = pr.domain.describe() if hasattr(pr.domain, "describe") else pr.domain
    kinds = sorted((part, cond.kind) for part, cond in pr.boundary.items())
    entries = [(f"method.{f.name}", getattr(m, f.name)) for f in fields(m)]
    entries += [("dim", pr.dim), ("domain", domain), ("conditions", kinds), ("a", pr.a), ("b", pr.b), ("c", pr.c)]
    return tuple((name, repr(value)) for name, value in entries)


def _disagreement(fingerprints: list) -> str | None:
    """The first entry some rank disagrees with rank 0 on, as a message (None if none)."""
    for rank, theirs in enumerate(fingerprints):
        for (name, ours), (_, other) in zip(fingerprints[0], theirs, strict=True):
            if ours != other:
                return (
                    f"the ranks disagree on the problem or method: rank {rank} has {name} = {other} where rank 0 has "
                    f"{ours}; every rank must call solve_bvp with the same problem and method"
                )
    return None


def particles_stage(
    comm, plans: list[Plan], particles: ParticleSet | None, t: float | None
) -> tuple[Share, list[Record]]:
    """The particles stage of the first of `plans`, with a halo that holds the neighbours of
    each: on a box lattice, and on a region filled from a lattice, every rank places its own
    block and halo; otherwise the root places and partitions, and every rank receives its
    share; the boundary rows take their conditions' values at time `t`."""
    p = plans[0]
    rank, size = comm.Get_rank(), comm.Get_size()
    box = particles is None and takes_lattice(p)
    width = max(halo_width(q, lattice=box) for q in plans)
    if particles is None and (box or takes_region_lattice(p)):
        if box:
            share = collectively(comm, lattice_share, p, rank, size, width, t)
            report, blocks_of = None, "lattice block(s)"
        else:
            share, report = region_share(comm, p, width, t)
            blocks_of = "block(s) of the region's lattice"
        halo = comm.allgather(len(share.points) - share.owned)
        text = f"partition: {size} {blocks_of}, each placed by its rank, halos of {min(halo)}-{max(halo)} particles"
        placement = placement_record(p, share.n_total, share.spacing, report)
        return share, [placement, Record("particles", {"ranks": size, "halo": halo}, text)]
    found = collectively(comm, _place_and_partition if rank == 0 else _nothing, p, size, particles, t, width)
    everything, records = found if found is not None else (None, [])
    share = comm.scatter(everything, root=0)
    halo = comm.gather(len(share.points) - share.owned, root=0)
    if rank == 0:
        records.append(
            Record(
                "particles",
                {"ranks": size, "halo": halo},
                f"partition: {size} part(s) by coordinate bisection, halos of {min(halo)}-{max(halo)} particles",
            )
        )
    return share, comm.bcast(records, root=0)


def _nothing(*args) -> tuple[list[Share], list[Record]] | None:
    return None


def _place_and_partition(
    p: Plan, size: int, particles: ParticleSet | None, t: float | None, width: float
) -> tuple[list[Share], list[Record]]:
    placed, records = place_particles(p, particles, t)
    part = partition(placed.particles.points, size, width)
    return shares(placed, part, p.problem.parts), records


def _owned_system(p: Plan, share: Share, ops, search) -> tuple[tuple[Any, np.ndarray, Any], list[Record]]:
    """The boundary stage on a share: its owned rows of A u = b, equilibrated, columns
    renumbered globally; with the surrogate's search, also the surrogate's rows (scaled by
    the system's row scales, as the serial solve scales them), None otherwise."""
    owned = share.points[: share.owned]
    rhs = bc.evaluate(p.problem.rhs, owned, "rhs")
    A, b = bc.system(
        share.owned, ops.equations, ops.equation, share.rows, ops.neumann, rhs, ops.neumann_values(share.rows, rhs)
    )
    scale = petsc_solve.row_scales(A)
    S = None
    if search is not None:
        surrogate = build_surrogate(p, placed_of(share), search, A)
        # (None where the particles leave a surrogate row too few neighbours)
        if surrogate is not None:
            S = petsc_solve.scaled_rows(surrogate.matrix, scale)
            S = petsc_solve.global_rows(S, share.global_numbers, share.n_total)
    G = petsc_solve.global_rows(petsc_solve.scaled_rows(A, scale), share.global_numbers, share.n_total)
    details = {"rows": share.owned, "dirichlet": len(share.rows.dirichlet), "neumann": len(share.rows.neumann)}
    return (G, b * scale, S), [
        Record(
            "boundary",
            details,
            f"boundary rows on this rank: {len(share.rows.dirichlet)} dirichlet, {len(share.rows.neumann)} neumann",
        )
    ]


def _matrix(comm, PETSc, G, S) -> tuple[tuple[Any, Any, float], list[Record]]:
    """The first part of the solve stage: the rows in a PETSc matrix (and the surrogate's,
    when there is one), and the seconds it took."""
    t0 = time.perf_counter()
    A = petsc_solve.matrix(comm, PETSc, G)
    P = None if S is None else petsc_solve.matrix(comm, PETSc, S)
    return (A, P, time.perf_counter() - t0), []


def _solve(comm, PETSc, p: Plan, matrix, b, options: dict[str, str], how: str):
    A, P, seconds = matrix
    sol = petsc_solve.solve(comm, PETSc, A, b, p.method.solver, p.method.rtol, options, {"assembly": seconds}, P)
    details = {
        "solver": sol.solver,
        "preconditioner": sol.preconditioner,
        "iterations": sol.iterations,
        "relative_residual": sol.relative_residual,
        "backward_error": sol.backward_error,
        "communicator": how,
        "fallback": sol.fallback,
        "times": sol.times,
        "surrogate": None if P is None else {"degree": SURROGATE_DEGREE, "hdx": SURROGATE_HDX},
    }
    text = (
        f"distributed: PETSc {sol.solver}, preconditioner {sol.preconditioner}, {sol.iterations} iterations to "
        f"relative residual {sol.relative_residual:.1e} ({how})"
    )
    if P is not None and not sol.fallback:
        text += f"; multigrid built from the degree-{SURROGATE_DEGREE} surrogate at hdx {SURROGATE_HDX:g}"
    if sol.fallback:
        text += f"; {sol.fallback}"
    return sol, [Record("solve", details, text)]


def errors_over(comm, u: np.ndarray, exact: np.ndarray | None, volumes: np.ndarray) -> dict:
    """The serial errors (max and volume-weighted l2) by reductions over the ranks."""
    if exact is None:
        return {}
    MPI = mpi()
    e = np.abs(u - exact)
    largest = comm.allreduce(float(e.max(initial=0.0)), op=MPI.MAX)
    if not (largest > 0 and np.isfinite(largest)):
        return {"max": largest, "l2": largest}
    weighted = comm.allreduce(float(np.sum(volumes * (e / largest) ** 2)), op=MPI.SUM)
    total = comm.allreduce(float(np.sum(volumes)), op=MPI.SUM)
    return {"max": largest, "l2": largest * float(np.sqrt(weighted / total))}
