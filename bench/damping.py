"""Residual damping against none, in the same run: boundary-value errors and run times of the
corrected Laplacian with ``Method(damping="none")`` and ``Method(damping="residual")``.

    PYTHONPATH=python python bench/damping.py [--runs 3] [--quick] [--only 1d|2d] [--out FILE]

(1) 1D, the paper grid (``sphkit.paper.sweep.sweep``): every kernel of ``sphkit.KERNELS`` but
    ``w_eps``, the corrected forms of degree 3, 5 and 7 (h by the sweep's fixed rule), boundary
    rows and ghosts, n = 60 .. 2000, the three problems (sin, exp, mixed). Reported: the ratio
    error_max(residual) / error_max(none) over the cases both solve (median, 90th percentile,
    max, how many exceed 2), with and without the cases where either error is at round-off
    (< 1e-12, where the ratio is noise; also < 1e-10); the worst cases; the cases one solves and the other
    does not; and time_total(residual) / time_total(none), each time the median over --runs.
    Which cases ``damping="auto"`` would damp (the lattice symbol is unstable) is shown too.
(2) 2D Poisson, u = sin(2x) cos(y) + xy, Dirichlet everywhere: on the unit square lattice and
    the unit square jittered (jitter 0.3, seed 0) with n = 21, 41, 81 per axis, and on the unit
    disc (advancing front) with spacing 0.1, 0.05, 0.025; degree 3 at h = 2.0 and degree 5 at
    h = 2.5; kernels wendland_c4, cubic_bspline, quintic_spline. Reported: error_max, median
    time_total over --runs (with the solver ``auto`` picks, and with ``solver="sparse_lu"``), and nnz of the assembled system A (the stages of ``sphkit.bvp`` up
    to the boundary stage, run once outside the timing).

Errors are deterministic (same particles, same seed); only the times take the median.
"""

from __future__ import annotations

import argparse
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
from sphkit.paper.sweep import h_over_dx, sweep
from sphkit.pipeline import Run
from sphkit.symbol import stencil_symbol

DAMPINGS = ("none", "residual")
ROUND_OFF = 1e-12
#: a second, looser cut: degree 7 at n = 2000 reaches its error plateau at 1e-12..1e-11
NEAR_ROUND_OFF = 1e-10
KERNELS_1D = tuple(k for k in sphkit.KERNELS if k != "w_eps")
FORMS_1D = (("corrected", 3), ("corrected", 5), ("corrected", 7))
BOUNDARIES_1D = ("rows", "ghost")
PROBLEMS_1D = ("sin", "exp", "mixed")
NS_1D = (60, 125, 250, 500, 1000, 2000)
NS_1D_QUICK = (60, 250, 1000)

KERNELS_2D = ("wendland_c4", "cubic_bspline", "quintic_spline")
DEGREES_2D = ((3, 2.0), (5, 2.5))
NS_2D = (21, 41, 81)
SPACINGS_2D = (0.1, 0.05, 0.025)
NS_2D_QUICK = (21, 41)
SPACINGS_2D_QUICK = (0.1, 0.05)


# --- 1D: the paper grid ------------------------------------------------------------------


def key(r: dict) -> tuple:
    return (r["problem"], r["kernel"], r["form"], r["boundary"], r["n"])


def run_1d(ns, kernels, runs: int) -> tuple[dict, dict]:
    """{damping: {case: row}} with time_total the median over `runs` (the two dampings
    interleaved run by run), and {damping: seconds of one sweep}."""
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


def _now() -> float:
    return time.perf_counter()


def auto_damps(kernel: str, form: str) -> bool:
    degree = int(form.removeprefix("corrected"))
    h = h_over_dx(kernel, "corrected", degree)
    return not stencil_symbol(sphkit.kernel(kernel, 1), degree, h, 1).stable


def stats(ratios: list[float]) -> str:
    if not ratios:
        return "| 0 | | | | | |"
    a = np.array(ratios)
    return (
        f"| {len(a)} | {np.median(a):.3f} | {np.percentile(a, 90):.3f} | {a.max():.3g} | {int(np.sum(a > 2))} "
        f"| {a.min():.3g} |"
    )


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
    auto = {(kern, form): auto_damps(kern, form) for (_, kern, form, _, _) in cases}

    lines = [
        f"## 1D paper grid: {len(KERNELS_1D)} kernels x corrected 3/5/7 x rows/ghost x n = "
        f"{', '.join(map(str, ns))} x {len(PROBLEMS_1D)} problems = {len(cases)} cases per damping",
        "",
        f"Both solve: {len(both)}; only one solves: {len(only)}; neither: {len(neither)}. "
        f"Either error < {ROUND_OFF:g} (round-off, ratio is noise): {len(roundoff)} of the {len(both)}.",
        "",
        "Ratio error_max(residual) / error_max(none):",
        "",
        "| cases | count | median | 90th pct | max | count > 2 | min |",
        "|---|---:|---:|---:|---:|---:|---:|",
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

    lines += ["", 'Where `damping="auto"` damps (lattice symbol unstable at the sweep\'s h):', ""]
    lines += ["| kernel | " + " | ".join(f"corrected{d} (h/dx)" for _, d in FORMS_1D) + " |", "|---|---|---|---|"]
    for kern in KERNELS_1D:
        cells = []
        for _, d in FORMS_1D:
            cells.append(
                f"{'damps' if auto[(kern, f'corrected{d}')] else 'no'} ({h_over_dx(kern, 'corrected', d):.3g})"
            )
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
    best = sorted(clean, key=lambda k: ratio[k])[:8]
    lines += ["", "Best 8 ratios (round-off excluded):", ""]
    lines += ["| problem | kernel | form | boundary | n | error none | error residual | ratio |"]
    lines += ["|---|---|---|---|---:|---:|---:|---:|"]
    for k in best:
        lines.append(f"| {fmt_case(k)} | {none[k]['error_max']:.3e} | {res[k]['error_max']:.3e} | {ratio[k]:.3g} |")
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
        lines += ["", f"Cases where only one damping warns ({len(warn)}; first 8):", ""]
        for k in warn[:8]:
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


# --- 2D Poisson ----------------------------------------------------------------------------


def u2(p):
    return np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) + p[:, 0] * p[:, 1]


def f2(p):
    return -5 * np.sin(2 * p[:, 0]) * np.cos(p[:, 1])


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


def system_nnz(problem, method) -> int:
    """nnz of A as solve_bvp assembles it (the stages up to the boundary stage)."""
    run = Run()
    p = run.stage("plan", bvp.plan, problem, method, None)
    placed = run.stage("particles", bvp.place_particles, p, None)
    asm = run.stage("neighbours", bvp.find_neighbours, p, placed)
    ops = run.stage("operators", bvp.assemble_operators, p, placed, asm)
    A, _ = run.stage("boundary", bvp.apply_boundary, p, placed, ops)
    return int(A.nnz)


def cases_2d(quick: bool):
    ns = NS_2D_QUICK if quick else NS_2D
    spacings = SPACINGS_2D_QUICK if quick else SPACINGS_2D
    for domain in ("square lattice", "square jittered 0.3", "disc (front)"):
        for kern in KERNELS_2D:
            for degree, h in DEGREES_2D:
                for size in spacings if domain.startswith("disc") else ns:
                    if domain.startswith("disc"):
                        kw = {"spacing": size}
                        problem = DISC
                    else:
                        kw = {"n": size}
                        if "jittered" in domain:
                            kw.update(layout="jittered", jitter=0.3, seed=0)
                        problem = SQUARE
                    yield domain, kern, degree, h, size, problem, kw


def run_2d(quick: bool, runs: int) -> list[dict]:
    out = []
    for domain, kern, degree, h, size, problem, kw in cases_2d(quick):
        row = {"domain": domain, "kernel": kern, "degree": degree, "h": h, "size": size}
        for d in DAMPINGS:
            method = bvp.Method(kernel=kern, degree=degree, h=h, damping=d, **kw)
            times = []
            try:
                for _ in range(runs):
                    r = bvp.solve_bvp(problem, method)
                    times.append(r.times["total"])
                lu = bvp.Method(kernel=kern, degree=degree, h=h, damping=d, solver="sparse_lu", **kw)
                lu_times = [bvp.solve_bvp(problem, lu).times["total"] for _ in range(runs)]
                row[d] = {
                    "status": "ok",
                    "time_lu": statistics.median(lu_times),
                    "error": r.errors["max"],
                    "time": statistics.median(times),
                    "particles": r.n_unknowns,
                    "solver": r.method,
                    "nnz": system_nnz(problem, method),
                    "warnings": r.warnings,
                }
            except (ValueError, sphkit.SphkitError, MemoryError) as exc:
                row[d] = {"status": "error", "message": f"{type(exc).__name__}: {exc}"}
        out.append(row)
    return out


def report_2d(rows: list[dict], runs: int) -> list[str]:
    lines = [
        "## 2D Poisson, u = sin(2x) cos(y) + xy, Dirichlet (degree 3 at h = 2.0 dx, degree 5 at h = 2.5 dx)",
        "",
        f"Times: time_total, median of {runs} runs, with the solver `auto` picks (its choice can differ between the "
        "two systems; a GMRES that does not converge falls back to a factorisation inside the time, marked `*`) "
        'and with `solver="sparse_lu"` for both. Errors: with `auto`. nnz: of the assembled A (equation and '
        "boundary rows).",
        "",
        "| domain | kernel | degree | n / dx | particles | error none | error residual | ratio | time none (s) "
        "| time residual (s) | time ratio | sparse LU: time none (s) | time residual (s) | ratio "
        "| nnz none | nnz residual | nnz ratio | solver (auto) none / residual |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    notes = []
    ratios, tratios, nratios, luratios = [], [], [], []
    for r in rows:
        a, b = r["none"], r["residual"]
        head = f"| {r['domain']} | {r['kernel']} | {r['degree']} | {r['size']:g} "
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
        nratio = b["nnz"] / a["nnz"]
        luratio = b["time_lu"] / a["time_lu"]
        ratios.append(ratio)
        tratios.append(tratio)
        luratios.append(luratio)
        nratios.append(nratio)
        solver = " / ".join(
            x["solver"] + ("*" if any("did not converge" in w for w in x["warnings"]) else "") for x in (a, b)
        )
        flag = " **" if ratio > 2 else ""
        lines.append(
            f"{head}| {a['particles']} | {a['error']:.2e} | {b['error']:.2e} | {ratio:.3g}{flag} | {a['time']:.3f} "
            f"| {b['time']:.3f} | {tratio:.2f} | {a['time_lu']:.3f} | {b['time_lu']:.3f} | {luratio:.2f} | {a['nnz']:,} | {b['nnz']:,} | {nratio:.2f} | {solver} |"
        )
        for d, x in (("none", a), ("residual", b)):
            for w in x["warnings"]:
                notes.append(
                    f"- {r['domain']}, {r['kernel']}, degree {r['degree']}, {r['size']:g}, {d} warns: {w[:160]}"
                )
    if ratios:
        a = np.array(ratios)
        lines += [
            "",
            f"2D summary over {len(a)} cases both solve: error ratio median {np.median(a):.3f}, max {a.max():.3g}, "
            f"count > 2: {int(np.sum(a > 2))}, min {a.min():.3g}; time ratio median {np.median(tratios):.2f} "
            f"(max {max(tratios):.2f}); with solver sparse_lu, time ratio median {np.median(luratios):.2f} "
            f"(max {max(luratios):.2f}); nnz ratio median {np.median(nratios):.2f} (max {max(nratios):.2f}). "
            "`**` marks ratio > 2.",
        ]
    if notes:
        lines += ["", "Failures and warnings:", "", *notes]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=3, help="timing runs per case (median)")
    parser.add_argument("--quick", action="store_true", help="n = 60, 250, 1000 in 1D; two sizes in 2D")
    parser.add_argument("--only", choices=["1d", "2d"], default=None)
    parser.add_argument("--out", default=None, help="write the Markdown here too")
    args = parser.parse_args()
    load_start = os.getloadavg()
    t0 = _now()
    body: list[str] = []
    if args.only in (None, "1d"):
        ns = NS_1D_QUICK if args.quick else NS_1D
        rows, wall = run_1d(ns, KERNELS_1D, args.runs)
        body += [*report_1d(rows, wall, ns, args.runs), ""]
    if args.only in (None, "2d"):
        body += report_2d(run_2d(args.quick, args.runs), args.runs)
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
        f"start, {load_end[0]:.1f} at the end; {elapsed:.0f} s in all.",
        "",
        *body,
    ]
    report(lines, args.out)


if __name__ == "__main__":
    main()
