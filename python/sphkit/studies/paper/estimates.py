"""The paper report's section on error estimates: the estimate against the true error over the
sweep, and ``tolerance`` against the best configuration of the sweep (sphkit.estimate,
sphkit.adapt)."""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from ...bvp import Method, solve_bvp
from ...operators import parse_form_label
from ..effectivity import PROBLEMS as BATTERY
from ..effectivity import alternated_times, battery_method, cheapest
from ..failures import FAILURES, failed_row
from .problems import PROBLEMS
from .sweep import h_over_dx
from .text import table

TOLERANCES = (1e-4, 1e-6, 1e-8, 1e-10)


def estimate_rows(ns, kernels=("wendland_c4", "cubic_bspline", "gaussian"), degrees=(3, 5, 7)) -> list[dict]:
    """The sweep's corrected solves (boundary rows) with their estimates."""
    rows = []
    for pname, make in PROBLEMS.items():
        prob = make()
        for kernel in kernels:
            for degree in degrees:
                for n in ns:
                    method = Method(n=n, kernel=kernel, hdx=h_over_dx(kernel, "corrected", degree), degree=degree)
                    row = {"problem": pname, "kernel": kernel, "degree": degree, "n": n}
                    try:
                        res = solve_bvp(prob, method, estimate=True)
                    except FAILURES as exc:
                        rows.append(failed_row(row, exc, "error", "estimate", "effectivity"))
                        continue
                    rows.append(
                        {
                            **row,
                            "status": "ok",
                            "error": res.errors["max"],
                            "estimate": res.errors["estimate"],
                            "effectivity": res.errors["effectivity"],
                            "message": "; ".join(res.warnings),
                        }
                    )
    return rows


def tolerance_rows(sweep_rows: list[dict], tolerances=TOLERANCES, two_d: bool = True) -> list[dict]:
    """``tolerance`` on the three 1D problems (against the fastest sweep run meeting it) and on
    the 2D Dirichlet problem of :mod:`sphkit.studies.effectivity` (against its own small sweep)."""
    out = []
    cases = [(p, PROBLEMS[p]) for p in PROBLEMS]
    for pname, make in cases:
        for tol in tolerances:
            path = partial(solve_bvp, make(), Method(), tolerance=tol)
            res = path()
            meeting = [r for r in sweep_rows if r["problem"] == pname and r["status"] == "ok" and r["error_max"] <= tol]
            best = min(meeting, key=lambda r: r["time_total"]) if meeting else None
            reference = None
            if best:  # the sweep timed each run once: the fastest, and the path, timed again alternately
                elapsed, best_time = alternated_times(
                    path, partial(solve_bvp, make(), sweep_method(best), estimate=False)
                )
                reference = (best_time, f"{best['kernel']}/{best['form']}/{best['boundary']} n={best['n']}")
            else:
                (elapsed,) = alternated_times(path)
            out.append(_row(pname, tol, res, elapsed, reference))
    if two_d:
        make, dim, layout = BATTERY["2d dirichlet"]
        for tol in tolerances[:2]:
            path = partial(solve_bvp, make(0), Method(), tolerance=tol)
            res = path()
            ref = cheapest(make, dim, layout, tol, [round(v) for v in np.geomspace(16, 160, 8)])
            if ref:
                fastest = partial(
                    solve_bvp, make(ref["n"]), battery_method(layout, ref["n"], ref["degree"]), estimate=False
                )
                elapsed, ref["time"] = alternated_times(path, fastest)
            else:
                (elapsed,) = alternated_times(path)
            reference = ref and (ref["time"], f"wendland_c4/corrected{ref['degree']} n={ref['n']}")
            out.append(_row("2d dirichlet", tol, res, elapsed, reference))
    return out


def sweep_method(row: dict) -> Method:
    """The :class:`~sphkit.bvp.Method` of a row of the paper sweep (its default damping)."""
    form, degree = parse_form_label(row["form"])
    return Method(
        n=row["n"],
        kernel=row["kernel"],
        hdx=h_over_dx(row["kernel"], form, 3 if degree is None else degree),
        form=form,
        degree=3 if degree is None else degree,
        boundary=row["boundary"],
        damping="auto" if form == "corrected" else "none",
    )


def _row(problem, tol, res, elapsed, best) -> dict:
    return {
        "problem": problem,
        "tolerance": tol,
        "met": bool(res.errors["max"] <= tol),
        "error": res.errors["max"],
        "attempts": len(res.attempts),
        "time (s)": elapsed,
        "best in the sweep": best[1] if best else "none",
        "its time (s)": best[0] if best else math.nan,
        "ratio": elapsed / best[0] if best else math.nan,
        "warning": "; ".join(res.warnings),
    }


def estimates_section(est: list[dict], tol: list[dict]) -> list[str]:
    """The report's section on estimates."""
    ok = [r for r in est if r["status"] == "ok"]
    eff = np.array([r["effectivity"] for r in ok])
    inside = float(np.mean((eff >= 1 / 3) & (eff <= 3))) if eff.size else math.nan
    met = sum(r["met"] for r in tol)
    ratios = [r["ratio"] for r in tol if math.isfinite(r["ratio"])]
    within = sum(r <= 3 for r in ratios)
    tolerance_table = table([{k: v for k, v in r.items() if k != "warning"} for r in tol])
    return [
        "## 7. Error estimates and solves to a tolerance",
        "",
        "Every steady solve without an exact solution estimates its error as the difference to a solve two"
        " degrees higher on the same particles (`errors['estimate']`, `sphkit.estimate`). Over the sweep's"
        f" corrected solves ({len(ok)} runs, `estimates.csv`) the effectivity index, estimate / true max error,"
        f" has median {np.median(eff):.3g}, range {eff.min():.3g} to {eff.max():.3g}, and {100 * inside:.0f}%"
        " of the runs within [1/3, 3].",
        "",
        f"`solve_bvp(..., tolerance=)` chose n, h and degree and met the tolerance in {met} of {len(tol)} cases"
        f" (`tolerance.csv`); its time over the fastest sweep run meeting the same tolerance: median"
        f" {np.median(ratios):.3g}, range {min(ratios):.3g} to {max(ratios):.3g}, {within} of {len(ratios)} within the"
        " goal of 3x. It solves at one degree on particle sets of growing n and estimates each solve from the one"
        " before (Richardson with the observed order, `sphkit.adapt`): at least two solves where the fastest"
        " configuration, chosen knowing the exact solution, is one.",
        "",
        tolerance_table,
        *(
            [
                "*n/a*: no run of the sweep met the tolerance, so there is no time to compare with"
                " (`best in the sweep` reads none).",
                "",
            ]
            if "| n/a |" in tolerance_table
            else []
        ),
    ]
