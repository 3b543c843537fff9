"""Solves to a requested accuracy: sphkit chooses n, h and degree (``solve_bvp(..., tolerance=)``).

The path follows the paper sweep's error-against-time fronts (``sphkit paper``): the corrected
form, degree 5 for tolerances down to 1e-6 and 7 below, at the sweep's h
(:func:`sphkit.operators.reach_for_degree`). Each attempt solves at degrees p - 2, p and p + 2 on the same
particles (:mod:`sphkit.estimate`), and the answer is the degree p + 2 solve. The stopping test
uses the estimate of degree p, ``|u_p - u_{p+2}|`` (effectivity about 1 for u_p, measured in
:mod:`sphkit.effectivity`), as an upper estimate of the answer's error: the higher degree is
more accurate wherever the degrees converge (the three contract by at least half; an attempt
where they do not is not counted as converged). Extrapolating the contraction one degree
further was measured to underestimate the answer's error about 3 times, so it is not used. The
next n comes from the estimate and the order observed over the attempts so far (degree - 1
before there are two), aiming at half the tolerance and growing by 1.3 to 4 times. The run stops when
the estimate is below the tolerance; when the estimate stops falling (the round-off floor, or an
order below 1) or the next set would pass :data:`MAX_PARTICLES`, it stops, says so in a warning
and returns the best attempt. ``attempts`` lists every configuration tried with its estimate
and time (and true error, when ``exact`` is given).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

from .estimate import CONVERGING, STEP
from .operators import reach_for_degree

#: the most particles an attempt may use
MAX_PARTICLES = 2_000_000
#: the most operator entries an attempt's reference solve may assemble (its stencil reaches
#: reach_for_degree(p + 2) spacings): about 250 MB a matrix, a few GB with its factors and damping
MAX_ENTRIES = 30_000_000
#: the most attempts
MAX_ATTEMPTS = 8
#: aim below the tolerance by this factor
MARGIN = 0.5


def degree_for(tolerance: float) -> int:
    """The corrected degree the path uses for `tolerance`."""
    return 5 if tolerance >= 1e-6 else 7


def _start(dim: int, degree: int) -> int:
    """The first attempt's particles per axis: a few stencils across."""
    return {1: 8 * (degree + 1), 2: 4 * (degree + 1), 3: 2 * (degree + 1)}[dim]


def solve_to_tolerance(problem, tolerance, method=None):
    """Solve `problem` to a max error of `tolerance` (see the module docs); `method` gives the
    kernel, layout and solver (its n, h, form and degree are chosen here, and the boundary
    treatment is boundary rows: the estimate cannot see a ghost wall's error)."""
    from .bvp import Method, solve_bvp

    if isinstance(tolerance, bool) or not isinstance(tolerance, int | float) or not 0 < tolerance < 1:
        raise ValueError(f"tolerance must be a number in (0, 1) (a max error), got {tolerance!r}")
    base = Method() if method is None else method
    kernel_support = _support(base, problem.dim)
    degree = degree_for(tolerance)
    h = reach_for_degree(degree) / kernel_support
    n = _start(problem.dim, degree)
    attempts: list[dict] = []
    results = []
    reason = ""
    started = time.perf_counter()
    for _ in range(MAX_ATTEMPTS):
        m = replace(base, n=n, spacing=None, form="corrected", degree=degree, h=h, boundary="rows")
        t0 = time.perf_counter()
        res = solve_bvp(problem, m, estimate=True)
        # without a lower degree to check against (degree 3) the attempt counts as converging
        contraction = next(r.details.get("contraction", 0.0) for r in res.built if r.stage == "estimate")
        converging = contraction <= CONVERGING
        est = res.errors["estimate"]  # of degree p: an upper estimate of the answer's (degree p + 2)
        row = {"n": n, "degree": degree + STEP, "h": h, "particles": len(res.points), "estimate": est}
        row["time"] = time.perf_counter() - t0
        if res.reference.errors:
            row["error"] = res.reference.errors["max"]
        attempts.append(row)
        results.append(res)
        if est <= tolerance and converging:
            break
        order = degree - 1.0
        if len(attempts) >= 2:
            a, b = attempts[-2], attempts[-1]
            observed = (
                math.log(a["estimate"] / b["estimate"]) / math.log(b["n"] / a["n"]) if b["estimate"] > 0 else order
            )
            if observed < 1.0:
                reason = (
                    f"the estimate stopped falling ({a['estimate']:.2g} at n = {a['n']}, {b['estimate']:.2g} at "
                    f"n = {b['n']}: the round-off floor or an unresolved feature)"
                )
                break
            order = min(observed, order + 1)
        factor = (est / (MARGIN * tolerance)) ** (1 / order) if converging else 2.0
        n_next = math.ceil(n * min(max(factor, 1.3), 4.0))
        entries = n_next**problem.dim * _stencil(problem.dim, reach_for_degree(degree + STEP))
        if entries > MAX_ENTRIES:
            reason = f"the next attempt would assemble about {entries:.2g} operator entries (limit {MAX_ENTRIES:.0e})"
            break
        if n_next**problem.dim > MAX_PARTICLES:
            reason = (
                f"the next attempt would need about {n_next**problem.dim:.2g} particles (limit {MAX_PARTICLES:.0e})"
            )
            break
        n = n_next
    else:
        reason = f"{MAX_ATTEMPTS} attempts"
    best = min(range(len(attempts)), key=lambda k: attempts[k]["estimate"]) if reason else len(attempts) - 1
    chosen = results[best]
    final = chosen.reference  # two degrees higher: its error is below the estimate
    warnings = list(chosen.warnings)
    if reason:
        warnings.append(
            f"tolerance {tolerance:g} not reached: {reason}; returning the best attempt (estimate "
            f"{attempts[best]['estimate']:.2g} at n = {attempts[best]['n']})"
        )
    final.errors = {**final.errors, "estimate": attempts[best]["estimate"]}
    final.warnings = warnings
    final.attempts = attempts
    final.times = {**final.times, "total": time.perf_counter() - started}
    return final


def _stencil(dim: int, reach: float) -> float:
    """Particles within `reach` spacings of one, on a lattice."""
    return {1: 2 * reach + 1, 2: math.pi * reach**2, 3: 4 / 3 * math.pi * reach**3}[dim]


def _kernel(method, dim):
    from .kernels import kernel

    return kernel(method.kernel, dim, **method.kernel_options)


def _support(method, dim) -> float:
    return _kernel(method, dim).support
