"""The integrate stage of a time-dependent run: the steps of the integrator, the boundary rows
imposed at every stage (explicit) or in every system (implicit)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import StabilityError
from ..integrators import Integrator
from ..linalg import KRYLOV_SOLVERS, Factorisation, choose_solver, factorise
from ..linalg import solve as linear_solve
from .method import Method
from .run import Record
from .system import SemiDiscrete


class _Boundary:
    """Sets the boundary values from the boundary rows: u_B = B_BB^-1 (g_B - B_BE u_E)."""

    def __init__(self, semi: SemiDiscrete):
        self.semi = semi
        if not semi.dirichlet_only:
            rows = semi.S[semi.boundary]
            self.coupling = rows[:, semi.equations]
            self.lu = factorise(rows[:, semi.boundary])

    def project(self, u: np.ndarray, t: float) -> np.ndarray:
        g = self.semi.values(t)[self.semi.boundary]
        if self.semi.dirichlet_only:
            u[self.semi.boundary] = g
        else:
            u[self.semi.boundary] = self.lu.solve(g - self.coupling @ u[self.semi.equations])
        return u


def _rate(semi: SemiDiscrete, u: np.ndarray, t: float) -> np.ndarray:
    """du/dt at the equation rows (zero at the boundary rows)."""
    k = semi.S @ u + semi.source(t)
    k[semi.boundary] = 0.0
    return k


def _explicit_step(semi: SemiDiscrete, bnd: _Boundary, name: str, u: np.ndarray, t: float, dt: float) -> np.ndarray:
    def rate(v, s):  # the equation rows' du/dt at state v and time s
        return _rate(semi, v, s)

    if name == "forward_euler":
        return bnd.project(u + dt * rate(u, t), t + dt)
    if name == "ssp_rk3":
        u1 = bnd.project(u + dt * rate(u, t), t + dt)
        u2 = bnd.project(0.75 * u + 0.25 * (u1 + dt * rate(u1, t + dt)), t + dt / 2)
        return bnd.project(u / 3 + 2 / 3 * (u2 + dt * rate(u2, t + dt / 2)), t + dt)
    k1 = rate(u, t)
    k2 = rate(bnd.project(u + dt / 2 * k1, t + dt / 2), t + dt / 2)
    k3 = rate(bnd.project(u + dt / 2 * k2, t + dt / 2), t + dt / 2)
    k4 = rate(bnd.project(u + dt * k3, t + dt), t + dt)
    return bnd.project(u + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + dt)


class _Implicit:
    """The systems of the implicit steps: equation rows ``u - gamma dt S u``, boundary rows S's,
    rows scaled to a largest entry of 1. Each is factorised once per gamma dt and the
    factorisation reused, unless ``solver="auto"`` picks GMRES with multigrid for it (as it
    does for a steady system of that size and shape: 2D and 3D from a few hundred unknowns,
    where a sparse LU of the wide damped operator costs many steady solves) or the method
    names a Krylov method: those are solved each step. :attr:`solves` counts what ran."""

    def __init__(self, semi: SemiDiscrete, method: Method):
        self.semi, self.method = semi, method
        self.factors: dict[float, tuple[sp.csr_array | Factorisation, np.ndarray]] = {}
        self.mask = np.zeros(semi.S.shape[0])
        self.mask[semi.equations] = 1.0
        #: solver name -> (solves, iterations in all)
        self.solves: dict[str, list[int]] = {}

    def solve(self, gamma_dt: float, rhs: np.ndarray) -> np.ndarray:
        if gamma_dt not in self.factors:
            E = sp.diags_array(self.mask)
            M = sp.csr_array(E - gamma_dt * (E @ self.semi.S) + (sp.eye_array(len(self.mask)) - E) @ self.semi.S)
            scale = 1 / abs(M).max(axis=1).toarray().ravel()
            M = sp.csr_array(sp.diags_array(scale) @ M)
            krylov = self.method.solver in KRYLOV_SOLVERS
            if krylov or (self.method.solver == "auto" and choose_solver(M) in KRYLOV_SOLVERS):
                self.factors[gamma_dt] = (M, scale)
            else:
                order = self.semi.ordering() if callable(self.semi.ordering) else self.semi.ordering
                self.factors[gamma_dt] = (factorise(M, ordering=order), scale)
        solver, scale = self.factors[gamma_dt]
        if isinstance(solver, sp.csr_array):
            m = self.method
            sol = linear_solve(solver, scale * rhs, solver=m.solver, preconditioner=m.preconditioner, rtol=m.rtol)
            tally = self.solves.setdefault(sol.solver, [0, 0])
            tally[0] += 1
            tally[1] += sol.iterations
            return sol.u
        tally = self.solves.setdefault("factorisation", [0, 0])
        tally[0] += 1
        return solver.solve(scale * rhs)

    def describe(self) -> tuple[dict, str]:
        """What solved the steps, for the record: its details and its text."""
        factorised = sum(1 for solver, _ in self.factors.values() if not isinstance(solver, sp.csr_array))
        parts = [f"{factorised} factorisation(s) reused"] if factorised else []
        for name, (count, iterations) in self.solves.items():
            if name != "factorisation":
                parts.append(f"{name} on {count} step(s), {iterations / count:.3g} iterations a step")
        details = {
            "factorisations": factorised,
            "solves": {name: {"steps": c, "iterations": i} for name, (c, i) in self.solves.items()},
        }
        return details, ", ".join(parts)


@dataclass(frozen=True)
class Stepping:
    """What the steps are made of, for one process or for the ranks of a distributed run:
    ``boundary(semi)`` sets the boundary values (``.project(u, t)``), ``implicit(semi,
    method)`` solves the implicit steps' systems (``.solve(gamma_dt, rhs)``, ``.describe()``),
    and ``finite(u)`` says whether the whole solution is finite (on every rank)."""

    boundary: Callable
    implicit: Callable
    finite: Callable[[np.ndarray], bool]


#: the steps of a run in one process
SERIAL = Stepping(_Boundary, _Implicit, lambda u: bool(np.all(np.isfinite(u))))


def _implicit_step(semi, system: _Implicit, name, u, previous, t, dt) -> np.ndarray:
    E = semi.equations
    g = semi.values(t + dt)
    rhs = g.copy()
    if name == "bdf2" and previous is not None:
        rhs[E] = (4 * u[E] - previous[E]) / 3 + 2 / 3 * dt * semi.source(t + dt)[E]
        return system.solve(2 / 3 * dt, rhs)
    theta = 0.5 if name == "crank_nicolson" else 1.0
    explicit_part = u + (1 - theta) * dt * _rate(semi, u, t) if theta < 1 else u
    rhs[E] = explicit_part[E] + theta * dt * semi.source(t + dt)[E]
    return system.solve(theta * dt, rhs)


#: seconds between two calls of an integration's progress callback
PROGRESS_EVERY = 2.0


def integrate(
    semi: SemiDiscrete,
    integrator: Integrator,
    u0: np.ndarray,
    dt: float,
    steps: int,
    keep: np.ndarray,
    progress: Callable[[int, int, float], object] | None = None,
    stepping: Stepping = SERIAL,
) -> tuple[tuple[np.ndarray, np.ndarray], list[Record]]:
    """The integrate stage: `steps` steps of `dt` from u0 (its boundary values set from the
    boundary rows at t = 0), keeping the solution after the steps listed in `keep`; with
    `progress`, ``progress(step, steps, t)`` after a step every :data:`PROGRESS_EVERY` seconds
    and after the last. `stepping` makes the steps' parts (:data:`SERIAL`, or a distributed
    run's)."""
    bnd = stepping.boundary(semi)
    u = bnd.project(u0.copy(), 0.0)
    system = stepping.implicit(semi, semi.plan.method) if integrator.implicit else None
    history = [u.copy()]
    previous = None
    wanted = set(int(s) for s in keep)
    reported = time.perf_counter()
    for step in range(steps):
        t = step * dt
        with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is caught below, with its step
            if system is not None:
                u, previous = _implicit_step(semi, system, integrator.name, u, previous, t, dt), u
            else:
                u = _explicit_step(semi, bnd, integrator.name, u, t, dt)
        if not stepping.finite(u):
            raise StabilityError(
                f"the solution became non-finite at step {step + 1} (t = {t + dt:.4g}) with {integrator.name}, dt = {dt:.4g}: "
                "the step is above the explicit limit or the operator has a growing mode (see the spectrum stage)",
                float("nan"),
            )
        if step + 1 in wanted:
            history.append(u.copy())
        if progress is not None and (step + 1 == steps or time.perf_counter() - reported >= PROGRESS_EVERY):
            progress(step + 1, steps, t + dt)
            reported = time.perf_counter()
    details = {"integrator": integrator.name, "steps": steps, "dt": dt}
    text = f"integrate: {integrator.name}, {steps} steps of {dt:.4g}"
    if system is not None:
        solved, described = system.describe()
        details.update(solved)
        text += f", {described}"
    return (u, np.array(history)), [Record("integrate", details, text)]
