"""Residual damping against none, in the same run: boundary-value errors and run times of the
corrected Laplacian with ``Method(damping="none")`` and ``Method(damping="residual")``, on steady
problems, and which rule for damping them by default the errors support.

    PYTHONPATH=python python bench/damping.py [--runs 3] [--quick] [--only 1d|2d|3d] [--out FILE] [--json FILE]

(1) 1D, the paper grid (``sphkit.studies.paper.sweep.sweep``): every kernel of ``sphkit.KERNELS`` but
    ``w_eps``, the corrected forms of degree 3, 5 and 7 (h by the sweep's fixed rule), boundary
    rows and ghosts, n = 60 .. 2000, the three problems (sin and exp: Dirichlet at both ends;
    mixed: Dirichlet left, Neumann right). Reported: the ratio
    error_max(residual) / error_max(none) over the cases both solve (median, 90th percentile,
    max, how many exceed 2 and how many are below 0.5), with and without the cases where either
    error is at round-off (< 1e-12, where the ratio is noise; also < 1e-10); broken down by form,
    by problem and boundary treatment, and by the sign of the lattice symbol; the worst cases; the
    cases one solves and the other does not; and time_total(residual) / time_total(none), each
    time the median over --runs. Which cases ``damping="auto"`` damps (the lattice symbol is
    positive somewhere) is shown too.
(2) 2D Poisson, u = sin(2x) cos(y) + xy, Dirichlet everywhere: on the unit square lattice and
    the unit square jittered (jitter 0.3, seed 0) with n = 21, 41, 81 per axis, and on the unit
    disc (advancing front) with spacing 0.1, 0.05, 0.025; degree 3 at h = 2.0 and degree 5 at
    h = 2.5; kernels wendland_c4, cubic_bspline, quintic_spline. The same on the square lattice
    with ghosts (cell centres, n = 21, 41, 81). Degree 7 at h = 3.5 on the square lattice and
    jittered, n = 41, 61. The unit square with a hole, ``Box([0, 0], [1, 1]) - Disc([0.5, 0.5],
    0.2)``, u = sin(2x) cos(y), Dirichlet on the sides and Neumann on the hole (advancing front,
    spacing 0.05, 0.025; degree 3 at h = 2.0, degree 5 at h = 2.5). Reported: error_max, median
    time_total over --runs (with the solver ``auto`` picks, and with ``solver="sparse_lu"``), and
    nnz of the assembled system A (the stages of ``sphkit.bvp`` up to the boundary stage, run
    once outside the timing).
(3) 3D Poisson, u = sin(2x) cos(y) cos(z) + xyz, Dirichlet everywhere, wendland_c4, degree 3 and
    5 at h = 2.5: the unit cube lattice, n = 12, 16, 20 per axis, and the unit ball (advancing
    front), spacing 0.2, 0.15. Times with the solver ``auto`` picks only; no sparse LU run and no
    nnz count (each would repeat the operators stage, the larger part of a 3D solve).
(4) The rules: for each candidate rule for ``damping="auto"`` on a steady solve, decided from what
    is known before solving (dimension, kernel, degree, h, the sign of the lattice symbol
    ``sphkit.stencil_symbol(kernel, degree=..., hdx=..., dim=...)``, whether the problem has a
    Neumann condition, the boundary treatment, whether the particles are a lattice), over every
    case of (1)-(3): how many it damps, the error ratios in the cases it damps and in those it
    leaves undamped, and the cases where its choice costs more than 2x in error.

Errors are deterministic (same particles, same seed); only the times take the median. The lattice
symbol and the damping strength of every (kernel, degree, h, dim) are computed before the timed
solves (they are cached per process), so that no case's time holds them.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import platform
import statistics
import time

import numpy as np
from machine import cpu_model, report

import sphkit
from sphkit import bvp, geometry
from sphkit.boundary import Condition
from sphkit.damping import damping_strength
from sphkit.pipeline.compose import assemble_system
from sphkit.studies.paper.sweep import h_over_dx, sweep
from sphkit.symbol import lattice_symbol, stencil_symbol

DAMPINGS = ("none", "residual")
ROUND_OFF = 1e-12
#: a second, looser cut: degree 7 at n = 2000 reaches its error plateau at 1e-12..1e-11
NEAR_ROUND_OFF = 1e-10
#: a ratio beyond this factor either way is "changes the answer"
FACTOR = 2.0
KERNELS_1D = tuple(k for k in sphkit.KERNELS if k != "w_eps")
FORMS_1D = (("corrected", 3), ("corrected", 5), ("corrected", 7))
BOUNDARIES_1D = ("rows", "ghost")
PROBLEMS_1D = ("sin", "exp", "mixed")
#: the conditions of the paper's problems (sphkit.studies.paper.problems)
CONDITIONS_1D = {"sin": "Dirichlet", "exp": "Dirichlet", "mixed": "Dirichlet + Neumann"}
NS_1D = (60, 125, 250, 500, 1000, 2000)
NS_1D_QUICK = (60, 250, 1000)

KERNELS_2D = ("wendland_c4", "cubic_bspline", "quintic_spline")
DEGREES_2D = ((3, 2.0), (5, 2.5))
NS_2D = (21, 41, 81)
SPACINGS_2D = (0.1, 0.05, 0.025)
NS_2D_QUICK = (21, 41)
SPACINGS_2D_QUICK = (0.1, 0.05)
DEGREE_7_2D = (7, 3.5)
NS_2D_DEGREE_7 = (41, 61)
NS_2D_DEGREE_7_QUICK = (41,)
SPACINGS_PLATE = (0.05, 0.025)
SPACINGS_PLATE_QUICK = (0.05,)
HOLE = ((0.5, 0.5), 0.2)

KERNELS_3D = ("wendland_c4",)
DEGREES_3D = ((3, 2.5), (5, 2.5))
NS_3D = (12, 16, 20)
SPACINGS_3D = (0.2, 0.15)
NS_3D_QUICK = (12, 16)
SPACINGS_3D_QUICK = (0.2,)


def _now() -> float:
    return time.perf_counter()


@functools.cache
def symbol(kernel: str, degree: int, h: float, dim: int) -> tuple[float, bool]:
    """The lattice symbol's largest value away from theta = 0 and whether it is positive there
    (``not stable``) for the corrected Laplacian of `degree` with `kernel` at h = `h` spacings."""
    s = stencil_symbol(kernel, degree=degree, hdx=h, dim=dim)
    return s.largest, not s.stable


def warm(kernel: str, degree: int, h: float, dim: int) -> None:
    """Fill the caches a solve reads in its plan and operators stages (the lattice symbol, the
    damping strength), so that the first timed solve of (kernel, degree, h, dim) does not pay for them."""
    k = sphkit.kernel(kernel, dim)
    lattice_symbol(k, degree, h)
    damping_strength(k, degree, h)
    symbol(kernel, degree, h, dim)


def stats(ratios: list[float]) -> str:
    """Table cells: count, median, 90th percentile, max, count > FACTOR, min, count < 1 / FACTOR."""
    if not ratios:
        return "| 0 | | | | | | |"
    a = np.array(ratios)
    return (
        f"| {len(a)} | {np.median(a):.3f} | {np.percentile(a, 90):.3f} | {a.max():.3g} | {int(np.sum(a > FACTOR))} "
        f"| {a.min():.3g} | {int(np.sum(a < 1 / FACTOR))} |"
    )


STATS_HEAD = "| count | median | 90th pct | max | count > 2 | min | count < 0.5 |"


# --- 1D: the paper grid ------------------------------------------------------------------


def key(r: dict) -> tuple:
    return (r["problem"], r["kernel"], r["form"], r["boundary"], r["n"])


def run_1d(ns, kernels, runs: int) -> tuple[dict, dict]:
    """{damping: {case: row}} with time_total the median over `runs` (the two dampings
    interleaved run by run), and {damping: seconds of one sweep}."""
    for kern in kernels:
        for _, degree in FORMS_1D:
            warm(kern, degree, h_over_dx(kern, "corrected", degree), 1)
    rows: dict[str, dict] = {d: {} for d in DAMPINGS}
    times: dict[str, dict] = {d: {} for d in DAMPINGS}
    op_times: dict[str, dict] = {d: {} for d in DAMPINGS}
    wall: dict[str, list] = {d: [] for d in DAMPINGS}
    for _ in range(runs):
        for d in DAMPINGS:
            t0 = _now()
            out = sweep(ns, kernels=kernels, forms=FORMS_1D, boundaries=BOUNDARIES_1D, problems=PROBLEMS_1D, damping=d)
            wall[d].append(_now() - t0)
            for r in out:
                rows[d].setdefault(key(r), r)  # errors from the first run: they do not change
                times[d].setdefault(key(r), []).append(r["time_total"])
                op_times[d].setdefault(key(r), []).append(r["time_operators"])
    for d in DAMPINGS:
        for k, r in rows[d].items():
            ts = [t for t in times[d][k] if np.isfinite(t)]
            r["time_total"] = statistics.median(ts) if ts else math.nan
            ts = [t for t in op_times[d][k] if np.isfinite(t)]
            r["time_operators"] = statistics.median(ts) if ts else math.nan
    return rows, {d: statistics.median(w) for d, w in wall.items()}


def degree_of(form: str) -> int:
    return int(form.removeprefix("corrected"))


def positive_1d(kernel: str, form: str) -> bool:
    """Whether the lattice symbol is positive somewhere at the sweep's h (where auto damps)."""
    degree = degree_of(form)
    return symbol(kernel, degree, h_over_dx(kernel, "corrected", degree), 1)[1]


def fmt_case(k: tuple) -> str:
    p, kern, form, b, n = k
    return f"{p} | {kern} | {form} | {b} | {n}"


def report_1d(rows: dict, wall: dict, ns, runs: int) -> list[str]:
    none, res = rows["none"], rows["residual"]
    cases = sorted(none)
    both = [k for k in cases if none[k]["status"] == "ok" and res[k]["status"] == "ok"]
    only = [k for k in cases if (none[k]["status"] == "ok") != (res[k]["status"] == "ok")]
    neither = [k for k in cases if none[k]["status"] != "ok" and res[k]["status"] != "ok"]
    ratio = {k: res[k]["error_max"] / none[k]["error_max"] if none[k]["error_max"] > 0 else math.inf for k in both}
    roundoff = {k for k in both if min(none[k]["error_max"], res[k]["error_max"]) < ROUND_OFF}
    clean = [k for k in both if k not in roundoff]
    auto = {(kern, form): positive_1d(kern, form) for (_, kern, form, _, _) in cases}

    lines = [
        f"## 1D paper grid: {len(KERNELS_1D)} kernels x corrected 3/5/7 x rows/ghost x n = "
        f"{', '.join(map(str, ns))} x {len(PROBLEMS_1D)} problems = {len(cases)} cases per damping",
        "",
        f"Both solve: {len(both)}; only one solves: {len(only)}; neither: {len(neither)}. "
        f"Either error < {ROUND_OFF:g} (round-off, ratio is noise): {len(roundoff)} of the {len(both)}.",
        "",
        "Ratio error_max(residual) / error_max(none):",
        "",
        f"| cases {STATS_HEAD}",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
        f"| all both-ok {stats([ratio[k] for k in both])}",
        f"| without round-off {stats([ratio[k] for k in clean])}",
        f"| without either error < {NEAR_ROUND_OFF:g} (the n = 2000 plateau) "
        f"{stats([ratio[k] for k in both if min(none[k]['error_max'], res[k]['error_max']) >= NEAR_ROUND_OFF])}",
    ]
    for form in ("corrected3", "corrected5", "corrected7"):
        lines.append(f"| {form}, without round-off {stats([ratio[k] for k in clean if k[2] == form])}")
    for b in BOUNDARIES_1D:
        lines.append(f"| boundary {b}, without round-off {stats([ratio[k] for k in clean if k[3] == b])}")
    lines.append(f"| where auto damps, without round-off {stats([ratio[k] for k in clean if auto[(k[1], k[2])]])}")
    lines.append(
        f"| where auto does not damp, without round-off {stats([ratio[k] for k in clean if not auto[(k[1], k[2])]])}"
    )

    lines += [
        "",
        "By problem, boundary treatment, form and the sign of the lattice symbol (round-off excluded; "
        "sin and exp are Dirichlet at both ends, mixed has a Neumann right end):",
        "",
        f"| problem | conditions | boundary | form | symbol {STATS_HEAD}",
        "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for p in PROBLEMS_1D:
        for b in BOUNDARIES_1D:
            for _, degree in FORMS_1D:
                for sign in (False, True):
                    ks = [
                        k
                        for k in clean
                        if k[0] == p and k[3] == b and k[2] == f"corrected{degree}" and auto[(k[1], k[2])] == sign
                    ]
                    if ks:
                        lines.append(
                            f"| {p} | {CONDITIONS_1D[p]} | {b} | corrected{degree} | {'> 0' if sign else '<= 0'} "
                            f"{stats([ratio[k] for k in ks])}"
                        )

    lines += ["", 'Where `damping="auto"` damps (lattice symbol positive at the sweep\'s h; its largest value):', ""]
    lines += ["| kernel | " + " | ".join(f"corrected{d} (h/dx)" for _, d in FORMS_1D) + " |", "|---|---|---|---|"]
    for kern in KERNELS_1D:
        cells = []
        for _, d in FORMS_1D:
            h = h_over_dx(kern, "corrected", d)
            largest = symbol(kern, d, h, 1)[0]
            cells.append(f"{'damps' if auto[(kern, f'corrected{d}')] else 'no'} ({h:.3g}; {largest:+.2g})")
        lines.append(f"| {kern} | " + " | ".join(cells) + " |")

    worst = sorted(clean, key=lambda k: -ratio[k])[:20]
    lines += [
        "",
        "Worst 20 ratios (round-off excluded):",
        "",
        "| problem | kernel | form | boundary | n | error none | error residual | ratio | auto damps |",
        "|---|---|---|---|---:|---:|---:|---:|---|",
    ]
    for k in worst:
        lines.append(
            f"| {fmt_case(k)} | {none[k]['error_max']:.3e} | {res[k]['error_max']:.3e} | {ratio[k]:.3g} "
            f"| {'yes' if auto[(k[1], k[2])] else 'no'} |"
        )
    best = sorted(clean, key=lambda k: ratio[k])[:12]
    lines += ["", "Best 12 ratios (round-off excluded):", ""]
    lines += ["| problem | kernel | form | boundary | n | error none | error residual | ratio | auto damps |"]
    lines += ["|---|---|---|---|---:|---:|---:|---:|---|"]
    for k in best:
        lines.append(
            f"| {fmt_case(k)} | {none[k]['error_max']:.3e} | {res[k]['error_max']:.3e} | {ratio[k]:.3g} "
            f"| {'yes' if auto[(k[1], k[2])] else 'no'} |"
        )
    worst_ro = sorted(roundoff, key=lambda k: -ratio[k])[:8]
    if worst_ro:
        lines += ["", f"Largest ratios among the round-off cases (either error < {ROUND_OFF:g}; noise):", ""]
        lines += ["| problem | kernel | form | boundary | n | error none | error residual | ratio |"]
        lines += ["|---|---|---|---|---:|---:|---:|---:|"]
        for k in worst_ro:
            lines.append(f"| {fmt_case(k)} | {none[k]['error_max']:.3e} | {res[k]['error_max']:.3e} | {ratio[k]:.3g} |")

    lines += ["", f"Cases that fail with one damping and not the other ({len(only)}):", ""]
    if only:
        lines += ["| problem | kernel | form | boundary | n | none | residual |", "|---|---|---|---|---:|---|---|"]
        for k in only:
            cell = lambda r: f"{r['error_max']:.3e}" if r["status"] == "ok" else r["message"][:160]  # noqa: E731
            lines.append(f"| {fmt_case(k)} | {cell(none[k])} | {cell(res[k])} |")
    else:
        lines.append("none.")
    if neither:
        lines += ["", f"Cases that fail with both ({len(neither)}):", ""]
        for k in neither[:10]:
            lines.append(f"- {fmt_case(k).replace(' | ', ', ')}: none: {none[k]['message'][:120]}")
    warn = [k for k in both if bool(res[k]["message"]) != bool(none[k]["message"])]
    if warn:
        lines += ["", f"Cases where only one damping warns ({len(warn)}; first 4):", ""]
        for k in warn[:4]:
            lines.append(
                f"- {fmt_case(k).replace(' | ', ', ')}: none: {none[k]['message'][:100] or '-'}; "
                f"residual: {res[k]['message'][:100] or '-'}"
            )

    tr = {k: res[k]["time_total"] / none[k]["time_total"] for k in both}
    lines += [
        "",
        f"Time ratio time_total(residual) / time_total(none), per case the median of {runs} runs:",
        "",
        "| n | cases | median | 90th pct | median time none (ms) | median time residual (ms) "
        "| operators stage none (ms) | operators stage residual (ms) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n in [*ns, "all"]:
        ks = [k for k in both if n == "all" or k[4] == n]
        if not ks:
            continue
        a = np.array([tr[k] for k in ks])
        tn = np.median([none[k]["time_total"] for k in ks]) * 1e3
        trs = np.median([res[k]["time_total"] for k in ks]) * 1e3
        on = np.median([none[k]["time_operators"] for k in ks]) * 1e3
        ors = np.median([res[k]["time_operators"] for k in ks]) * 1e3
        lines.append(
            f"| {n} | {len(ks)} | {np.median(a):.2f} | {np.percentile(a, 90):.2f} | {tn:.2f} | {trs:.2f} "
            f"| {on:.2f} | {ors:.2f} |"
        )
    lines += [
        "",
        f"Whole sweep (median of {runs}): none {wall['none']:.2f} s, residual {wall['residual']:.2f} s "
        f"(ratio {wall['residual'] / wall['none']:.2f}).",
    ]
    return lines


def cases_1d(rows: dict) -> list[dict]:
    """The 1D rows as the rule section's cases."""
    out = []
    for k in sorted(rows["none"]):
        p, kern, form, b, _ = k
        degree = degree_of(form)
        h = h_over_dx(kern, "corrected", degree)
        largest, positive = symbol(kern, degree, h, 1)
        pair = {}
        for d in DAMPINGS:
            r = rows[d][k]
            pair[d] = {"status": r["status"], "error": r["error_max"], "time": r["time_total"], "message": r["message"]}
        out.append(
            {
                "section": "1D paper grid",
                "case": fmt_case(k),
                "dim": 1,
                "kernel": kern,
                "degree": degree,
                "h": h,
                "layout": "lattice",
                "boundary": b,
                "neumann": CONDITIONS_1D[p] != "Dirichlet",
                "largest": largest,
                "positive": positive,
                **pair,
            }
        )
    return out


# --- 2D and 3D Poisson -----------------------------------------------------------------------


def u2(p):
    return np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) + p[:, 0] * p[:, 1]


def f2(p):
    return -5 * np.sin(2 * p[:, 0]) * np.cos(p[:, 1])


def u_plate(p):
    return np.sin(2 * p[:, 0]) * np.cos(p[:, 1])


def f_plate(p):
    return -5 * u_plate(p)


def dudn_hole(p):
    """du/dn on the hole, n the domain's outward normal (toward the hole's centre)."""
    d = p - np.asarray(HOLE[0])
    n = -d / np.linalg.norm(d, axis=1)[:, None]
    ux = 2 * np.cos(2 * p[:, 0]) * np.cos(p[:, 1])
    uy = -np.sin(2 * p[:, 0]) * np.sin(p[:, 1])
    return ux * n[:, 0] + uy * n[:, 1]


def u3(p):
    return np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) * np.cos(p[:, 2]) + p[:, 0] * p[:, 1] * p[:, 2]


def f3(p):
    return -6 * np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) * np.cos(p[:, 2])


SQUARE = bvp.Problem(
    dim=2,
    domain=[(0.0, 1.0), (0.0, 1.0)],
    rhs=f2,
    boundary={s: Condition("dirichlet", u2) for s in ("left", "right", "bottom", "top")},
    exact=u2,
    name="square",
)
DISC = bvp.Problem(
    dim=2,
    domain=geometry.Disc([0.0, 0.0], 1.0),
    rhs=f2,
    boundary={"outer": Condition("dirichlet", u2)},
    exact=u2,
    name="disc",
)
PLATE = bvp.Problem(
    dim=2,
    domain=geometry.Box([0.0, 0.0], [1.0, 1.0]) - geometry.Disc(list(HOLE[0]), HOLE[1]).rename(outer="hole"),
    rhs=f_plate,
    boundary={
        **{s: Condition("dirichlet", u_plate) for s in ("left", "right", "bottom", "top")},
        "hole": Condition("neumann", dudn_hole),
    },
    exact=u_plate,
    name="plate with a hole",
)
CUBE = bvp.Problem(
    dim=3,
    domain=[(0.0, 1.0)] * 3,
    rhs=f3,
    boundary={s: Condition("dirichlet", u3) for s in ("left", "right", "bottom", "top", "back", "front")},
    exact=u3,
    name="cube",
)
BALL = bvp.Problem(
    dim=3,
    domain=geometry.Ball([0.0, 0.0, 0.0], 1.0),
    rhs=f3,
    boundary={"outer": Condition("dirichlet", u3)},
    exact=u3,
    name="ball",
)


def system_nnz(problem, method) -> int:
    """nnz of A as solve_bvp assembles it (the stages up to the boundary stage)."""
    return int(assemble_system(problem, method).A.nnz)


def case(section, domain, kern, degree, h, size, problem, layout, boundary="rows") -> dict:
    """One 2D or 3D case: the Method's keywords from the layout ("lattice", "jittered": 0.3, seed
    0, or "front": `size` is the spacing) and the boundary treatment."""
    if layout == "front":
        kw = {"spacing": size}
    else:
        kw = {"n": size, "boundary": boundary}
        if layout == "jittered":
            kw.update(layout="jittered", jitter=0.3, seed=0)
    return {
        "section": section,
        "domain": domain,
        "kernel": kern,
        "degree": degree,
        "h": h,
        "size": size,
        "problem": problem,
        "kw": kw,
        "layout": layout,
        "boundary": boundary,
        "neumann": any(c.kind == "neumann" for c in problem.boundary.values()),
        "dim": problem.dim,
    }


SECTION_2D = "2D Poisson, Dirichlet"
SECTION_GHOST = "2D Poisson, Dirichlet, ghosts"
SECTION_DEGREE_7 = "2D Poisson, Dirichlet, degree 7 at h = 3.5"
SECTION_PLATE = "2D plate with a hole, Neumann on the hole"
SECTION_3D = "3D Poisson, Dirichlet"


def cases_2d(quick: bool) -> list[dict]:
    ns = NS_2D_QUICK if quick else NS_2D
    spacings = SPACINGS_2D_QUICK if quick else SPACINGS_2D
    out = []
    for domain, layout in (
        ("square lattice", "lattice"),
        ("square jittered 0.3", "jittered"),
        ("disc (front)", "front"),
    ):
        for kern in KERNELS_2D:
            for degree, h in DEGREES_2D:
                for size in spacings if layout == "front" else ns:
                    out.append(
                        case(SECTION_2D, domain, kern, degree, h, size, DISC if layout == "front" else SQUARE, layout)
                    )
    for kern in KERNELS_2D:
        for degree, h in DEGREES_2D:
            for n in ns:
                out.append(
                    case(SECTION_GHOST, "square lattice, ghosts", kern, degree, h, n, SQUARE, "lattice", "ghost")
                )
    degree, h = DEGREE_7_2D
    for domain, layout in (("square lattice", "lattice"), ("square jittered 0.3", "jittered")):
        for kern in KERNELS_2D:
            for n in NS_2D_DEGREE_7_QUICK if quick else NS_2D_DEGREE_7:
                out.append(case(SECTION_DEGREE_7, domain, kern, degree, h, n, SQUARE, layout))
    for kern in KERNELS_2D:
        for degree, h in DEGREES_2D:
            for spacing in SPACINGS_PLATE_QUICK if quick else SPACINGS_PLATE:
                out.append(case(SECTION_PLATE, "plate with a hole (front)", kern, degree, h, spacing, PLATE, "front"))
    return out


def cases_3d(quick: bool) -> list[dict]:
    out = []
    for kern in KERNELS_3D:
        for degree, h in DEGREES_3D:
            for n in NS_3D_QUICK if quick else NS_3D:
                out.append(case(SECTION_3D, "cube lattice", kern, degree, h, n, CUBE, "lattice"))
            for spacing in SPACINGS_3D_QUICK if quick else SPACINGS_3D:
                out.append(case(SECTION_3D, "ball (front)", kern, degree, h, spacing, BALL, "front"))
    return out


def run_nd(cases: list[dict], runs: int, *, lu: bool = True, nnz: bool = True) -> list[dict]:
    """Solve every case with each damping: the error, the median time over `runs` (and, with
    `lu`, with ``solver="sparse_lu"``; with `nnz`, the nnz of A)."""
    for c in cases:
        warm(c["kernel"], c["degree"], c["h"], c["dim"])
    out = []
    for c in cases:
        largest, positive = symbol(c["kernel"], c["degree"], c["h"], c["dim"])
        row = {k: v for k, v in c.items() if k not in ("problem", "kw")}
        row.update(largest=largest, positive=positive)
        for d in DAMPINGS:
            method = bvp.Method(kernel=c["kernel"], degree=c["degree"], hdx=c["h"], damping=d, **c["kw"])
            times = []
            try:
                for _ in range(runs):
                    r = bvp.solve_bvp(c["problem"], method)
                    times.append(r.times["total"])
                row[d] = {
                    "status": "ok",
                    "error": r.errors["max"],
                    "time": statistics.median(times),
                    "particles": r.n_unknowns,
                    "solver": r.solver,
                    "warnings": r.warnings,
                    "message": "; ".join(r.warnings),
                }
                if lu:
                    lu_method = bvp.Method(
                        kernel=c["kernel"], degree=c["degree"], hdx=c["h"], damping=d, solver="sparse_lu", **c["kw"]
                    )
                    row[d]["time_lu"] = statistics.median(
                        [bvp.solve_bvp(c["problem"], lu_method).times["total"] for _ in range(runs)]
                    )
                if nnz:
                    row[d]["nnz"] = system_nnz(c["problem"], method)
            except (ValueError, sphkit.SphkitError, MemoryError) as exc:
                row[d] = {"status": "error", "message": f"{type(exc).__name__}: {exc}"}
        row["case"] = f"{row['domain']} | {row['kernel']} | {row['degree']} | {row['size']:g}"
        out.append(row)
    return out


def report_nd(rows: list[dict], runs: int, title: str) -> list[str]:
    """One 2D or 3D section's table; the sparse LU and nnz columns hold "-" where not measured."""
    h = sorted({(r["degree"], r["h"]) for r in rows})
    lines = [
        f"## {title} ({', '.join(f'degree {d} at h = {x:g} dx' for d, x in h)})",
        "",
        f"Times: time_total, median of {runs} runs, with the solver `auto` picks (its choice can differ between the "
        "two systems; a GMRES that does not converge falls back to a factorisation inside the time, marked `*`) "
        'and with `solver="sparse_lu"` for both. Errors: with `auto`. nnz: of the assembled A (equation and '
        "boundary rows); `-`: not measured. symbol: the lattice symbol's largest value away from theta = 0.",
        "",
        "| domain | kernel | degree | n / dx | symbol | particles | error none | error residual | ratio | time none (s) "
        "| time residual (s) | time ratio | sparse LU: time none (s) | time residual (s) | ratio "
        "| nnz none | nnz residual | nnz ratio | solver (auto) none / residual |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    notes = []
    ratios, tratios, nratios, luratios = [], [], [], []
    for r in rows:
        a, b = r["none"], r["residual"]
        head = f"| {r['domain']} | {r['kernel']} | {r['degree']} | {r['size']:g} | {r['largest']:+.2g} "
        if a["status"] != "ok" or b["status"] != "ok":
            ca = f"{a['error']:.2e}" if a["status"] == "ok" else "FAILED"
            cb = f"{b['error']:.2e}" if b["status"] == "ok" else "FAILED"
            parts = a.get("particles", b.get("particles", ""))
            lines.append(f"{head}| {parts} | {ca} | {cb} |" + " |" * 10)
            for d, x in (("none", a), ("residual", b)):
                if x["status"] != "ok":
                    notes.append(
                        f"- {r['domain']}, {r['kernel']}, degree {r['degree']}, {r['size']:g}, {d}: {x['message'][:200]}"
                    )
            continue
        ratio = b["error"] / a["error"]
        tratio = b["time"] / a["time"]
        ratios.append(ratio)
        tratios.append(tratio)
        lu = "| - | - | - "
        if "time_lu" in a:
            luratio = b["time_lu"] / a["time_lu"]
            luratios.append(luratio)
            lu = f"| {a['time_lu']:.3f} | {b['time_lu']:.3f} | {luratio:.2f} "
        nz = "| - | - | - "
        if "nnz" in a:
            nratio = b["nnz"] / a["nnz"]
            nratios.append(nratio)
            nz = f"| {a['nnz']:,} | {b['nnz']:,} | {nratio:.2f} "
        solver = " / ".join(
            x["solver"] + ("*" if any("did not converge" in w for w in x["warnings"]) else "") for x in (a, b)
        )
        flag = " **" if ratio > FACTOR or ratio < 1 / FACTOR else ""
        lines.append(
            f"{head}| {a['particles']} | {a['error']:.2e} | {b['error']:.2e} | {ratio:.3g}{flag} | {a['time']:.3f} "
            f"| {b['time']:.3f} | {tratio:.2f} {lu}{nz}| {solver} |"
        )
        for d, x in (("none", a), ("residual", b)):
            for w in x["warnings"]:
                if "amplifies a mode" in w:  # the lattice symbol's warning: the symbol column shows it
                    continue
                notes.append(
                    f"- {r['domain']}, {r['kernel']}, degree {r['degree']}, {r['size']:g}, {d} warns: {w[:160]}"
                )
    if ratios:
        a = np.array(ratios)
        summary = (
            f"Summary over {len(a)} cases both solve: error ratio median {np.median(a):.3f}, max {a.max():.3g}, "
            f"count > 2: {int(np.sum(a > FACTOR))}, min {a.min():.3g}, count < 0.5: {int(np.sum(a < 1 / FACTOR))}; "
            f"time ratio median {np.median(tratios):.2f} (max {max(tratios):.2f})"
        )
        if luratios:
            summary += f"; with solver sparse_lu, time ratio median {np.median(luratios):.2f} (max {max(luratios):.2f})"
        if nratios:
            summary += f"; nnz ratio median {np.median(nratios):.2f} (max {max(nratios):.2f})"
        lines += ["", summary + ". `**` marks a ratio > 2 or < 0.5."]
    lines += ["", "Not listed: the lattice symbol's warning, which `none` gives in every case with a positive symbol."]
    if notes:
        lines += ["", "Failures and other warnings:", "", *notes]
    return lines


# --- the rules -------------------------------------------------------------------------------


def neumann_or_not_lattice(c: dict) -> bool:
    return c["neumann"] or c["layout"] != "lattice"


#: candidate rules for damping="auto" on a steady solve: from what is known before solving. B is the
#: rule docs/damping_study.md recommends; C adds a clause read off these same errors (not independent)
RULES: dict[str, object] = {
    'never (damping="none")': lambda c: False,
    "always": lambda c: True,
    "P: the lattice symbol is positive (auto today)": lambda c: c["positive"],
    "A: P and (a Neumann condition, or particles not a lattice)": lambda c: c["positive"] and neumann_or_not_lattice(c),
    "B: ghosts, or A": lambda c: c["boundary"] == "ghost" or (c["positive"] and neumann_or_not_lattice(c)),
    "C: ghosts, or P and (a Neumann condition, particles not a lattice, or degree 7)": lambda c: (
        c["boundary"] == "ghost" or (c["positive"] and (neumann_or_not_lattice(c) or c["degree"] >= 7))
    ),
}
#: the rules whose misses are listed case by case
DETAILED = ("B: ghosts, or A", "C: ghosts, or P and (a Neumann condition, particles not a lattice, or degree 7)")


def both_ok(c: dict) -> bool:
    return c["none"]["status"] == "ok" and c["residual"]["status"] == "ok"


def ratio_of(c: dict) -> float:
    return c["residual"]["error"] / c["none"]["error"] if c["none"]["error"] > 0 else math.inf


def meaningful(c: dict, cut: float = ROUND_OFF) -> bool:
    """Both solve and neither error is below `cut` (below it the ratio is round-off noise)."""
    return both_ok(c) and min(c["none"]["error"], c["residual"]["error"]) >= cut


def summary(cs: list[dict]) -> str:
    """Cells: count, median, 10th and 90th percentile, min, max of the error ratio, count > 2,
    count < 0.5, median time ratio."""
    if not cs:
        return "| 0 | | | | | | | | |"
    a = np.array([ratio_of(c) for c in cs])
    t = np.array([c["residual"]["time"] / c["none"]["time"] for c in cs])
    return (
        f"| {len(a)} | {np.median(a):.3g} | {np.percentile(a, 10):.3g} | {np.percentile(a, 90):.3g} | {a.min():.3g} "
        f"| {a.max():.3g} | {int(np.sum(a > FACTOR))} | {int(np.sum(a < 1 / FACTOR))} | {np.median(t):.2f} |"
    )


SUMMARY_HEAD = (
    "| count | median | 10th pct | 90th pct | min | max | count > 2 | count < 0.5 | median time ratio |\n"
    "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def describe(c: dict) -> str:
    """The case in one table cell."""
    return f"{c['section']}: {c['case'].replace(' | ', ', ')} (symbol {c['largest']:+.2g})"


def case_table(title: str, cases: list) -> list[str]:
    """Markdown lines: `title` with the count, and a table of the cases' errors (or "none.")."""
    lines = ["", f"{title} ({len(cases)}):", ""]
    if not cases:
        return [*lines, "none."]
    lines += ["| case | error none | error residual | ratio |", "|---|---:|---:|---:|"]
    for c in cases:
        lines.append(f"| {describe(c)} | {c['none']['error']:.3e} | {c['residual']['error']:.3e} | {ratio_of(c):.3g} |")
    return lines


def report_rules(cases: list[dict]) -> list[str]:
    failed = [c for c in cases if not both_ok(c)]
    lines = [
        f"## Rules for damping a steady solve, over the {len(cases)} cases above",
        "",
        "Each rule decides from what is known before solving. Ratio: error_max(residual) / error_max(none); "
        f"round-off cases (either error < {ROUND_OFF:g}) are left out of the statistics. "
        "'damped' are the cases the rule damps (the ratio is what damping gave them), 'undamped' those it leaves "
        "undamped (the ratio is what damping would have given them: below 0.5 leaving it off costs more than 2x).",
        "",
        "| rule | damps | damped: count | median | 10th pct | 90th pct | min | max | > 2 | < 0.5 | time ratio "
        "| undamped: count | median | 10th pct | 90th pct | min | max | > 2 | < 0.5 | time ratio |",
        "|---|---:|" + "---:|" * 18,
    ]
    clean = [c for c in cases if meaningful(c)]
    for name, rule in RULES.items():
        damps = sum(1 for c in cases if rule(c))
        on = summary([c for c in clean if rule(c)]).removeprefix("| ")
        off = summary([c for c in clean if not rule(c)]).removeprefix("| ")
        lines.append(f"| {name} | {damps} of {len(cases)} | {on[:-2]} | {off}")
    lines += [
        "",
        f"The same without the cases where either error < {NEAR_ROUND_OFF:g} (the degree-7 plateau):",
        "",
        "| rule | damped: count | median | 10th pct | 90th pct | min | max | > 2 | < 0.5 | time ratio "
        "| undamped: count | median | 10th pct | 90th pct | min | max | > 2 | < 0.5 | time ratio |",
        "|---|" + "---:|" * 18,
    ]
    loose = [c for c in cases if meaningful(c, NEAR_ROUND_OFF)]
    for name, rule in RULES.items():
        on = summary([c for c in loose if rule(c)]).removeprefix("| ")
        off = summary([c for c in loose if not rule(c)]).removeprefix("| ")
        lines.append(f"| {name} | {on[:-2]} | {off}")

    def klass(c: dict) -> str:
        parts = [
            "ghosts" if c["boundary"] == "ghost" else "rows",
            "Neumann" if c["neumann"] else "Dirichlet",
            c["layout"],
            "> 0" if c["positive"] else "<= 0",
        ]
        return " | ".join(parts)

    lines += [
        "",
        "The cases with a positive symbol by its largest value (round-off left out): does the size of the symbol "
        "tell where damping matters?",
        "",
        "| boundary, conditions, particles | symbol | " + SUMMARY_HEAD.split("\n")[0].removeprefix("| "),
        "|---|---|" + SUMMARY_HEAD.split("\n")[1].removeprefix("|"),
    ]
    bins = ((0.0, 1e-3), (1e-3, 1e-2), (1e-2, math.inf))
    lattice_dirichlet = (
        "lattice, Dirichlet, rows",
        lambda c: not neumann_or_not_lattice(c) and c["boundary"] == "rows",
    )
    other = ("Neumann, not a lattice, or ghosts", lambda c: not lattice_dirichlet[1](c))
    for label, where in (lattice_dirichlet, other):
        for lo, hi in bins:
            cs = [c for c in clean if c["positive"] and where(c) and lo < c["largest"] <= hi]
            lines.append(f"| {label} | ({lo:g}, {hi:g}] {summary(cs)}")

    names = list(RULES)[-3:]
    lines += [
        "",
        "By section and class of case (round-off left out), with what the last three rules do there:",
        "",
        "| section | boundary | conditions | particles | symbol | degree | "
        + " | ".join(n[0] for n in names)
        + " "
        + SUMMARY_HEAD.split("\n")[0],
        "|---|---|---|---|---|---:|" + "---|" * len(names) + SUMMARY_HEAD.split("\n")[1].removeprefix("|"),
    ]
    groups: dict[tuple, list] = {}
    for c in clean:
        groups.setdefault((c["section"], klass(c), c["degree"]), []).append(c)
    for (section, k, degree), cs in sorted(groups.items()):
        doing = " | ".join("damps" if RULES[n](cs[0]) else "-" for n in names)
        lines.append(f"| {section} | {k} | {degree} | {doing} {summary(cs)}")

    for name in DETAILED:
        rule = RULES[name]
        lost = sorted((c for c in clean if not rule(c) and ratio_of(c) < 1 / FACTOR), key=ratio_of)
        hurt = sorted((c for c in clean if rule(c) and ratio_of(c) > FACTOR), key=lambda c: -ratio_of(c))
        lines += case_table(f"Cases rule {name} leaves undamped where damping lowers the error more than 2x", lost)
        lines += case_table(f"Cases rule {name} damps where damping raises the error more than 2x", hurt)
    lines += ["", f"Cases either damping fails to solve ({len(failed)}):", ""]
    if failed:
        for c in failed:
            msgs = "; ".join(f"{d}: {c[d]['message'][:200]}" for d in DAMPINGS if c[d]["status"] != "ok")
            lines.append(f"- {describe(c)}: {msgs}")
    else:
        lines.append("none.")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=3, help="timing runs per case (median)")
    parser.add_argument("--quick", action="store_true", help="n = 60, 250, 1000 in 1D; fewer sizes in 2D and 3D")
    parser.add_argument("--only", choices=["1d", "2d", "3d"], default=None)
    parser.add_argument("--out", default=None, help="write the Markdown here too")
    parser.add_argument("--json", default=None, help="write every case (features, errors, times) here as JSON")
    args = parser.parse_args()
    load_start = os.getloadavg()
    t0 = _now()
    body: list[str] = []
    cases: list[dict] = []
    seconds: dict[str, float] = {}
    if args.only in (None, "1d"):
        t = _now()
        ns = NS_1D_QUICK if args.quick else NS_1D
        rows, wall = run_1d(ns, KERNELS_1D, args.runs)
        body += [*report_1d(rows, wall, ns, args.runs), ""]
        cases += cases_1d(rows)
        seconds["1D"] = _now() - t
    nd = []
    if args.only in (None, "2d"):
        t = _now()
        nd += run_nd(cases_2d(args.quick), args.runs)
        seconds["2D"] = _now() - t
    if args.only in (None, "3d"):
        t = _now()
        nd += run_nd(cases_3d(args.quick), args.runs, lu=False, nnz=False)
        seconds["3D"] = _now() - t
    for section in dict.fromkeys(r["section"] for r in nd):
        body += [*report_nd([r for r in nd if r["section"] == section], args.runs, section), ""]
    cases += nd
    body += report_rules(cases)
    elapsed = _now() - t0
    load_end = os.getloadavg()
    threads = {v: os.environ.get(v, "unset") for v in ("RAYON_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    cmd = "PYTHONPATH=python python bench/damping.py" + (f" --runs {args.runs}") + (" --quick" if args.quick else "")
    cmd += f" --only {args.only}" if args.only else ""
    lines = [
        f"Command: `{cmd}`  ",
        f"Machine: {cpu_model()}, nproc = {os.cpu_count()}; "
        + ", ".join(f"{k}={v}" for k, v in threads.items())
        + f"; Python {platform.python_version()}, numpy {np.__version__}; load average {load_start[0]:.1f} at the "
        f"start, {load_end[0]:.1f} at the end; {elapsed:.0f} s in all ("
        + ", ".join(f"{k} {v:.0f} s" for k, v in seconds.items())
        + ").",
        "",
        *body,
    ]
    report(lines, args.out)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(cases, f, indent=1, default=lambda x: x.item() if hasattr(x, "item") else str(x))


if __name__ == "__main__":
    main()
