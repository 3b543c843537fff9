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

With ``exact`` the result also gives ``errors["effectivity"]``: estimate / true max error (1 is
exact; the goal is within [1/3, 3]).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .operators import DEGREES, reach_for_degree
from .pipeline import Record

#: degrees added for the reference solve
STEP = 2
#: ``|u_p - u_{p+2}|`` / ``|u_{p-2} - u_p|`` above this: the degrees do not converge, the estimate is suspect
CONVERGING = 0.5


def reference_method(method, kernel):
    """The method of the reference solve: degree + STEP (corrected; degree 3 for the pairwise
    forms), h at least the sweep's rule for that degree
    (:func:`sphkit.operators.reach_for_degree`), and no estimate of its own."""
    degree = min(method.degree + STEP, DEGREES[-1]) if method.form == "corrected" else 3
    h = max(method.h, reach_for_degree(degree) / kernel.support)
    return replace(method, form="corrected", degree=degree, h=h, damping="auto")


def lower_method(method, kernel):
    """The method of the convergence check: degree - STEP (at least 2), or None when the
    method is already at degree 2 or is not corrected."""
    if method.form != "corrected" or method.degree - STEP < 2:
        return None
    return replace(method, degree=method.degree - STEP)


def estimate_stage(
    problem, method, kernel, particles, u: np.ndarray, solve
) -> tuple[tuple[dict, list[str], object], list[Record]]:
    """The estimate stage: ``solve(problem, method, particles)`` (a boundary value solve
    without an estimate of its own) at the reference degree and, for the check, at the lower
    one; returns (the estimate entries, the warnings, the reference solve's result) and the
    record."""
    ref = reference_method(method, kernel)
    high = solve(problem, ref, particles)
    from .bvp import norms

    largest, l2 = norms(u - high.u, particles.volumes)
    entries = {"estimate": largest, "estimate_l2": l2}
    warnings: list[str] = []
    if method.boundary == "ghost":
        warnings.append(
            "the error estimate does not see the ghost treatment's own error (second order at the walls, the same for "
            "every degree): it may be far too low; use boundary 'rows' for an estimate that covers the walls"
        )
    details = {
        "method": f"difference to degree {ref.degree}",
        "degree": ref.degree,
        "h_over_dx": ref.h,
    }
    low_method = lower_method(method, kernel)
    if low_method is not None:
        low = solve(problem, low_method, particles)
        previous = float(np.abs(low.u - u).max())
        ratio = entries["estimate"] / previous if previous > 0 else math.inf
        details.update(check_degree=low_method.degree, contraction=ratio)
        scale = float(np.abs(u).max())
        at_floor = entries["estimate"] <= 1e-12 * max(scale, 1e-300)
        if ratio > CONVERGING and not at_floor:
            warnings.append(
                f"the error estimate may be too low: the solutions of degree {low_method.degree}, {method.degree} and "
                f"{ref.degree} differ by {previous:.2g} and then {entries['estimate']:.2g} (not converging: the "
                "particles do not resolve the solution, a layer or a singularity); refine n or the spacing"
            )
    text = f"estimate: difference to degree {ref.degree} at h = {ref.h:.3g} dx, {entries['estimate']:.2e}"
    return (entries, warnings, high), [Record("estimate", details, text)]
