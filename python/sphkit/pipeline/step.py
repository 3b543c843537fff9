"""The spectrum stage of a time-dependent run: the operator's eigenvalues where the step needs
them (growing modes, the explicit limit), and the time step."""

from __future__ import annotations

import math
from collections.abc import Callable

from ..errors import StabilityError
from ..integrators import Integrator
from ..spectra import Spectrum, spectrum
from .run import Record
from .system import SemiDiscrete

#: implicit runs without dt or cfl take this many steps
DEFAULT_STEPS = 100
#: explicit runs without dt or cfl step at this fraction of the spectral limit
DEFAULT_CFL = 0.9
#: the spectrum of operators with up to this many equation rows is computed in full
SPECTRUM_DENSE_MAX = 400
#: the most steps a run takes: a step count above it is refused before the run starts (a
#: module setting: raise it here for a longer run)
MAX_STEPS = 10_000_000


def choose_step(
    semi: SemiDiscrete,
    integrator: Integrator,
    t_end: float,
    dt: float | None,
    cfl: float | None,
    check: bool,
    spectrum_of: Callable[[SemiDiscrete], Spectrum] | None = None,
) -> tuple[tuple[float, int, Spectrum | None, list[str]], list[Record]]:
    """The spectrum stage: the operator's eigenvalues (with ``check`` or ``cfl``), its growing
    modes, the explicit limit, and the step: ``dt``, ``cfl`` times the limit, or the default.
    `spectrum_of` finds the eigenvalues (:func:`sphkit.spectrum` of ``semi.S`` with the
    boundary rows as constraints by default). Raises ValueError, naming dt or t_end, when the
    run would take more than :data:`MAX_STEPS` steps."""
    warnings: list[str] = []
    spec = None
    limit = math.inf
    details: dict = {}
    if check or cfl is not None or (dt is None and not integrator.implicit):
        if spectrum_of is None:
            spec = spectrum(semi.S, constraints=semi.boundary, dense_max=SPECTRUM_DENSE_MAX)
        else:
            spec = spectrum_of(semi)
        reference = "forward_euler" if integrator.implicit else integrator.name
        limit = spec.stable_dt(reference)
        details = {
            "algorithm": spec.algorithm,
            "complete": spec.complete,
            "rightmost": [spec.rightmost.real, spec.rightmost.imag],
            "radius": spec.radius,
            "growing": len(spec.growing),
            "stable_dt": {name: spec.stable_dt(name) for name in ("forward_euler", "ssp_rk3", "rk4")},
        }
        if not spec.rightmost_found and semi.plan.damping != "residual":
            warnings.append(
                f"the operator's sparse spectrum ({spec.algorithm}) did not find its rightmost eigenvalues, so it "
                "cannot rule out a growing mode: damping 'residual' (the default for time runs) removes them; to see "
                "every eigenvalue, semi, _ = sphkit.evolution.discretise(problem, method) and then "
                "sphkit.spectrum(semi.S, constraints=semi.boundary, dense_max=semi.S.shape[0])"
            )
        if len(spec.growing):
            lam = spec.growing[0]
            warnings.append(
                f"the operator has {len(spec.growing)} growing mode(s), the rightmost at {lam.real:.4g}"
                f"{lam.imag:+.3g}i: any time integration amplifies it like exp({lam.real:.3g} t); it is spurious for a "
                "diffusion operator: use damping 'residual' (or 'auto', the default, which damps time-dependent problems), "
                "or a kernel, degree and h whose lattice symbol is <= 0 (sphkit.stencil_symbol)"
            )
    given = dt is not None
    if dt is None:
        if cfl is None and integrator.implicit:
            dt = t_end / DEFAULT_STEPS
        else:
            dt = (DEFAULT_CFL if cfl is None else cfl) * limit
            if not math.isfinite(dt) or dt <= 0:
                raise StabilityError(
                    f"no stable explicit step for {integrator.name}: the spectrum's largest stable step is {limit:.3g}; "
                    "give dt, or use an implicit integrator (backward_euler, crank_nicolson, bdf2)",
                    limit,
                )
    _check_steps(t_end / dt, t_end, dt, given, cfl, integrator, limit)
    steps = max(1, math.ceil(t_end / dt - 1e-9))
    dt = t_end / steps
    if spec is not None and not integrator.implicit and check and dt > limit * (1 + 1e-9):
        raise StabilityError(
            f"dt = {dt:.4g} exceeds the largest stable step of {integrator.name}, {limit:.4g} (from the operator's "
            f"spectral radius {spec.radius:.4g}): the run would blow up; use dt <= {limit:.4g} (cfl <= 1), an implicit "
            "integrator, or check=False to run anyway",
            limit,
        )
    details.update(dt=dt, steps=steps, limit=limit)
    text = f"time step: dt = {dt:.4g} ({steps} steps)" + (
        f"; explicit limit {limit:.4g} (spectrum: {spec.algorithm}, radius {spec.radius:.4g})" if spec else ""
    )
    return (dt, steps, spec, warnings), [Record("spectrum", details, text)]


def _check_steps(
    count: float, t_end: float, dt: float, given: bool, cfl: float | None, integrator: Integrator, limit: float
) -> None:
    """Refuse a run of more than :data:`MAX_STEPS` steps, saying what to change: dt when it was
    given, else t_end, an implicit integrator or fewer particles (an explicit step is bounded
    by the spectrum)."""
    if count <= MAX_STEPS:
        return
    steps = f"{count:.3g} steps, more than the {MAX_STEPS:.0e} a run takes (sphkit.pipeline.step.MAX_STEPS)"
    if given:
        raise ValueError(
            f"dt = {dt:.4g} over t_end = {t_end:.4g} is {steps}: use dt >= {t_end / MAX_STEPS:.3g}, or a shorter t_end"
        )
    if integrator.implicit:
        raise ValueError(
            f"t_end = {t_end:.4g} at dt = {dt:.4g} is {steps}: give a larger dt (or cfl), or a shorter t_end"
        )
    fraction = DEFAULT_CFL if cfl is None else cfl
    if cfl is not None and cfl * count / MAX_STEPS <= 1:
        raise ValueError(
            f"cfl = {cfl:.4g} (a step of {dt:.4g}) over t_end = {t_end:.4g} is {steps}: use cfl >= "
            f"{cfl * count / MAX_STEPS:.3g}"
        )
    raise ValueError(
        f"t_end = {t_end:.4g} at {integrator.name}'s step {dt:.4g} ({fraction:g} of its stable limit {limit:.4g}, "
        f"from the operator's spectrum: a stiff problem) is {steps}: use t_end <= {MAX_STEPS * dt:.3g}, an implicit "
        "integrator (backward_euler, crank_nicolson, bdf2), which takes any dt, or fewer particles (the explicit "
        "limit shrinks like the spacing squared)"
    )
