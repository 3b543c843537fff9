"""The battery of manufactured problems for the error estimate and for ``tolerance``.

:func:`effectivity_battery`: for every problem, degree and n, the estimate against the true max
error (the effectivity index, estimate / error; the goal is [1/3, 3] in 90% of the cases, and
never below 1/10 without a warning). :func:`tolerance_battery`: for tolerances 1e-3 to 1e-7,
whether ``solve_bvp(..., tolerance=)`` meets it, and its time against the cheapest
configuration of a sweep (n x degree at the sweep's h, solves without an estimate) that does,
the two timed again alternately (:func:`alternated_times`).

Problems (:data:`PROBLEMS`): 1D and 2D, Dirichlet and Neumann, smooth solutions and boundary
layers 5, 10 and 20 particle spacings wide (eps u'' - u = -1, width sqrt(eps)), lattices and 30%
jittered particles, and a disc.
"""

from __future__ import annotations

import math
import time
from functools import partial

import numpy as np

from .. import geometry
from .. import kernels as _kernels
from ..bvp import Condition, Method, Problem, solve_bvp
from ..operators import reach_dx_for_degree
from .failures import FAILURES, failed_row


def _smooth_1d(neumann: bool) -> Problem:
    def u(p):
        return np.sin(3 * p[:, 0]) + p[:, 0] ** 2

    right = (
        Condition("neumann", lambda p: 3 * np.cos(3 * p[:, 0]) + 2 * p[:, 0]) if neumann else Condition("dirichlet", u)
    )
    return Problem(
        1,
        [(0, 1)],
        rhs=lambda p: -9 * np.sin(3 * p[:, 0]) + 2,
        boundary={"left": Condition("dirichlet", u), "right": right},
        exact=u,
    )


def _layer(dim: int, width: float) -> Problem:
    """eps lap u - u = -1 with u = 1 - cosh((x - 1/2)/w) / cosh(1/(2 w)), w = sqrt(eps) = width."""

    def u(p):
        a = np.abs(p[:, 0] - 0.5) / width - 0.5 / width
        return 1 - (np.exp(a) + np.exp(-2 * np.abs(p[:, 0] - 0.5) / width + a)) / (1 + math.exp(-1 / width))

    sides = ("left", "right", "bottom", "top")[: 2 * dim]
    return Problem(
        dim,
        [(0, 1)] * dim,
        rhs=-1.0,
        a=width**2,
        c=-1.0,
        boundary={s: Condition("dirichlet", u) for s in sides},
        exact=u,
    )


def _smooth_2d(neumann: bool) -> Problem:
    def u(p):
        return np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) + p[:, 0] * p[:, 1]

    sides = {s: Condition("dirichlet", u) for s in ("left", "right", "bottom", "top")}
    if neumann:
        sides["top"] = Condition("neumann", lambda p: -np.sin(2 * p[:, 0]) * np.sin(p[:, 1]) + p[:, 0])
    return Problem(
        2, [(0, 1), (0, 1)], rhs=lambda p: -5 * np.sin(2 * p[:, 0]) * np.cos(p[:, 1]), boundary=sides, exact=u
    )


def _disc() -> Problem:
    def u(p):
        return np.exp(p[:, 0]) * np.cos(p[:, 1])  # harmonic

    disc = geometry.Disc([0.0, 0.0], 1.0)
    return Problem(2, disc, rhs=0.0, boundary={part: Condition("dirichlet", u) for part in disc.parts}, exact=u)


#: name -> (problem factory taking n, dimension, layout); layers are sized in spacings of that n
PROBLEMS = {
    "1d dirichlet": (lambda n: _smooth_1d(False), 1, "lattice"),
    "1d neumann": (lambda n: _smooth_1d(True), 1, "lattice"),
    "1d jittered": (lambda n: _smooth_1d(False), 1, "jittered"),
    "1d layer 5 dx": (lambda n: _layer(1, 5 / (n - 1)), 1, "lattice"),
    "1d layer 10 dx": (lambda n: _layer(1, 10 / (n - 1)), 1, "lattice"),
    "1d layer 20 dx": (lambda n: _layer(1, 20 / (n - 1)), 1, "lattice"),
    "2d dirichlet": (lambda n: _smooth_2d(False), 2, "lattice"),
    "2d neumann": (lambda n: _smooth_2d(True), 2, "lattice"),
    "2d jittered": (lambda n: _smooth_2d(False), 2, "jittered"),
    "2d layer 5 dx": (lambda n: _layer(2, 5 / (n - 1)), 2, "lattice"),
    "2d disc": (lambda n: _disc(), 2, "auto"),
}


def battery_method(layout: str, n: int, degree: int, kernel: str = "wendland_c4") -> Method:
    """The battery's method: `layout` (30% jitter, seed 1), n, corrected `degree` at the sweep's h."""
    h = reach_dx_for_degree(degree) / _kernels.kernel(kernel, 1).support  # the sweep's rule
    return Method(n=n, kernel=kernel, hdx=h, degree=degree, layout=layout, jitter=0.3, seed=1)


def effectivity_battery(quick: bool = False) -> list[dict]:
    """One row per problem x degree x n: error, estimate, effectivity, warned."""
    rows = []
    for name, (make, dim, layout) in PROBLEMS.items():
        degrees = (3, 5, 7) if dim == 1 else (3, 5)
        ns = ((30, 120) if quick else (30, 60, 120, 240)) if dim == 1 else ((16, 32) if quick else (16, 24, 32, 48))
        for degree in degrees:
            for n in ns:
                row = {"problem": name, "dim": dim, "degree": degree, "n": n}
                try:
                    res = solve_bvp(make(n), battery_method(layout, n, degree), estimate=True)
                except FAILURES as exc:
                    rows.append(failed_row(row, exc))
                    continue
                warned = any("estimate may be too low" in w for w in res.warnings)
                rows.append(
                    {
                        **row,
                        "status": "ok",
                        "error": res.errors["max"],
                        "estimate": res.errors["estimate"],
                        "effectivity": res.errors["effectivity"],
                        "warned": warned,
                        "message": "",
                    }
                )
    return rows


def cheapest(make, dim: int, layout: str, tolerance: float, ns) -> dict | None:
    """The fastest configuration of the sweep (n in `ns` x degree 3/5/7, timed by
    :func:`median_time`, no estimate) whose true error meets `tolerance`."""
    best = None
    for degree in (3, 5, 7) if dim == 1 else (3, 5):
        for n in ns:
            try:
                res, t = median_time(solve_bvp, make(n), battery_method(layout, n, degree), estimate=False)
            except FAILURES:
                continue
            if res.errors["max"] <= tolerance:
                if best is None or t < best["time"]:
                    best = {"n": n, "degree": degree, "time": t, "error": res.errors["max"]}
                break  # larger n at this degree only cost more
    return best


#: :func:`median_time` repeats a call at least this many times, and more while they are short
RUNS = 3
#: ... until the calls have taken this long in all (seconds), or :data:`MAX_RUNS` calls
TIMED = 0.3
MAX_RUNS = 15


def alternated_times(*calls) -> list[float]:
    """The median wall-clock times (seconds) of the argument-free `calls`, run in turn so that
    the machine's slow spells fall on all of them alike: as many rounds as :func:`median_time`
    gives the slowest."""
    times: list[list[float]] = [[] for _ in calls]
    while len(times[0]) < RUNS or (max(map(sum, times)) < TIMED and len(times[0]) < MAX_RUNS):
        for call, kept in zip(calls, times, strict=True):
            t0 = time.perf_counter()
            call()
            kept.append(time.perf_counter() - t0)
    return [float(np.median(t)) for t in times]


def median_time(call, *args, **kwargs):
    """``call(*args, **kwargs)``'s result and the median of its wall-clock timings (seconds):
    :data:`RUNS` calls, and more, up to :data:`MAX_RUNS`, while they have taken under
    :data:`TIMED` (a millisecond call on a shared machine needs many runs for a steady median).
    The sweep's configurations are timed so, to find the cheapest."""
    times: list[float] = []
    while len(times) < RUNS or (sum(times) < TIMED and len(times) < MAX_RUNS):
        t0 = time.perf_counter()
        result = call(*args, **kwargs)
        times.append(time.perf_counter() - t0)
    return result, float(np.median(times))


def tolerance_battery(quick: bool = False) -> list[dict]:
    """One row per problem x tolerance: met, true error, time, attempts, the cheapest sweep
    configuration and the time ratio."""
    rows = []
    chosen = ("1d dirichlet", "1d neumann", "1d layer 10 dx", "2d dirichlet") if quick else tuple(PROBLEMS)
    for name in chosen:
        make, dim, layout = PROBLEMS[name]
        if "layer" in name:  # a fixed layer: the width at n = 100 (1D) or 40 (2D)
            fixed = make(100 if dim == 1 else 40)

            def make(n, fixed=fixed):
                return fixed

        tolerances = (1e-3, 1e-5, 1e-7) if dim == 1 else (1e-3, 1e-5)
        ns = [round(v) for v in np.geomspace(20, 4000 if dim == 1 else 160, 14 if dim == 1 else 8)]
        for tol in tolerances[:2] if quick else tolerances:
            row = {"problem": name, "tolerance": tol}
            path = partial(solve_bvp, make(100), Method(layout=layout, jitter=0.3, seed=1), tolerance=tol)
            try:
                res = path()
            except FAILURES as exc:
                rows.append(failed_row(row, exc))
                continue
            ref = cheapest(make, dim, layout, tol, ns)
            if ref:  # the path and its reference timed alternately
                fastest = partial(
                    solve_bvp, make(ref["n"]), battery_method(layout, ref["n"], ref["degree"]), estimate=False
                )
                elapsed, ref["time"] = alternated_times(path, fastest)
            else:
                (elapsed,) = alternated_times(path)
            rows.append(
                {
                    **row,
                    "status": "ok",
                    "met": res.errors["max"] <= tol,
                    "error": res.errors["max"],
                    "estimate": res.errors["estimate"],
                    "attempts": len(res.attempts),
                    "final n": res.attempts[-1]["n"],
                    "time": elapsed,
                    "cheapest": f"n = {ref['n']}, degree {ref['degree']}" if ref else "none in the sweep",
                    "cheapest time": ref["time"] if ref else math.nan,
                    "time ratio": elapsed / ref["time"] if ref else math.nan,
                    "message": " | ".join(res.warnings),
                }
            )
    return rows
