"""A posteriori error estimates: how far a solve is from the exact solution, without it.

The estimate of a corrected solve of degree p is the difference to a solve of degree p + 2 on
the same particles (``errors["estimate"]``: its max over the particles; ``"estimate_l2"``, its
volume-weighted l2): the higher degree converges two orders faster, so the difference is the
lower solve's error to leading order. A solve of another form (Brookshaw, direct) is compared
with the corrected degree-3 solve. The higher solve uses h = max(h, the sweep's rule for its
degree) so that its fits have the neighbours they need.

An estimate is only as good as the higher solve, and blind to what both share: with ghost
walls (second order at the walls whatever the degree) it warns that it may be far too low. A third solve, of degree p - 2, checks that
the sequence converges: where ``|u_p - u_{p+2}|`` is not well below ``|u_{p-2} - u_p|`` (above
:data:`CONVERGING`) the particles do not resolve the solution (a layer, a singularity, the
round-off floor) and the result carries a warning that the estimate may be too low.

Both solves see the right-hand side only at the particles: where it changes faster than they
can follow (u = exp(-x/0.001) from its u'' at a spacing of 0.01), the two agree closely and are
both far off (an estimate 200 times too low). :func:`unresolved_rhs` looks for that: linear
interpolation between each particle and its nearest neighbour missing the right-hand side at
their midpoint by more than :data:`UNRESOLVED_DATA` of its largest value, and the result
warns.

With ``exact`` the result also gives ``errors["effectivity"]``: estimate / true max error (1 is
exact; the goal is within [1/3, 3]).

The solves to a tolerance (:mod:`sphkit.adapt`) estimate more cheaply, from a sequence of
particle sets at one degree (:func:`richardson`): a finer solve u_f against the coarser u_c
interpolated onto its particles, d = u_f - I u_c, is (r^q - 1) times u_f's error to leading
order, where r is the ratio of the spacings and q the order of convergence
(:func:`observed_order` measures it from two such differences).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.optimize import brentq
from scipy.spatial import cKDTree

from . import boundary as bc
from .damping import WIDEN, WIDENINGS
from .errors import ConvergenceError, InsufficientNeighboursError
from .operators import DEGREES, Assembly, reach_dx_for_degree, widen_until_fit
from .pipeline import BvpResult, Record
from .pipeline.compose import solve_once
from .pipeline.norms import norms

#: degrees added for the reference solve
STEP = 2
#: the right-hand side at a midpoint between nearest neighbours off the mean of their two values
#: by more than this fraction of its largest value: the particles do not resolve it (resolved
#: data misses by h^2 f'' / 8, 1e-3 for exp(-x/0.1) at a spacing of 0.01; the exp(-x/0.001) of
#: the module docs by 0.49)
UNRESOLVED_DATA = 0.25
#: ``|u_p - u_{p+2}|`` / ``|u_{p-2} - u_p|`` above this: the degrees do not converge, the estimate is suspect
CONVERGING = 0.5


def richardson(fine, coarse, kernel, degree: int) -> tuple[float, float, float]:
    """The Richardson difference of the solve `fine` from the coarser solve `coarse` (two
    :class:`~sphkit.bvp.BvpResult` of one problem): the max and l2 norms over the coarse
    particles of I u_f - u_c (I: `fine` interpolated onto them by the degree-`degree`
    reproducing fit over its own h, whose error is two orders below the solves'), and r, the
    ratio of their spacings. At order q, u_f's error is about the difference over r^q - 1.

    The comparison sits at the coarse particles, where the coarser solution lives: the other
    way round, the coarse interpolant's own error entered the difference (on the disc of
    :mod:`sphkit.studies.effectivity` it came out 5x below the difference of the two solves' max
    errors, on jittered particles 2x; here it is within 8% of it on the 11 cases compared), and
    a fit at every fine particle cost twice as much. Where a coarse particle's
    fine neighbours do not determine the fit (at 3D edges and corners), h widens at it and at
    every particle with fewer neighbours than the median, by :data:`sphkit.damping.WIDEN` as
    the damping's fits do, until the fit holds."""
    src = fine.particles
    fits = []

    def fit(h):
        fits.append(Assembly(coarse.points, None, kernel, h, sources=src.points, source_volumes=src.volumes))
        return fits[-1].reproducing(value=1.0, degree=degree)

    def short(exc, h):
        # the named particle, and every one with fewer neighbours than most (near walls, edges, corners)
        counts = fits[-1].neighbour_counts()
        rows = counts < np.median(counts)
        rows[exc.particle] = True
        return rows

    # one length until a particle needs more (a varying h costs more)
    interpolation = widen_until_fit(fit, smoothing_length(fine), short, widen=WIDEN, widenings=WIDENINGS)
    if interpolation is None:
        raise InsufficientNeighboursError(
            f"the Richardson estimate's degree-{degree} fit of the finer solve lacks neighbours at some particles "
            f"even at {WIDEN**WIDENINGS:.3g} times its h; lower the degree"
        )
    largest, l2 = norms(interpolation @ fine.u - coarse.u, coarse.particles.volumes)
    return largest, l2, coarse.particles.spacing / src.spacing


def smoothing_length(result) -> float:
    """The smoothing length (a length) `result` was solved with, from its plan's record."""
    plan = next(r for r in result.built if r.stage == "plan")
    return plan.details["h"]


def observed_order(previous: float, latest: float, r_previous: float, r_latest: float) -> float:
    """The order q at which two successive Richardson differences (max norms `previous` and
    `latest`, at spacing ratios `r_previous` and `r_latest`) agree: previous / latest =
    r_latest^q (r_previous^q - 1) / (r_latest^q - 1), solved on [1/20, 20]; an end of that
    range when the differences fall slower or faster (and for zero differences)."""
    lo, hi = 0.05, 20.0
    if not (previous > 0 and latest > 0):
        return hi if latest == 0 else lo
    target = math.log(previous / latest)

    def excess(q: float) -> float:
        return (
            q * math.log(r_latest)
            + math.log(math.expm1(q * math.log(r_previous)))
            - math.log(math.expm1(q * math.log(r_latest)))
            - target
        )

    if excess(lo) >= 0:
        return lo
    if excess(hi) <= 0:
        return hi
    return float(brentq(excess, lo, hi, xtol=1e-12))


def reference_method(method, kernel):
    """The method of the reference solve: degree + STEP (corrected; degree 3 for the pairwise
    forms), hdx at least the sweep's rule for that degree
    (:func:`sphkit.operators.reach_dx_for_degree`), and no estimate of its own."""
    degree = min(method.degree + STEP, DEGREES[-1]) if method.form == "corrected" else 3
    hdx = max(method.resolved_hdx(kernel.support), reach_dx_for_degree(degree) / kernel.support)
    return replace(method, form="corrected", degree=degree, hdx=hdx, damping="auto")


def lower_method(method, kernel):
    """The method of the convergence check: degree - STEP (at least 2), or None when the
    method is already at degree 2 or is not corrected."""
    if method.form != "corrected" or method.degree - STEP < 2:
        return None
    return replace(method, degree=method.degree - STEP, hdx=method.resolved_hdx(kernel.support))


def companion_solve(problem, method, particles, role: str) -> BvpResult:
    """One of the estimate's own solves (`role`: its reference or its convergence check), whose
    ConvergenceError says that it came from there, at which degree and h, and what to change:
    the caller asked for one solve and may not know of this one."""
    try:
        return solve_once(problem, method, particles)
    except ConvergenceError as exc:
        raise companion_failure(exc, method, role) from exc


def companion_failure(exc: ConvergenceError, method, role: str) -> ConvergenceError:
    """The ConvergenceError of a companion solve (`role`, with `method`) that raised `exc`."""
    return ConvergenceError(
        f"the error estimate's companion solve ({role}: degree {method.degree} at hdx = {method.hdx:.3g}, "
        f"solver {method.solver!r}) did not converge: {exc}. The solve asked for finished; pass estimate=False "
        "(or give an exact solution) to skip the estimate, or choose a solver that converges at the higher "
        "degree: solver='auto' or a factorisation such as 'sparse_lu'",
        exc.iterations,
        exc.relative_residual,
    )


def unresolved_rhs(problem, points: np.ndarray, queries: int | None = None) -> str:
    """The warning for a right-hand side the particles at `points` do not resolve (see
    :data:`UNRESOLVED_DATA`), or "" (also for a constant one, and one not finite at a midpoint,
    which the solve itself would refuse): between each of the first `queries` particles (all
    when None) and its nearest neighbour among all of them."""
    if not callable(problem.rhs) or len(points) < 2:
        return ""
    mine = points if queries is None else points[:queries]
    _, pair = cKDTree(points).query(mine, k=2)
    other = pair[:, 1]
    try:
        f = bc.evaluate(problem.rhs, mine, "rhs")
        middle = bc.evaluate(problem.rhs, (mine + points[other]) / 2, "rhs")
        # a neighbour among the queries has its value already
        f_other = f[other] if queries is None else bc.evaluate(problem.rhs, points[other], "rhs")
    except ValueError:
        return ""
    scale = float(np.abs(f).max())
    if not scale > 0:
        return ""
    miss = np.abs(middle - (f + f_other) / 2) / scale
    k = int(np.argmax(miss))
    if not miss[k] > UNRESOLVED_DATA:
        return ""
    a, b = np.round(mine[k], 6).tolist(), np.round(points[other[k]], 6).tolist()
    return (
        f"the error estimate may be too low: the particles do not resolve the right-hand side (between the "
        f"neighbours at {a} and {b} it is {middle[k]:.3g} midway, {miss[k]:.0%} of its largest value off the mean "
        "of their values), and the solves the estimate compares see it only at the particles; refine n or the "
        "spacing there"
    )


def not_converging(estimate: float, previous: float, scale: float, low, method, ref) -> list[str]:
    """The warning for degrees that do not converge (see :data:`CONVERGING`): the solutions of
    the `low`, `method` and `ref` methods differ by `previous` and then `estimate` (max norms),
    for a solution of size `scale`; none at the round-off floor."""
    ratio = estimate / previous if previous > 0 else math.inf
    if not ratio > CONVERGING or estimate <= 1e-12 * max(scale, 1e-300):
        return []
    return [
        f"the error estimate may be too low: the solutions of degree {low.degree}, {method.degree} and "
        f"{ref.degree} differ by {previous:.2g} and then {estimate:.2g} (not converging: the "
        "particles do not resolve the solution, a layer or a singularity); refine n or the spacing"
    ]


def estimate_stage(
    problem, method, kernel, particles, u: np.ndarray
) -> tuple[tuple[dict, list[str], BvpResult], list[Record]]:
    """The estimate stage: a boundary value solve (without an estimate of its own) at the
    reference degree on the same particles and, for the check, one at the lower degree;
    returns (the estimate entries, the warnings, the reference solve's result) and the
    record."""
    ref = reference_method(method, kernel)
    high = companion_solve(problem, ref, particles, "reference")
    largest, l2 = norms(u - high.u, particles.volumes)
    entries = {"estimate": largest, "estimate_l2": l2}
    warnings: list[str] = []
    if method.boundary == "ghost":
        warnings.append(
            "the error estimate does not see the ghost treatment's own error (second order at the walls, the same for "
            "every degree): it may be far too low; use boundary 'rows' for an estimate that covers the walls"
        )
    details = {
        "estimator": f"difference to degree {ref.degree}",
        "degree": ref.degree,
        "hdx": ref.hdx,
    }
    unresolved = unresolved_rhs(problem, particles.points)
    if unresolved:
        warnings.append(unresolved)
    low_method = lower_method(method, kernel)
    if low_method is not None:
        low = companion_solve(problem, low_method, particles, "convergence check")
        previous = float(np.abs(low.u - u).max())
        ratio = entries["estimate"] / previous if previous > 0 else math.inf
        details.update(check_degree=low_method.degree, contraction=ratio)
        warnings += not_converging(entries["estimate"], previous, float(np.abs(u).max()), low_method, method, ref)
    text = f"estimate: difference to degree {ref.degree} at hdx = {ref.hdx:.3g}, {entries['estimate']:.2e}"
    return (entries, warnings, high), [Record("estimate", details, text)]
