"""Solves to a requested accuracy: sphkit chooses n, h and degree (``solve_bvp(..., tolerance=)``).

The path solves the corrected form at one degree (:func:`degree_for`, from the sweep's
cheapest configurations) and h (:func:`reach_dx`: the sweep's rule in 1D and 2D, narrower in 3D)
on a sequence of particle sets, each finer than the last, and estimates each solve's error from the
one before (:func:`sphkit.estimate.richardson`): the difference d of the two over r^q - 1, r
the ratio of their spacings and q the order.

- From the third set on, q is observed from the last two differences
  (:func:`sphkit.estimate.observed_order`) and clamped to [1, p - 1], p - 1 being the
  corrected operator's order at degree p (measured 2, 4 and 6 at degrees 3, 5 and 7).
- At the second set, with one difference, q = :data:`SECOND_SET_ORDER` (1.5): an upper
  estimate wherever the error falls at least that fast.
- A difference below the solves' round-off (:func:`round_off`) is the estimate itself: there
  the error no longer falls with n.

That is one solve per set, against three for the degree-difference estimate of
:mod:`sphkit.estimate`, which cost 2.6-26x the cheapest sweep configuration (median 9.7x) on
the battery of :mod:`sphkit.studies.effectivity` when this path used it.

The first set has :func:`start` particles per axis (in 1D many: 1D solves of up to a few
hundred particles all cost about the fixed per-solve time), the second :data:`GROWTH` times
as many; each later one aims at :data:`MARGIN` times the tolerance with the observed order
(clamped to [1, p - 1]), growing 1.3 to :data:`MAX_GROWTH` times. The run stops when
the estimate is below the tolerance. When the differences stop falling (an observed order below
:data:`FLOOR_ORDER` twice running: the round-off floor), or the next set would pass
:data:`MAX_PARTICLES` or :data:`MAX_ENTRIES`, it stops, says so in a warning and returns the
attempt with the smallest estimate. Observed orders below :data:`SLOW_ORDER` of the nominal
twice running add a warning that the solution is not smooth at the sets' resolution.
``attempts`` lists every configuration tried with its estimate, order and time (and true
error, when ``exact`` is given), the one returned marked ``answer``; ``reference`` is the
coarser solve of its estimate.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

from .estimate import observed_order, richardson
from .kernels import kernel as make_kernel
from .operators import reach_dx_for_degree
from .pipeline import Method, Record
from .pipeline.compose import solve_once

#: the most particles an attempt may use
MAX_PARTICLES = 2_000_000
#: the most operator entries an attempt may assemble (its stencil reaches :func:`reach_dx`
#: spacings): about 250 MB a matrix, a few GB with its factors and damping
MAX_ENTRIES = 30_000_000
#: the most attempts
MAX_ATTEMPTS = 10
#: aim below the tolerance by this factor
MARGIN = 0.5
#: the second set's particles per axis over the first's, by dimension: in 3D a set's cost grows
#: about as n^3, 8x for a 2x finer set. Measured on the battery, and slower: 4 in 1D (nearly
#: free at degree 3, it stopped the 1D layer 5 spacings wide at 1e-3 a set earlier but cost
#: every other 1D case more: the interpolation onto 4x the particles costs a third of a solve),
#: and 1.5 in 2D (1.6-1.8x the cheapest configuration at 1e-3 instead of 2.8-3.3x, but 3-5.6x
#: at 1e-5 instead of 1.8-2.5x, and the disc at 1e-5 missed, its order observed over the close
#: sets 12, 18 and 25 too high)
GROWTH = {1: 2.0, 2: 2.0, 3: 1.5}
#: the most a later set grows per axis, by dimension: a set's cost grows about as n^dim, so at 2
#: in 2D the sets before the last cost under a third of it, at 1.5 in 3D under a half (2.5 in 2D
#: overshot a layer 2x)
MAX_GROWTH = {1: 4.0, 2: 2.0, 3: 1.5}
#: the order the second set's estimate assumes, with one difference and so no order observed:
#: an upper estimate wherever the error falls at least this fast. The battery's errors fall at
#: orders 2-6; u = x^1.5 (orders 1.4-1.5 at degrees 3 and 7) is met with effectivity 0.88. 1
#: (safe for any converging solve) overestimated the battery's answers up to 64x (median 3.0,
#: against 35x and 1.9 at 1.5); 2 puts x^1.5's error at 0.54 of the truth; the nominal p - 1
#: missed the 2D Dirichlet and Neumann problems at 1e-5 (effectivity 0.6: between n = 12 and
#: 24 their order is 3.7, not 4) and x^2.5 at degree 7 by 14x
SECOND_SET_ORDER = 1.5
#: differences falling at an observed order below this twice running: the floor
FLOOR_ORDER = 0.5
#: observed orders below this fraction of the nominal p - 1 twice running: the solution is not
#: smooth at the sets' resolution, and the result says so (u = x^1.5: 1.4-1.5 at degree 7)
SLOW_ORDER = 0.5


#: the kernel reach (in spacings) of the 3D path, by degree: the sweep's rule
#: (:func:`sphkit.operators.reach_dx_for_degree`: 5 and 7.5) gives 3D stencils of 500-1800
#: entries, on which GMRES with multigrid does not converge at degree 3 (relative residual 0.4
#: after 200 iterations at n = 24, Poisson on the cube) and the sparse LU takes 13-217 s; at
#: these reaches GMRES converges in 8-12 (degree 3) and 54-109 (degree 5) iterations, and degree
#: 5 has the neighbours it needs at the cube's corners (at reach 4 it does not)
REACH_DX_3D = {3: 2.6, 5: 5.0}


def reach_dx(dim: int, degree: int) -> float:
    """The kernel reach (support radius, in spacings) the path uses: the sweep's rule in 1D
    and 2D, :data:`REACH_DX_3D` in 3D."""
    return REACH_DX_3D[degree] if dim == 3 else reach_dx_for_degree(degree)


def degree_for(tolerance: float, dim: int) -> int:
    """The corrected degree the path uses for `tolerance`: the cheapest degree of the sweeps
    (the paper sweep in 1D; :func:`sphkit.studies.effectivity.tolerance_battery` in 2D) for that error.
    In 1D, 3 down to 1e-4 (its solves need no damping and cost the fixed per-solve time up to
    about a thousand particles) and 7 below (a degree-7 solve of under a hundred particles
    meets 1e-7 on the battery's smooth problems, where degree 3 needs thousands); in 2D 5 down
    to 1e-6 and 7 below; in 3D (at :data:`REACH_DX_3D`), 3 down to 5e-3 and 5 below (Poisson on
    the cube: degree 3 meets 7.7e-3 at n = 24 in 0.2 s, degree 5 1.9e-3 at n = 16 in 1.3 s,
    where degree 3 needs n = 48 and 2.3 s)."""
    if dim == 1:
        return 3 if tolerance >= 1e-4 else 7
    if dim == 3:  # degree 7 needs a reach no 3D solve affords
        return 3 if tolerance >= 5e-3 else 5
    return 5 if tolerance >= 1e-6 else 7


def start(dim: int, degree: int) -> int:
    """The first set's particles per axis: in 1D 128 at degree 3 and 64 above it (a degree-7
    solve's cost grows with n from there, a degree-3 one's hardly below a thousand); a few
    stencils across in 2D and 3D."""
    if dim == 1:
        return 128 if degree == 3 else 64
    return 2 * (degree + 1)


def solve_to_tolerance(problem, tolerance, method=None):
    """Solve `problem` to a max error of `tolerance` (see the module docs); `method` gives the
    kernel, layout and solver (its n, h, form and degree are chosen here, and the boundary
    treatment is boundary rows: the estimate cannot see a ghost wall's error)."""
    if isinstance(tolerance, bool) or not isinstance(tolerance, int | float) or not 0 < tolerance < 1:
        raise ValueError(f"tolerance must be a number in (0, 1) (a max error), got {tolerance!r}")
    base = Method() if method is None else method
    kernel = make_kernel(base.kernel, problem.dim, **base.kernel_options)
    degree = degree_for(tolerance, problem.dim)
    hdx = reach_dx(problem.dim, degree) / kernel.support
    nominal = degree - 1.0
    n = start(problem.dim, degree)
    attempts: list[dict] = []
    results = []
    reason = ""
    started = time.perf_counter()
    for _ in range(MAX_ATTEMPTS):
        m = replace(base, n=n, spacing=None, form="corrected", degree=degree, hdx=hdx, boundary="rows")
        t0 = time.perf_counter()
        res = solve_once(problem, m)
        row = {"n": n, "degree": degree, "hdx": hdx, "particles": len(res.points), "estimate": math.inf}
        row["order"] = math.nan
        if results:
            previous = attempts[-1]
            row["difference"], difference_l2, row["ratio"] = richardson(res, results[-1], kernel, degree)
            if "difference" in previous:
                row["order"] = observed_order(
                    previous["difference"], row["difference"], previous["ratio"], row["ratio"]
                )
            observed = row["order"]
            order = min(SECOND_SET_ORDER, nominal) if math.isnan(observed) else min(max(observed, 1.0), nominal)
            if row["difference"] <= max(round_off(res), round_off(results[-1])):
                order = 0.0  # a difference at the solves' round-off is no smaller than the error: not divided
            scale = math.expm1(order * math.log(row["ratio"])) if order > 0 else 1.0
            row["estimate"], row["estimate_l2"] = row["difference"] / scale, difference_l2 / scale
            row["estimate_order"] = order
        row["time"] = time.perf_counter() - t0
        if res.errors:
            row["error"] = res.errors["max"]
        attempts.append(row)
        results.append(res)
        if row["estimate"] <= tolerance:
            break
        if row["order"] < FLOOR_ORDER and attempts[-2]["order"] < FLOOR_ORDER:
            a = attempts[-3]
            reason = (
                f"the differences stopped falling ({a['difference']:.2g} at n = {a['n']}, {row['difference']:.2g} "
                f"at n = {n}: the round-off floor or an unresolved feature)"
            )
            break
        if len(results) == 1:
            n_next = math.ceil(n * GROWTH[problem.dim])
        else:
            aim = nominal if math.isnan(row["order"]) else min(max(row["order"], 1.0), nominal)
            predicted = row["difference"] / math.expm1(aim * math.log(row["ratio"]))
            factor = (predicted / (MARGIN * tolerance)) ** (1 / aim)
            n_next = math.ceil(n * min(max(factor, 1.3), MAX_GROWTH[problem.dim]))
        entries = n_next**problem.dim * _stencil(problem.dim, reach_dx(problem.dim, degree))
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
    final = results[best]
    chosen = attempts[best]
    chosen["answer"] = True
    warnings = list(final.warnings)
    if reason:
        warnings.append(
            f"tolerance {tolerance:g} not reached: {reason}; returning the best attempt (estimate "
            f"{chosen['estimate']:.2g} at n = {chosen['n']})"
        )
    slow = [a["order"] for a in attempts if not math.isnan(a["order"])][-2:]
    if len(slow) == 2 and max(slow) < SLOW_ORDER * nominal:
        warnings.append(
            f"the error fell at order {slow[-1]:.2g} over the last sets, not the {nominal:.0f} of degree {degree}: the "
            "solution is not smooth at this resolution (a singularity, a kink or an unresolved layer), and uniform "
            "refinement gains little; particles closer together where it is rough do better: solve without "
            "tolerance on layout 'clustered' (closer at the walls of a box) or, in 2D and 3D, with a spacing field "
            "(sphkit.geometry.Refinement) on a geometry domain"
        )
    errors = {**final.errors, "estimate": chosen["estimate"], "estimate_l2": chosen.get("estimate_l2", math.inf)}
    if "max" in final.errors:
        errors["effectivity"] = chosen["estimate"] / final.errors["max"] if final.errors["max"] > 0 else math.inf
    final.errors = errors
    final.warnings = warnings
    final.attempts = attempts
    if best > 0:
        final.reference = results[best - 1]
        details = {
            "estimator": "richardson",
            "coarser_n": attempts[best - 1]["n"],
            "ratio": chosen["ratio"],
            "order": chosen["estimate_order"],
        }
        text = (
            f"estimate: Richardson from n = {attempts[best - 1]['n']} (spacing ratio {chosen['ratio']:.3g}, "
            f"order {chosen['estimate_order']:.2g}), {chosen['estimate']:.2e}"
        )
        final.built = [*final.built, Record("estimate", details, text)]
    final.times = {**final.times, "total": time.perf_counter() - started}
    return final


def round_off(result) -> float:
    """The error round-off alone may leave in a direct solve: condition x backward error x
    ``max(abs(u))`` (a bound, about 10 times the error measured at the round-off floor of the paper's
    problems); 0 after an iterative solve, which estimates no condition."""
    bound = result.condition * result.backward_error * float(abs(result.u).max())
    return bound if math.isfinite(bound) else 0.0


def _stencil(dim: int, radius: float) -> float:
    """Particles within `radius` spacings of one, on a lattice."""
    return {1: 2 * radius + 1, 2: math.pi * radius**2, 3: 4 / 3 * math.pi * radius**3}[dim]
