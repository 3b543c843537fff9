"""The heat equation's error against run time: explicit against implicit integrators, per kernel
and degree (the paper report's time-dependent section).

Two problems on (0, pi) to t = 1, u_t = u'' + f: ``decay``, u = e^-t sin x (an eigenfunction, f = 0,
u = 0 on the walls) and ``driven``, u = e^(-t/2) cos x + x sin t (not an eigenfunction, walls moving
in time). Every configuration is one run of :func:`sphkit.evolve`; its time is the whole call.
The explicit runs (rk4) step at 0.9 of the spectral limit, so the time includes the spectrum that
chooses the step; the implicit ones (crank_nicolson, bdf2) take a given number of steps and skip
the spectral check (residual damping, on by default, keeps every eigenvalue in the left
half-plane: measured in ``sphkit stability``).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from ...bvp import Condition, Method, Problem
from ...evolution import evolve
from ..failures import FAILURES, failed_row
from .sweep import h_over_dx, pareto


def decay_problem() -> Problem:
    """u_t = u'', u = e^-t sin x."""

    def exact(p, t):
        return np.exp(-t) * np.sin(p[:, 0])

    return Problem(
        1,
        [(0.0, math.pi)],
        rhs=0.0,
        boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)},
        exact=exact,
        initial=lambda p: exact(p, 0.0),
        name="decay",
    )


def driven_problem() -> Problem:
    """u_t = u'' + f, u = e^(-t/2) cos x + x sin t, the wall values following u."""

    def exact(p, t):
        x = p[:, 0]
        return np.exp(-t / 2) * np.cos(x) + x * np.sin(t)

    def f(p, t):
        x = p[:, 0]
        return 0.5 * np.exp(-t / 2) * np.cos(x) + x * np.cos(t)

    return Problem(
        1,
        [(0.0, math.pi)],
        rhs=f,
        boundary={"left": Condition("dirichlet", exact), "right": Condition("dirichlet", exact)},
        exact=exact,
        initial=lambda p: exact(p, 0.0),
        name="driven",
    )


HEAT_PROBLEMS = {"decay": decay_problem, "driven": driven_problem}
INTEGRATORS = ("rk4", "crank_nicolson", "bdf2")


def heat_sweep(ns, steps, kernels=("wendland_c4", "cubic_bspline", "gaussian"), degrees=(3, 5, 7)) -> list[dict]:
    """One row per problem x kernel x degree x n x integrator (x steps for the implicit ones)."""
    rows = []
    for pname, make in HEAT_PROBLEMS.items():
        prob = make()
        for kernel in kernels:
            for degree in degrees:
                h = h_over_dx(kernel, "corrected", degree)
                for n in ns:
                    method = Method(n=n, kernel=kernel, hdx=h, degree=degree)
                    for name in INTEGRATORS:
                        for count in (None,) if name == "rk4" else steps:
                            row = {
                                "problem": pname,
                                "kernel": kernel,
                                "degree": degree,
                                "n": n,
                                "integrator": name,
                                "steps": count,
                            }
                            try:
                                if count is None:
                                    res = evolve(prob, method, 1.0, integrator=name)
                                else:
                                    res = evolve(prob, method, 1.0, dt=1.0 / count, integrator=name, check=False)
                            except FAILURES as exc:
                                rows.append(failed_row(row, exc, "error_max", "time_total"))
                                continue
                            rows.append(
                                {
                                    **row,
                                    "steps": res.steps,
                                    "status": "ok",
                                    "error_max": res.errors["max"],
                                    "time_total": res.times["total"],
                                    "message": "; ".join(res.warnings),
                                }
                            )
    return rows


#: a cell of the least-time table where no run reached the error
NOT_REACHED = "not reached"


def best_times(rows: list[dict], targets=(1e-3, 1e-5, 1e-7)) -> list[dict]:
    """Per problem, kernel, degree and integrator family: the least time reaching each target
    error (NaN where none does)."""
    out = []
    ok = [r for r in rows if r["status"] == "ok"]
    keys = sorted({(r["problem"], r["kernel"], r["degree"]) for r in ok})
    for problem, kernel, degree in keys:
        for family, names in (("explicit (rk4)", ("rk4",)), ("implicit (cn, bdf2)", ("crank_nicolson", "bdf2"))):
            sel = [
                r
                for r in ok
                if (r["problem"], r["kernel"], r["degree"]) == (problem, kernel, degree) and r["integrator"] in names
            ]
            row = {"problem": problem, "kernel": kernel, "degree": degree, "integrators": family}
            for target in targets:
                times = [r["time_total"] for r in sel if r["error_max"] <= target]
                row[f"time to {target:g} (s)"] = min(times) if times else math.nan
            out.append(row)
    return out


def observed_orders(rows: list[dict]) -> list[dict]:
    """Orders in time (the implicit integrators at the finest n, degree 7: the spatial error
    far below) and in space (rk4, whose time error is far below), from successive errors."""
    ok = [r for r in rows if r["status"] == "ok" and r["kernel"] == "wendland_c4"]
    out = []
    finest = max(r["n"] for r in ok)
    for problem in HEAT_PROBLEMS:
        for name in ("crank_nicolson", "bdf2"):
            sel = sorted(
                (r["steps"], r["error_max"])
                for r in ok
                if r["problem"] == problem and r["integrator"] == name and r["degree"] == 7 and r["n"] == finest
            )
            out += _orders(problem, f"{name}: time, n = {finest}, degree 7", sel)
        for degree in sorted({r["degree"] for r in ok}):
            sel = sorted(
                (r["n"] - 1, r["error_max"])
                for r in ok
                if r["problem"] == problem and r["integrator"] == "rk4" and r["degree"] == degree
            )
            out += _orders(problem, f"rk4: space, degree {degree}", sel)
    return out


def rk4_time_orders(n: int) -> list[dict]:
    """rk4 at 0.9, 0.45 and 0.225 of its limit on each problem (Wendland C4, degree 7, n
    particles): whether its error at the limit is the time error."""
    out = []
    for problem, make in HEAT_PROBLEMS.items():
        method = Method(n=n, kernel="wendland_c4", hdx=h_over_dx("wendland_c4", "corrected", 7), degree=7)
        runs = [evolve(make(), method, 1.0, cfl=cfl, integrator="rk4") for cfl in (0.9, 0.45, 0.225)]
        out += _orders(
            problem, f"rk4: time (cfl 0.9, 0.45, 0.225), n = {n}, degree 7", [(r.steps, r.errors["max"]) for r in runs]
        )
    return out


def _orders(problem: str, what: str, pairs) -> list[dict]:
    return [
        {
            "problem": problem,
            "refinement": what,
            "from": a,
            "to": b,
            "error": eb,
            "order": math.log(ea / eb) / math.log(b / a) if ea > 0 and eb > 0 else math.nan,
        }
        for (a, ea), (b, eb) in itertools.pairwise(pairs)
    ]


def plot_heat(out, rows: list[dict], problem: str):
    """Error against time for one problem: explicit (open) and implicit (filled) runs coloured
    by degree, marker by kernel, with each family's Pareto front."""
    from ...figures._plot import figure, save

    fig, ax = figure(figsize=(8, 5.5))
    ok = [r for r in rows if r["problem"] == problem and r["status"] == "ok"]
    colours = {3: "tab:blue", 5: "tab:orange", 7: "tab:green"}
    markers = dict(zip(sorted({r["kernel"] for r in ok}), "os^", strict=False))
    for r in ok:
        implicit = r["integrator"] != "rk4"
        ax.loglog(
            r["time_total"],
            max(r["error_max"], 1e-16),
            markers[r["kernel"]],
            ms=3.5,
            mfc=colours[r["degree"]] if implicit else "none",
            mec=colours[r["degree"]],
            alpha=0.6,
        )
    for label, names, style in (
        ("explicit rk4", ("rk4",), "k--"),
        ("implicit cn/bdf2", ("crank_nicolson", "bdf2"), "k-"),
    ):
        front = pareto([(r["time_total"], max(r["error_max"], 1e-16)) for r in ok if r["integrator"] in names])
        if front:
            ax.loglog(*zip(*front, strict=True), style, lw=1.2, label=f"Pareto front, {label}")
    for degree, colour in colours.items():
        ax.plot([], [], "s", color=colour, label=f"degree {degree}")
    for kernel, marker in markers.items():
        ax.plot([], [], marker, color="0.4", mfc="none", label=kernel)
    ax.plot([], [], "o", color="0.4", mfc="none", label="open: explicit (rk4 at 0.9 of its limit)")
    ax.plot([], [], "o", color="0.4", label="filled: implicit (25-800 steps)")
    equation = "u = e^-t sin x" if problem == "decay" else "u = e^(-t/2) cos x + x sin t"
    ax.set(
        xlabel="wall time per run, whole evolve call (s)",
        ylabel="max absolute error at t = 1",
        title=f"heat equation u_t = u'' + f on (0, pi), {equation}: error against run time",
    )
    ax.title.set_fontsize(9)
    ax.legend(fontsize=6, ncol=2)
    return save(fig, Path(out))


def heat_section(rows: list[dict], best: list[dict], orders: list[dict]) -> list[str]:
    """The report's section on the heat equation, each claim with its number."""
    from .text import table

    ok = [r for r in rows if r["status"] == "ok"]
    figures = " and ".join(f"6{chr(ord('a') + k)} (`heat_error_vs_time_{p}.png`)" for k, p in enumerate(HEAT_PROBLEMS))
    best_table = table(best, missing=NOT_REACHED)
    orders_table = table(orders)
    lines = [
        "## 6. The heat equation: explicit against implicit",
        "",
        "u_t = u'' + f on (0, pi) to t = 1 (`sphkit.studies.paper.heat`): `decay`, u = e^-t sin x, and `driven`,"
        " u = e^(-t/2) cos x + x sin t with walls moving in time. rk4 steps at 0.9 of its spectral limit"
        " (dt ~ dx^2); crank_nicolson and bdf2 take 25-800 steps, factorising once. Residual damping is on"
        f" (the default for time-dependent problems). Figures {figures}; every run in"
        f" `heat_error_vs_time.csv` ({len(ok)} of {len(rows)} ran).",
        "",
        "Least time to reach each error (whole `evolve` call, this machine):",
        "",
        best_table,
    ]
    if f"| {NOT_REACHED} |" in best_table:
        lines += [
            f"*{NOT_REACHED}*: no run of that kernel, degree and integrator family reached the error (the finest"
            " runs' errors are in `heat_error_vs_time.csv`).",
            "",
        ]
    lines += ["Observed orders (successive refinements):", "", orders_table]
    if "| n/a |" in orders_table:
        lines += ["*n/a*: an error of zero at one end of the refinement, so there is no order.", ""]
    space = {
        problem: float(
            np.median(
                [o["order"] for o in orders if o["problem"] == problem and o["refinement"] == "rk4: space, degree 7"]
            )
        )
        for problem in HEAT_PROBLEMS
    }
    time = [o for o in orders if o["refinement"].startswith("rk4: time") and o["problem"] == "driven"]
    if all(math.isfinite(v) for v in space.values()) and time:
        lines.append(
            f"rk4's degree-7 runs converge at order {g(space['decay'])} in space on `decay` (the median over the"
            f" refinements; the last reaches round-off) but {g(space['driven'])} on `driven`. There the error at 0.9"
            f" of the limit is rk4's own: halving dt lowers it at orders {', '.join(g(o['order']) for o in time)}. The"
            " walls moving in time drive the stiff modes, which rk4 at its stability limit integrates inaccurately."
            " The implicit integrators take the step the accuracy needs, not the one the limit allows, and win"
            " wherever the limit sets the explicit step."
        )
    return lines


def g(v) -> str:
    """`v` to 3 significant figures (:func:`sphkit.studies.paper.text.number`)."""
    from .text import number

    return number(v)
