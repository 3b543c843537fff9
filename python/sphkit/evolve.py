"""Time-dependent problems: ``u_t = a lap u + b . grad u + c u + f(x, t)`` (1D: ``a u'' + b u' +
...``) from ``u(x, 0) = initial``, with boundary conditions that may depend on t.

:func:`evolve` runs the first stages of a boundary value solve (:mod:`sphkit.bvp`: plan,
particles, neighbours, operators) and then its own:

==============  ==========================================================================
stage           what it does
==============  ==========================================================================
``system``      :func:`semi_discrete`: the matrix S whose equation rows are the operator and
                whose boundary rows are the boundary conditions (as in the boundary value
                system), and the functions f(t) and g(t) at the particles
``spectrum``    :func:`choose_step`: the eigenvalues of the operator the integration steps
                (:func:`sphkit.spectrum` on S with the boundary rows as constraints), the
                growing modes and the largest stable explicit step; the time step
``integrate``   :func:`integrate`: the steps of the integrator (:mod:`sphkit.integrators`)
==============  ==========================================================================

The problem's ``rhs`` is f (so a steady state solves the boundary value problem with rhs -f),
``initial`` is u(x, 0), and ``rhs``, boundary values and ``exact`` may be functions of the
points and the time, ``f(points, t)`` (:func:`sphkit.boundary.takes_time`); errors are those at
``t_end``. The boundary treatment must be "rows".

Time steps: ``dt``, or ``cfl``, a fraction of the largest stable step of an explicit
integrator (for an implicit one, of forward Euler's); by default 0.9 of the limit for the
explicit integrators and ``t_end / 100`` for the implicit ones. The step is shortened so
that a whole number of steps ends at ``t_end``, and outputs are kept at the steps nearest the
requested ``outputs`` times (``EvolveResult.t`` says which). An explicit step above the
spectral limit raises :class:`sphkit.StabilityError` before the first step (pass
``check=False`` to run anyway); a run that produces non-finite values raises it at that step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import boundary as bc
from .bvp import (
    Method,
    Placed,
    Plan,
    Problem,
    _column_ordering,
    assemble_operators,
    errors_against,
    find_neighbours,
    norms,
    place_particles,
    plan,
)
from .errors import StabilityError
from .estimate import reference_method
from .integrators import Integrator
from .integrators import integrator as _integrator
from .linalg import KRYLOV_METHODS, factorise
from .linalg import solve as linear_solve
from .particles import ParticleSet
from .pipeline import Record, Run
from .spectrum import Spectrum, spectrum

__all__ = ["EvolveResult", "discretise", "evolve"]

#: implicit runs without dt or cfl take this many steps
DEFAULT_STEPS = 100
#: explicit runs without dt or cfl step at this fraction of the spectral limit
DEFAULT_CFL = 0.9
#: the spectrum of operators with up to this many equation rows is computed in full
SPECTRUM_DENSE_MAX = 400


@dataclass
class EvolveResult:
    """The solution ``u`` at ``points`` at ``t_end`` (and ``exact`` there when known),
    ``errors`` at ``t_end`` (absolute ``max`` and volume-weighted ``l2``), the output times
    ``t`` and the solution at each (``history``, one row per time, the initial condition
    first), ``dt`` and ``steps``, the ``integrator``, the operator's ``spectrum`` (None with
    ``check=False``), ``times`` per stage, ``warnings``, ``built`` and the ``particles``."""

    points: np.ndarray
    u: np.ndarray
    exact: np.ndarray | None
    errors: dict
    t: np.ndarray
    history: np.ndarray
    dt: float
    steps: int
    integrator: str
    spectrum: Spectrum | None
    times: dict
    warnings: list
    built: list[Record]
    particles: ParticleSet


@dataclass(frozen=True)
class SemiDiscrete:
    """``du_E/dt = (S u)_E + f_E(t)`` at the equation rows E, ``(S u)_B = g_B(t)`` at the
    boundary rows B: the system stage's product."""

    S: sp.csr_array
    equations: np.ndarray
    boundary: np.ndarray
    #: f at the particles at time t (zero off the equation rows)
    source: Callable[[float], np.ndarray]
    #: g at the particles at time t (zero off the boundary rows)
    values: Callable[[float], np.ndarray]
    #: whether only Dirichlet rows hold the boundary (then u_B = g_B directly)
    dirichlet_only: bool
    #: the sparse LU's column ordering for systems with S's pattern
    ordering: object
    #: the plan and the particles it was built from
    plan: Plan
    particles: ParticleSet


def semi_discrete(p: Plan, placed: Placed, ops) -> tuple[SemiDiscrete, list[Record]]:
    """The system stage: S from the operators and the boundary rows, and f(t), g(t)."""
    prob, ps = p.problem, placed.particles
    n = len(ps.points)
    rows = ops.rows
    S, _ = bc.system(n, ops.equations, ops.equation, rows, ops.neumann, np.zeros(n))
    boundary = np.sort(np.concatenate([rows.dirichlet, rows.neumann]))
    nodes = ps.boundary_nodes(prob.parts)
    eq_points = ps.points[ops.equations]

    def source_at(t: float) -> np.ndarray:
        f = np.zeros(n)
        f[ops.equations] = bc.evaluate(prob.rhs, eq_points, "rhs", t)
        return f

    steady_source = None if bc.takes_time(prob.rhs) else source_at(0.0)

    def source(t: float) -> np.ndarray:
        return source_at(t) if steady_source is None else steady_source

    timed = any(bc.takes_time(c.value) for c in prob.boundary.values())
    fixed = np.zeros(n)
    fixed[rows.dirichlet], fixed[rows.neumann] = rows.dirichlet_values, rows.neumann_values

    def values(t: float) -> np.ndarray:
        if not timed:
            return fixed
        r = bc.boundary_rows(ps.points, nodes, prob.boundary, t)
        g = np.zeros(n)
        g[r.dirichlet], g[r.neumann] = r.dirichlet_values, r.neumann_values
        return g

    ordering, _ = _column_ordering(ps.points, p.reach, ps.spacing)
    semi = SemiDiscrete(S, ops.equations, boundary, source, values, len(rows.neumann) == 0, ordering, p, ps)
    details = {
        "equation_rows": len(ops.equations),
        "boundary_rows": len(boundary),
        "time_dependent": {"rhs": bc.takes_time(prob.rhs), "boundary": timed},
    }
    text = f"semi-discrete system: {len(ops.equations)} equation rows, {len(boundary)} boundary rows"
    return semi, [Record("system", details, text)]


def discretise(problem: Problem, method: Method, particles: ParticleSet | None = None) -> tuple[SemiDiscrete, Run]:
    """The stages up to the system (plan, particles, neighbours, operators, system) of a
    time-dependent problem, with the run that timed them: the semi-discrete operator that
    :func:`sphkit.spectrum` analyses (``spectrum(semi.S, constraints=semi.boundary)``)."""
    run = Run()
    p = run.stage("plan", plan, problem, method, particles, steady=False)
    placed = run.stage("particles", place_particles, p, particles)
    asm = run.stage("neighbours", find_neighbours, p, placed)
    ops = run.stage("operators", assemble_operators, p, placed, asm, 0.0)
    semi = run.stage("system", semi_discrete, p, placed, ops)
    return semi, run


def choose_step(
    semi: SemiDiscrete, method: Integrator, t_end: float, dt: float | None, cfl: float | None, check: bool
) -> tuple[tuple[float, int, Spectrum | None, list[str]], list[Record]]:
    """The spectrum stage: the operator's eigenvalues (with ``check`` or ``cfl``), its growing
    modes, the explicit limit, and the step: ``dt``, ``cfl`` times the limit, or the default."""
    warnings: list[str] = []
    spec = None
    limit = math.inf
    details: dict = {}
    if check or cfl is not None or (dt is None and not method.implicit):
        spec = spectrum(semi.S, constraints=semi.boundary, dense_max=SPECTRUM_DENSE_MAX)
        reference = "forward_euler" if method.implicit else method.name
        limit = spec.stable_dt(reference)
        details = {
            "method": spec.method,
            "complete": spec.complete,
            "rightmost": [spec.rightmost.real, spec.rightmost.imag],
            "radius": spec.radius,
            "growing": len(spec.growing),
            "stable_dt": {name: spec.stable_dt(name) for name in ("forward_euler", "ssp_rk3", "rk4")},
        }
        if len(spec.growing):
            lam = spec.growing[0]
            warnings.append(
                f"the operator has {len(spec.growing)} growing mode(s), the rightmost at {lam.real:.4g}"
                f"{lam.imag:+.3g}i: any time integration amplifies it like exp({lam.real:.3g} t); it is spurious for a "
                "diffusion operator: use damping 'residual' (or 'auto', the default, which damps time-dependent problems), "
                "or a kernel, degree and h whose lattice symbol is <= 0 (sphkit.stencil_symbol)"
            )
    if dt is None:
        if cfl is None and method.implicit:
            dt = t_end / DEFAULT_STEPS
        else:
            dt = (DEFAULT_CFL if cfl is None else cfl) * limit
            if not math.isfinite(dt) or dt <= 0:
                raise StabilityError(
                    f"no stable explicit step for {method.name}: the spectrum's largest stable step is {limit:.3g}; "
                    "give dt, or use an implicit integrator (backward_euler, crank_nicolson, bdf2)",
                    limit,
                )
    steps = max(1, math.ceil(t_end / dt - 1e-9))
    dt = t_end / steps
    if not method.implicit and check and dt > limit * (1 + 1e-9):
        raise StabilityError(
            f"dt = {dt:.4g} exceeds the largest stable step of {method.name}, {limit:.4g} (from the operator's "
            f"spectral radius {spec.radius:.4g}): the run would blow up; use dt <= {limit:.4g} (cfl <= 1), an implicit "
            "integrator, or check=False to run anyway",
            limit,
        )
    details.update(dt=dt, steps=steps, limit=limit)
    text = f"time step: dt = {dt:.4g} ({steps} steps)" + (
        f"; explicit limit {limit:.4g} (spectrum: {spec.method}, radius {spec.radius:.4g})" if spec else ""
    )
    return (dt, steps, spec, warnings), [Record("spectrum", details, text)]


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
    rows scaled to a largest entry of 1, factorised once per gamma dt (or solved by a Krylov
    method each step when the method names one)."""

    def __init__(self, semi: SemiDiscrete, method: Method):
        self.semi, self.method = semi, method
        self.factors: dict[float, tuple[object, np.ndarray]] = {}
        self.mask = np.zeros(semi.S.shape[0])
        self.mask[semi.equations] = 1.0

    def solve(self, gamma_dt: float, rhs: np.ndarray) -> np.ndarray:
        if gamma_dt not in self.factors:
            E = sp.diags_array(self.mask)
            M = sp.csr_array(E - gamma_dt * (E @ self.semi.S) + (sp.eye_array(len(self.mask)) - E) @ self.semi.S)
            scale = 1 / abs(M).max(axis=1).toarray().ravel()
            M = sp.csr_array(sp.diags_array(scale) @ M)
            if self.method.solver in KRYLOV_METHODS:
                self.factors[gamma_dt] = (M, scale)
            else:
                order = self.semi.ordering() if callable(self.semi.ordering) else self.semi.ordering
                self.factors[gamma_dt] = (factorise(M, ordering=order), scale)
        solver, scale = self.factors[gamma_dt]
        if isinstance(solver, sp.csr_array):
            m = self.method
            return linear_solve(solver, scale * rhs, method=m.solver, preconditioner=m.preconditioner, rtol=m.rtol).u
        return solver.solve(scale * rhs)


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


def integrate(
    semi: SemiDiscrete, method: Integrator, u0: np.ndarray, dt: float, steps: int, keep: np.ndarray
) -> tuple[tuple[np.ndarray, np.ndarray], list[Record]]:
    """The integrate stage: `steps` steps of `dt` from u0 (its boundary values set from the
    boundary rows at t = 0), keeping the solution after the steps listed in `keep`."""
    bnd = _Boundary(semi)
    u = bnd.project(u0.copy(), 0.0)
    system = _Implicit(semi, semi.plan.method) if method.implicit else None
    history = [u.copy()]
    previous = None
    wanted = set(int(s) for s in keep)
    for step in range(steps):
        t = step * dt
        with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is caught below, with its step
            if method.implicit:
                u, previous = _implicit_step(semi, system, method.name, u, previous, t, dt), u
            else:
                u = _explicit_step(semi, bnd, method.name, u, t, dt)
        if not np.all(np.isfinite(u)):
            raise StabilityError(
                f"the solution became non-finite at step {step + 1} (t = {t + dt:.4g}) with {method.name}, dt = {dt:.4g}: "
                "the step is above the explicit limit or the operator has a growing mode (see the spectrum stage)",
                float("nan"),
            )
        if step + 1 in wanted:
            history.append(u.copy())
    factorisations = 0 if system is None else len(system.factors)
    details = {"integrator": method.name, "steps": steps, "dt": dt, "factorisations": factorisations}
    text = f"integrate: {method.name}, {steps} steps of {dt:.4g}" + (
        f", {factorisations} factorisation(s) reused" if factorisations else ""
    )
    return (u, np.array(history)), [Record("integrate", details, text)]


def _estimate_run(problem, p: Plan, ps: ParticleSet, u, t_end, dt, cfl, scheme) -> tuple[dict, list[Record]]:
    """The estimate stage: a reference run (two degrees higher, half the step) on the same
    particles, and the difference at t_end."""
    ref = reference_method(p.method, p.kernel)
    if scheme.implicit:
        high = evolve(problem, ref, t_end, dt=dt / 2, integrator=scheme.name, check=False, particles=ps, estimate=False)
    else:
        high = evolve(problem, ref, t_end, cfl=cfl or DEFAULT_CFL, integrator=scheme.name, particles=ps, estimate=False)
    largest, l2 = norms(u - high.u, ps.volumes)
    entries = {"estimate": largest, "estimate_l2": l2}
    details = {"method": f"difference to degree {ref.degree}, dt {high.dt:.4g}", "degree": ref.degree, "dt": high.dt}
    text = f"estimate: difference to degree {ref.degree} at dt = {high.dt:.4g}, {entries['estimate']:.2e}"
    return entries, [Record("estimate", details, text)]


def _time(value, name: str, positive: bool = True) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


def evolve(
    problem: Problem,
    method: Method,
    t_end: float,
    *,
    dt: float | None = None,
    cfl: float | None = None,
    integrator: str = "bdf2",
    outputs=None,
    check: bool = True,
    particles: ParticleSet | None = None,
    estimate="auto",
) -> EvolveResult:
    """Integrate `problem` (with ``initial``) from t = 0 to `t_end` with `method`'s particles
    and operators and the ``integrator`` (one of
    :data:`sphkit.integrators.INTEGRATORS`); see the module docs for dt, cfl, outputs and
    check. ``estimate`` (True, False, or "auto": when there is no exact solution) adds the
    error estimate at ``t_end``: the difference to a run two degrees higher on the same
    particles with half the step (for an explicit integrator, at the same fraction of its own
    limit), ``errors["estimate"]`` (and ``"effectivity"`` with an exact solution).
    Raises ValueError/TypeError for bad input and :class:`sphkit.StabilityError` for
    an explicit step above the limit or a run that blows up."""
    t_end = _time(t_end, "t_end")
    dt, cfl = _time(dt, "dt"), _time(cfl, "cfl")
    if dt is not None and cfl is not None:
        raise ValueError("give dt or cfl, not both")
    scheme = _integrator(integrator)
    if problem.initial is None:
        raise ValueError("problem.initial (u at t = 0) is required for a time-dependent problem")
    if method.boundary != "rows":
        raise ValueError("evolve needs boundary 'rows' (ghost values would have to follow g(t) at every stage)")
    if not isinstance(check, bool):
        raise TypeError(f"check must be a bool, got {type(check).__name__}")
    out_times = np.array([t_end] if outputs is None else np.atleast_1d(np.asarray(outputs, dtype=float)))
    if out_times.ndim != 1 or not np.all(np.isfinite(out_times)) or np.any((out_times <= 0) | (out_times > t_end)):
        raise ValueError(f"outputs must be times in (0, t_end = {t_end:g}], got {outputs!r}")
    semi, run = discretise(problem, method, particles)
    dt, steps, spec, step_warnings = run.stage("spectrum", choose_step, semi, scheme, t_end, dt, cfl, check)
    keep = np.unique(np.clip(np.rint(out_times / dt).astype(np.int64), 1, steps))
    ps = semi.particles
    u0 = bc.evaluate(problem.initial, ps.points, "initial", 0.0)
    u, history = run.stage("integrate", integrate, semi, scheme, u0, dt, steps, keep)
    exact = None if problem.exact is None else bc.evaluate(problem.exact, ps.points, "exact", t_end)
    errors = errors_against(u, exact, ps.volumes)
    if estimate not in (True, False, "auto"):
        raise ValueError(f"estimate must be True, False or 'auto', got {estimate!r}")
    if estimate is True or (estimate == "auto" and exact is None):
        entries = run.stage("estimate", _estimate_run, problem, semi.plan, ps, u, t_end, dt, cfl, scheme)
        errors.update(entries)
        if exact is not None:
            errors["effectivity"] = entries["estimate"] / errors["max"] if errors["max"] > 0 else math.inf
    return EvolveResult(
        points=ps.points,
        u=u,
        exact=exact,
        errors=errors,
        t=np.concatenate([[0.0], keep * dt]),
        history=history,
        dt=dt,
        steps=steps,
        integrator=scheme.name,
        spectrum=spec,
        times=run.finish(),
        warnings=[*semi.plan.warnings, *step_warnings],
        built=run.built,
        particles=ps,
    )
