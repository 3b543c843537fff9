"""Error against run time: every kernel x Laplacian form x boundary treatment x n.

The smoothing length follows one rule fixed before any error was seen (not tuned): the kernel's
support radius is 2.6 dx for the direct and Brookshaw forms (the cubic B-spline at h = 1.3 dx)
and max(2.6, 1.25 (degree + 1)) dx for the corrected forms (5, 7.5 and 10 dx for degrees 3, 5,
7; 10 dx is h = 5 dx for a support-2 kernel).
"""

from __future__ import annotations

import math

import numpy as np

from ... import KERNELS, kernel
from ...bvp import Method, solve_bvp
from ...operators import form_label, reach_dx_for_degree
from ..failures import FAILURES, failed_row
from .problems import PROBLEMS
from .references import chebyshev, finite_differences

FORMS = (("direct", 3), ("brookshaw", 3), ("corrected", 3), ("corrected", 5), ("corrected", 7))
BOUNDARIES = ("rows", "ghost")


def support_radius_over_dx(form: str, degree: int) -> float:
    return 2.6 if form != "corrected" else reach_dx_for_degree(degree)


def h_over_dx(name: str, form: str, degree: int) -> float:
    return support_radius_over_dx(form, degree) / kernel(name, 1).support


#: the measurements of a sweep row (NaN in a failed one)
MEASURED = ("error_max", "error_l2", "time_total", "time_neighbours", "time_operators", "time_solve",
            "backward_error", "condition")  # fmt: skip


def sweep(
    ns, kernels=KERNELS, forms=FORMS, boundaries=BOUNDARIES, problems=tuple(PROBLEMS), progress=None, damping="auto"
) -> list[dict]:
    """Rows of error_vs_time.csv (failures recorded with a message, never dropped); `damping`
    is :class:`sphkit.bvp.Method`'s, for the corrected forms."""
    rows = []
    for pname in problems:
        prob = PROBLEMS[pname]()
        for name in kernels:
            for form, degree in forms:
                for boundary in boundaries:
                    for n in ns:
                        h = h_over_dx(name, form, degree)
                        method = Method(
                            n=n,
                            kernel=name,
                            hdx=h,
                            form=form,
                            degree=degree,
                            boundary=boundary,
                            damping=damping if form == "corrected" else "none",
                        )
                        row = {
                            "problem": pname,
                            "kernel": name,
                            "form": form_label(form, degree),
                            "boundary": boundary,
                            "n": n,
                            "h_over_dx": round(h, 4),
                        }
                        try:
                            r = solve_bvp(prob, method)
                            row.update(
                                error_max=r.errors["max"],
                                error_l2=r.errors["l2"],
                                time_total=r.times["total"],
                                time_neighbours=r.times["neighbours"],
                                time_operators=r.times["operators"],
                                time_solve=r.times["solve"],
                                backward_error=r.backward_error,
                                condition=r.condition,
                                status="ok",
                                message="; ".join(r.warnings),
                            )
                        except FAILURES as exc:
                            row = failed_row(row, exc, *MEASURED)
                        rows.append(row)
                        if progress:
                            progress()
    return rows


def reference_rows(ns_fd, ns_cheb, problems=tuple(PROBLEMS)) -> list[dict]:
    """The same columns for 3-point finite differences and Chebyshev collocation (median of 3 timings)."""
    rows = []
    for pname in problems:
        prob = PROBLEMS[pname]()
        for method, fn, ns in (("fd3", finite_differences, ns_fd), ("chebyshev", chebyshev, ns_cheb)):
            for n in ns:
                runs = [fn(prob, n) for _ in range(3)]
                r = runs[0]
                rows.append(
                    {
                        "problem": pname,
                        "method": method,
                        "n": n,
                        "error_max": r["error_max"],
                        "error_l2": r["error_l2"],
                        "time_total": float(np.median([x["time"] for x in runs])),
                    }
                )
    return rows


def observed_orders(rows: list[dict]) -> list[dict]:
    """Least-squares slope of log(error_max) against log(n) per (problem, kernel, form, boundary),
    over the truncation-dominated range: the n up to the one with the smallest error (beyond it
    round-off grows with n and the slope says nothing about the method's order)."""
    groups: dict[tuple, list] = {}
    for r in rows:
        if r["status"] == "ok" and np.isfinite(r["error_max"]) and r["error_max"] > 0:
            groups.setdefault((r["problem"], r["kernel"], r["form"], r["boundary"]), []).append(
                (r["n"], r["error_max"])
            )
    out = []
    for (p, k, f, b), pts in sorted(groups.items()):
        pts.sort()
        n, e = np.array(pts).T
        stop = int(np.argmin(e)) + 1
        if stop < 2:
            stop = len(n)  # error grows from the first n: report the slope over the whole range
        n_fit, e_fit = n[:stop], e[:stop]
        slope = -np.polyfit(np.log(n_fit), np.log(e_fit), 1)[0] if len(n_fit) >= 2 else math.nan
        out.append(
            {
                "problem": p,
                "kernel": k,
                "form": f,
                "boundary": b,
                "order": float(slope),
                "n_from": int(n_fit[0]),
                "n_to": int(n_fit[-1]),
                "smallest_error": float(e.min()),
                "error_at_largest_n": float(e[-1]),
            }
        )
    return out


def pareto(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The (time, error) points not beaten in both by any other."""
    front, best = [], math.inf
    for t, e in sorted(points):
        if e < best:
            front.append((t, e))
            best = e
    return front
