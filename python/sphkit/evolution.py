"""Time-dependent problems: ``u_t = a lap u + b . grad u + c u + f(x, t)`` (1D: ``a u'' + b u' +
...``) from ``u(x, 0) = initial``, with boundary conditions that may depend on t.

:func:`evolve` runs the first stages of a boundary value solve (:mod:`sphkit.pipeline`: plan,
particles, neighbours, operators) and then its own:

==============  ==========================================================================
stage           what it does
==============  ==========================================================================
``system``      :func:`~sphkit.pipeline.system.semi_discrete`: the matrix S whose equation rows are the operator and
                whose boundary rows are the boundary conditions (as in the boundary value
                system), and the functions f(t) and g(t) at the particles
``spectrum``    :func:`~sphkit.pipeline.step.choose_step`: the eigenvalues of the operator the integration steps
                (:func:`sphkit.spectrum` on S with the boundary rows as constraints), the
                growing modes and the largest stable explicit step; the time step
``integrate``   :func:`~sphkit.pipeline.integrate.integrate`: the steps of the integrator (:mod:`sphkit.integrators`)
==============  ==========================================================================

The problem's ``rhs`` is f (so a steady state solves the boundary value problem with rhs -f),
``initial`` is u(x, 0), and ``rhs``, boundary values and ``exact`` may be functions of the
points and the time, ``f(points, t)`` (:func:`sphkit.boundary.takes_time`); errors are those at
``t_end``. An ``exact`` that is the same at t = 0 and ``t_end`` (a function of the points alone,
or one that ignores t) while the solution changes is warned about
(:func:`time_independent_exact`, a :class:`sphkit.SphkitWarning`): the errors would compare
against a time-independent function. The boundary treatment must be "rows".

Time steps: ``dt``, or ``cfl``, a fraction of the largest stable step of an explicit
integrator (for an implicit one, of forward Euler's); by default 0.9 of the limit for the
explicit integrators and ``t_end / 100`` for the implicit ones. The step is shortened so
that a whole number of steps ends at ``t_end``, and outputs are kept at the steps nearest the
requested ``outputs`` times (``EvolveResult.t`` says which). An explicit step above the
spectral limit raises :class:`sphkit.StabilityError` before the first step (pass
``check=False`` to run anyway); a run that produces non-finite values raises it at that step.

``check`` decides the spectrum stage: ``"auto"`` (the default) computes the operator's
spectrum where it decides something or costs little: for an explicit integrator (its limit
and growing modes), for an implicit one without residual damping (growing modes), and in
full up to :data:`~sphkit.pipeline.step.SPECTRUM_DENSE_MAX` equation rows. An implicit
integrator takes any step and the damping removes the growing modes, so a larger implicit run
of a damped operator skips the sparse spectrum, which would cost several times the run. True
computes it always, False never.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import boundary as bc
from . import output
from ._validate import real_array
from .distributed.comm import resolve as resolve_communicator
from .estimate import reference_method
from .integrators import Integrator
from .integrators import integrator as _integrator
from .particles import ParticleSet
from .pipeline import Method, Plan, Problem, Record, Run
from .pipeline.integrate import integrate
from .pipeline.neighbours import find_neighbours
from .pipeline.norms import errors_against, norms
from .pipeline.operators import assemble_operators
from .pipeline.particles import place_particles
from .pipeline.plan import plan
from .pipeline.result import issue_warnings, summary
from .pipeline.step import DEFAULT_CFL, MAX_STEPS, SPECTRUM_DENSE_MAX, choose_step
from .pipeline.system import SemiDiscrete, semi_discrete
from .spectra import Spectrum

__all__ = ["EvolveResult", "discretise", "evolve"]

#: a solution that moved by more than this fraction of its size between t = 0 and t_end
#: changes in time: an exact solution the same at both times then does not follow it
CHANGE_FRACTION = 1e-2


@dataclass
class EvolveResult:
    """The solution ``u`` at ``points`` at ``t_end`` (and ``exact`` there when known),
    ``errors`` at ``t_end`` (absolute ``max`` and volume-weighted ``l2``), the output times
    ``t`` and the solution at each (``history``, one row per time, the initial condition
    first; ``exact_history`` the exact solution at those times, when known), ``dt`` and
    ``steps``, the ``integrator``, the operator's ``spectrum`` (None with ``check=False``),
    ``times`` per stage, ``warnings``, ``built`` and the ``particles``. ``print(run)`` shows a
    short summary; :meth:`save` writes the outputs for ParaView."""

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
    exact_history: np.ndarray | None = None

    def save(self, path) -> Path:
        """Write the solution at every output time ``t`` (``history``; with ``exact_history``
        also ``exact`` and ``error``) to `path` as one series ParaView opens with its time
        steps (through meshio, the ``mesh`` extra): ``.pvd`` (the default when `path` has no
        suffix), a collection file referring to one ``.vtu`` per time beside it
        (``<stem>_0000.vtu``, ...), or ``.xdmf``, one file with the time steps. Each step has
        the point data of :meth:`sphkit.BvpResult.save` (:mod:`sphkit.output`). Returns the
        collection's path; ValueError naming `path` for another suffix, ImportError without
        meshio."""
        return output.write_series(path, self.points, self.t, self.history, self.exact_history, self.particles)

    def __str__(self) -> str:
        title = f"time-dependent run: {len(self.points):,} particles, {self.integrator}, {self.steps} steps of {self.dt:.4g}"
        return "\n".join(summary(title, self.built, self.errors, self.times, self.warnings))


def discretise(problem: Problem, method: Method, particles: ParticleSet | None = None) -> tuple[SemiDiscrete, Run]:
    """The stages up to the system (plan, particles, neighbours, operators, system) of a
    time-dependent problem, with the run that timed them: the semi-discrete operator that
    :func:`sphkit.spectrum` analyses (``spectrum(semi.S, constraints=semi.boundary)``)."""
    run = Run()
    p = run.stage("plan", plan, problem, method, particles, steady=False)
    placed = run.stage("particles", place_particles, p, particles, 0.0)
    neighbourhoods = run.stage("neighbours", find_neighbours, p, placed)
    ops = run.stage("operators", assemble_operators, p, placed, neighbourhoods)
    semi = run.stage("system", semi_discrete, p, placed, ops)
    return semi, run


def _estimate_run(
    problem, p: Plan, ps: ParticleSet, u, t_end, dt, cfl, scheme: Integrator
) -> tuple[dict, list[Record]]:
    """The estimate stage: a reference run (two degrees higher, half the step) on the same
    particles, and the difference at t_end."""
    ref = reference_method(p.method, p.kernel)
    # serial, like the run it estimates (the distributed path makes no estimate)
    common: dict[str, Any] = {"integrator": scheme.name, "particles": ps, "estimate": False, "comm": False}
    if scheme.implicit:
        high = evolve(problem, ref, t_end, dt=dt / 2, check=False, **common)
    else:
        high = evolve(problem, ref, t_end, cfl=cfl or DEFAULT_CFL, **common)
    largest, l2 = norms(u - high.u, ps.volumes)
    entries = {"estimate": largest, "estimate_l2": l2}
    details = {"estimator": f"difference to degree {ref.degree}, dt {high.dt:.4g}", "degree": ref.degree, "dt": high.dt}
    text = f"estimate: difference to degree {ref.degree} at dt = {high.dt:.4g}, {entries['estimate']:.2e}"
    return entries, [Record("estimate", details, text)]


def check_estimate_run(problem, p: Plan, ps: ParticleSet | None, t_end: float, dt: float, scheme: Integrator) -> None:
    """Refuse, before the main run, an estimate whose reference run (see :func:`_estimate_run`)
    cannot start: its method (two degrees higher, a wider h) must plan on these particles, and
    an implicit reference's half step must stay within :data:`~sphkit.pipeline.step.MAX_STEPS`."""
    ref = reference_method(p.method, p.kernel)
    what = f"the error estimate's reference run (degree {ref.degree} at hdx = {ref.hdx:.3g}"
    fix = "pass estimate=False (or give an exact solution) to skip it"
    try:
        plan(problem, ref, ps, steady=False)
    except ValueError as exc:
        raise type(exc)(f"{what}) cannot run: {exc}; {fix}") from None
    if scheme.implicit and t_end / (dt / 2) > MAX_STEPS:
        raise ValueError(
            f"{what}, half the step: dt = {dt / 2:.4g}) would take {t_end / (dt / 2):.3g} steps, more than the "
            f"{MAX_STEPS:.0e} a run takes; give dt >= {2 * t_end / MAX_STEPS:.3g}, or {fix}"
        )


def _largest(values: np.ndarray) -> float:
    return float(np.max(values, initial=0.0))


def time_independent_exact(
    problem: Problem, points, u0, u, exact, t_end: float, largest: Callable[[np.ndarray], float] = _largest
) -> list[str]:
    """The warning for an exact solution that is the same at t = 0 and at `t_end` (one that
    takes no time argument, or ignores it) while the solution `u` moved from `u0` by more than
    :data:`CHANGE_FRACTION` of its size: the errors would compare against a time-independent
    function. `exact` is its value at `t_end`; an empty list when there is nothing to warn of.
    `largest` is the largest of some values (over every rank, in a distributed run)."""
    if exact is None:
        return []
    takes = bc.takes_time(problem.exact)
    start = bc.evaluate(problem.exact, points, "exact", 0.0) if takes else exact
    if largest(np.abs(start - exact)) > 1e-12 * largest(np.abs(exact)):
        return []
    size = max(largest(np.abs(u0)), largest(np.abs(u)))
    change = largest(np.abs(u - u0))
    if not change > CHANGE_FRACTION * size:
        return []
    why = "takes no time argument" if not takes else f"gives the same values at t = 0 and at t_end = {t_end:g}"
    return [
        f"the exact solution {why}, while the solution changed by {change:.3g} (max, {change / size:.0%} of its "
        "size) between them: the errors at t_end compare against a time-independent function; if the exact "
        "solution depends on time, give it as exact(points, t)"
    ]


def _time(value, name: str, positive: bool = True) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


@dataclass(frozen=True)
class Arguments:
    """The checked arguments of :func:`evolve`: `t_end`, `dt` and `cfl` (None when not
    given), the integrator, the output times, the progress callback (None for none) and
    `check`."""

    t_end: float
    dt: float | None
    cfl: float | None
    scheme: Integrator
    outputs: np.ndarray
    progress: Callable[[int, int, float], object] | None
    check: bool | str


def checked_arguments(problem: Problem, method, t_end, dt, cfl, integrator, outputs, check, progress) -> Arguments:
    """:func:`evolve`'s arguments checked, for the serial and the distributed run alike:
    TypeError or ValueError naming the first that is wrong."""
    if not isinstance(method, Method):
        raise TypeError(f"method must be a sphkit.Method, got {type(method).__name__}")
    end = _time(t_end, "t_end")
    assert end is not None  # _time refuses None only where it is optional
    dt, cfl = _time(dt, "dt"), _time(cfl, "cfl")
    if dt is not None and cfl is not None:
        raise ValueError("give dt or cfl, not both")
    scheme = _integrator(integrator)
    if problem.initial is None:
        raise ValueError("problem.initial (u at t = 0) is required for a time-dependent problem")
    if method.boundary != "rows":
        raise ValueError("evolve needs boundary 'rows' (ghost values would have to follow g(t) at every stage)")
    if not (isinstance(check, bool) or check == "auto"):
        raise TypeError(f"check must be True, False or 'auto', got {check!r}")
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise TypeError(f"progress must be True, False, None or a callable, got {type(progress).__name__}")
    report = _printed_progress() if progress is True else (progress or None)
    out_times = np.array([end] if outputs is None else np.atleast_1d(real_array(outputs, "outputs")))
    if out_times.ndim != 1 or not np.all(np.isfinite(out_times)) or np.any((out_times <= 0) | (out_times > end)):
        raise ValueError(f"outputs must be times in (0, t_end = {end:g}], got {outputs!r}")
    return Arguments(end, dt, cfl, scheme, out_times, report, check)


def kept_steps(outputs: np.ndarray, dt: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The steps after which the solution is kept (those nearest the `outputs` times) and the
    output times they give, t = 0 first."""
    keep = np.unique(np.clip(np.rint(outputs / dt).astype(np.int64), 1, steps))
    return keep, np.concatenate([[0.0], keep * dt])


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
) -> EvolveResult:
    """Integrate `problem` (with ``initial``) from t = 0 to `t_end` with `method`'s particles
    and operators and the ``integrator`` (one of
    :data:`sphkit.integrators.INTEGRATORS`); see the module docs for dt, cfl, outputs and
    check. ``estimate`` (True, False, or "auto": when there is no exact solution) adds the
    error estimate at ``t_end``: the difference to a run two degrees higher on the same
    particles with half the step (for an explicit integrator, at the same fraction of its own
    limit), ``errors["estimate"]`` (and ``"effectivity"`` with an exact solution).
    ``progress``: True prints the step, the time reached and the time left to stderr every
    few seconds of a long integration; a callable is called as ``progress(step, steps, t)``
    instead; None (the default) or False for neither. Ctrl-C ends the run with
    KeyboardInterrupt. ``comm`` (an mpi4py communicator) runs over its ranks with PETSc
    (:func:`sphkit.distributed.evolve`, the ``mpi`` extra); a process started by an MPI
    launcher uses ``MPI.COMM_WORLD`` without it, and ``comm=False`` keeps it serial (the
    error estimate runs there too). Raises
    ValueError/TypeError for bad input and :class:`sphkit.StabilityError` for an explicit
    step above the limit or a run that blows up."""
    method = Method() if method is None else method
    comm, _ = resolve_communicator(comm)
    if comm is not None:
        from .distributed import evolve as distributed_evolve

        given = {"dt": dt, "cfl": cfl, "integrator": integrator, "outputs": outputs, "check": check}
        return distributed_evolve(
            problem, method, t_end, **given, particles=particles, estimate=estimate, progress=progress, comm=comm
        )
    a = checked_arguments(problem, method, t_end, dt, cfl, integrator, outputs, check, progress)
    t_end, dt, cfl, scheme, out_times, report = a.t_end, a.dt, a.cfl, a.scheme, a.outputs, a.progress
    if estimate not in (True, False, "auto"):
        raise ValueError(f"estimate must be True, False or 'auto', got {estimate!r}")
    estimating = estimate is True or (estimate == "auto" and problem.exact is None)
    semi, run = discretise(problem, method, particles)
    # "auto": a sparse spectrum decides nothing for an implicit step on a damped operator
    large = len(semi.equations) > SPECTRUM_DENSE_MAX
    spectrum_wanted = (
        check if isinstance(check, bool) else not (scheme.implicit and semi.plan.damping == "residual" and large)
    )
    dt, steps, spec, step_warnings = run.stage("spectrum", choose_step, semi, scheme, t_end, dt, cfl, spectrum_wanted)
    if estimating:  # before the main run, not after it
        check_estimate_run(problem, semi.plan, semi.particles, t_end, dt, scheme)
    keep, t = kept_steps(out_times, dt, steps)
    ps = semi.particles
    u0 = bc.evaluate(problem.initial, ps.points, "initial", 0.0)
    u, history = run.stage("integrate", integrate, semi, scheme, u0, dt, steps, keep, report)
    exact = None if problem.exact is None else bc.evaluate(problem.exact, ps.points, "exact", t_end)
    exact_history = None
    if problem.exact is not None:
        exact_history = np.array([bc.evaluate(problem.exact, ps.points, "exact", float(tk)) for tk in t])
    errors = errors_against(u, exact, ps.volumes)
    exact_warnings = time_independent_exact(problem, ps.points, u0, u, exact, t_end)
    if estimating:
        entries = run.stage("estimate", _estimate_run, problem, semi.plan, ps, u, t_end, dt, cfl, scheme)
        errors.update(entries)
        if exact is not None:
            errors["effectivity"] = entries["estimate"] / errors["max"] if errors["max"] > 0 else math.inf
    return issue_warnings(
        EvolveResult(
            points=ps.points,
            u=u,
            exact=exact,
            errors=errors,
            t=t,
            history=history,
            dt=dt,
            steps=steps,
            integrator=scheme.name,
            spectrum=spec,
            times=run.finish(),
            warnings=[*semi.plan.warnings, *step_warnings, *exact_warnings],
            built=run.built,
            particles=ps,
            exact_history=exact_history,
        )
    )


def _printed_progress():
    """A progress callback printing one line to stderr per call: the step, t, the elapsed time
    and the time left at the rate so far."""
    started = time.perf_counter()

    def report(step: int, steps: int, t: float) -> None:
        elapsed = time.perf_counter() - started
        left = elapsed * (steps - step) / step
        print(
            f"evolve: step {step} of {steps}, t = {t:.4g}, {elapsed:.1f} s, about {left:.0f} s left",
            file=sys.stderr,
            flush=True,
        )

    return report
