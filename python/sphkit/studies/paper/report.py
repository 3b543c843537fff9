"""report.md: what reproduces, what does not, and why, each claim with its number."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ... import kernel, laplacian
from ...figures.tables import markdown
from .sweep import pareto
from .table1 import PAPER_TABLE


def g(v) -> str:
    """Numbers to 3 significant digits; text and integers as they are; NaN as 'failed'."""
    if isinstance(v, str | bool | int | np.integer):
        return str(v)
    return f"{v:.3g}" if math.isfinite(v) else "failed"


def _row(rows, **match):
    for r in rows:
        if all(r.get(k) == v for k, v in match.items()):
            return r
    return None


def _interior_row_sums(n=250):
    """Sum over j of V_j W''(x_i - x_j) at the middle node: the second derivative of f = 1."""
    x = np.linspace(0, math.pi, n)
    dx = x[1] - x[0]
    out = {}
    for name, h, opts in (
        ("w_eps", 0.249, {"normalisation": "paper"}),
        ("cubic_bspline", dx, {}),
        ("gaussian", dx, {}),
    ):
        L = laplacian(x, dx, kernel(name, 1, **opts), h, form="direct")
        out[name] = float(L[[n // 2]].sum())
    return out


def write_report(path: Path, t1, cons, eps_rows, rows, refs, orders, meta, heat_lines=(), estimate_lines=()) -> Path:
    ns = sorted({r["n"] for r in t1})
    n0 = ns[0]
    prim = [r for r in t1 if r["reading"] == "primary reading"]
    p0 = _row(prim, n=n0)
    best_eps = {
        n: min((r["W_eps_ours"] for r in t1 if r["n"] == n and math.isfinite(r["W_eps_ours"])), default=math.nan)
        for n in ns
    }
    sums = _interior_row_sums()
    lines = [
        "# sphkit paper report",
        "",
        "Chen & Yuan, *An infinity differentiable kernel function and its application in SPH method*:",
        "f'' = sin x on (0, pi), f(0) = f(pi) = 0, solved by direct-W'' collocation",
        "sum_j (m_j/rho_j) f_j W''(x_i - x_j) = sin x_i, compared for W_eps, W_G and W_B.",
        "",
        f"Run: {'--quick' if meta['quick'] else 'full'} sweep, {meta['seconds']:.0f} s, Python {meta['python']}, {meta['machine']}.",
        "Every number below is read from the CSV files beside this report.",
        "",
        "## 1. Table 1 as printed: does not reproduce",
        "",
        "The paper does not state volumes, node placement, how the boundary conditions enter, h for",
        "W_G and W_B, what h means in eps = 0.249 h^3, or the error norm. `table1.csv` runs every",
        f"reading listed in `sphkit.studies.paper.table1` (the primary reading first). At n = {n0}, primary reading:",
        "",
        "| kernel | ours | paper |",
        "|---|---|---|",
        f"| W_eps (eps = {PAPER_TABLE[n0][0]}) | {g(p0['W_eps_ours'])} | {g(p0['W_eps_paper'])} |",
        f"| W_G (h = dx) | {g(p0['W_G_ours'])} | {g(p0['W_G_paper'])} |",
        f"| W_B (h = dx) | {g(p0['W_B_ours'])} | {g(p0['W_B_paper'])} |",
        "",
        "Across all readings, the smallest W_eps error we obtain at each n is "
        + ", ".join(f"{g(best_eps[n])} (n = {n})" for n in ns)
        + f"; the paper prints {', '.join(g(PAPER_TABLE[n][1]) for n in ns if n in PAPER_TABLE)}.",
        f"W_B with h = dx is exactly the 3-point finite-difference stencil: ours {g(p0['W_B_ours'])} at n = {n0}"
        " (the 3-point stencil's error, dx^2/12 max |f''''|, is 1.327e-5 at n = 250), not the paper's 0.0100. The paper's W_G and W_B columns agree to"
        " four digits with each other and fall as 2.48/n at every n, which no kernel-dependent error does:"
        " we could not find the reading that produces them.",
        "",
        "### Why W_eps fails with this operator",
        "",
        f"- Its edge jump: W_eps drops from c/2 to 0 at R = 1, so the pointwise W'' misses the delta terms."
        f" The rows of the direct operator should sum to zero (f = 1 has f'' = 0): at the middle node the"
        f" row sum is {g(sums['w_eps'])} for W_eps (eps = 0.249), {g(sums['cubic_bspline'])} for W_B and"
        f" {g(sums['gaussian'])} for W_G (h = dx).",
        "- Its printed constant 4/pi gives mass 2 in 1D, not 1 (`sphkit kernels` table; tests assert it).",
    ]
    sweep_prim = [r for r in eps_rows if r["reading"] == "primary reading" and math.isfinite(r["error"])]
    sweep_ghost = [r for r in eps_rows if r["reading"] != "primary reading" and math.isfinite(r["error"])]
    if sweep_prim and sweep_ghost:
        bp = min(sweep_prim, key=lambda r: r["error"])
        bg = min(sweep_ghost, key=lambda r: r["error"])
        lines += [
            "",
            "### The eigenfunction trap, measured",
            "",
            f"`eps_sweep.csv` sweeps eps over [{sweep_prim[0]['eps_over_dx']:.2g}, {sweep_prim[-1]['eps_over_dx']:.2g}] dx at n = 250."
            f" With end rows (primary reading) the best error anywhere on the sweep is {g(bp['error'])} (eps = {bp['eps_over_dx']:.3g} dx):"
            " the cut stencils near the ends spoil the eigenvector. With odd ghosts the operator is translation-invariant"
            " and sin x is an exact eigenvector, so the solution is -sin(x)/lambda(eps): the sweep's best error is"
            f" {g(bg['error'])} at eps = {bg['eps_over_dx']:.4g} dx, and it would go to zero at the root of"
            " lambda(eps) = 1 with a fine enough sweep. A tiny error on this problem can be bought by tuning eps; it"
            " says nothing about whether the operator approximates f''.",
        ]
        ghost_sin = _row(rows, problem="sin", kernel="w_eps", form="direct", boundary="ghost")
        ghost_exp = _row(rows, problem="exp", kernel="w_eps", form="direct", boundary="ghost")
        if ghost_sin and ghost_exp:
            lines.append(
                f"The same W_eps direct operator with ghosts at the sweep's fixed h rule gives {g(ghost_sin['error_max'])} on sin x"
                f" and {g(ghost_exp['error_max'])} on the exp problem (n = {ghost_exp['n']}), whose solution is no eigenfunction."
            )
    lines += [
        "",
        "## 2. The same table with consistent operators",
        "",
        "Wendland C4, boundary rows, smoothing length by the fixed rule of `sphkit.studies.paper.sweep`",
        "(support 2.6 dx for Brookshaw, 5, 7.5 and 10 dx for corrected degrees 3, 5, 7). Max error:",
        "",
        markdown(cons, floatfmt=g),
    ]
    c250 = _row(cons, problem="exp", n=n0)
    if c250:
        lines.append(
            f"On the exp problem (not an eigenfunction) at n = {n0} the degree-7 corrected Laplacian reaches"
            f" {g(c250['corrected7'])}, against the paper's 1.249e-8 for W_eps on the easier sin x."
        )
    lines += [
        "",
        "## 3. Observed orders of convergence",
        "",
        "Slope of log(max error) against log(n) from `convergence_orders.csv`, fitted from the smallest n up to",
        "the n of smallest error: past it, round-off grows with n (the high-degree operators' condition",
        "numbers grow like n^2), and `error_at_largest_n` shows how far.",
        "",
    ]
    key = [o for o in orders if o["kernel"] == "wendland_c4" and o["boundary"] == "rows"]
    if key:
        lines.append(
            markdown(
                [
                    {
                        k: o[k]
                        for k in ("problem", "form", "order", "n_from", "n_to", "smallest_error", "error_at_largest_n")
                    }
                    for o in key
                ],
                floatfmt=g,
            )
        )
    ghost_orders = [
        o
        for o in orders
        if o["kernel"] == "wendland_c4" and o["boundary"] == "ghost" and o["form"].startswith("corrected")
    ]
    if ghost_orders:
        lines.append(
            "Ghosts by reflection put a kink in f'' at a wall where f'' != 0 (exp: f''(pi) = e^pi), capping them at second"
            " order: corrected forms with ghosts, Wendland C4: "
            + ", ".join(f"{o['form']} on {o['problem']}: {o['order']:.2f}" for o in ghost_orders)
            + ". Wide stencils (degree 7, 10 dx) with odd ghosts also excite an oscillatory mode the corrected"
            " operator barely damps; boundary rows carry the higher orders."
        )
    lines += ["", "## 4. Error against run time", ""]
    for p in sorted({r["problem"] for r in rows}):
        ok = [r for r in rows if r["problem"] == p and r["status"] == "ok" and math.isfinite(r["error_max"])]
        front = pareto([(r["time_total"], r["error_max"]) for r in ok])
        on_front = sorted(
            (r for r in ok if (r["time_total"], r["error_max"]) in set(front)), key=lambda r: r["time_total"]
        )
        fd = [r for r in refs if r["problem"] == p and r["method"] == "fd3"]
        ch = [r for r in refs if r["problem"] == p and r["method"] == "chebyshev"]
        lines.append(
            f"**{p}** (`error_vs_time_{p}.png`): the Pareto front is "
            + ", ".join(
                f"{r['kernel']}/{r['form']}/{r['boundary']} n={r['n']} ({g(r['error_max'])} in {g(r['time_total'])} s)"
                for r in on_front
            )
            + "."
        )
        if fd and ch:
            lines.append(
                f"3-point FD reaches {g(min(r['error_max'] for r in fd))}; Chebyshev collocation reaches"
                f" {g(min(r['error_max'] for r in ch))} in {g(min(r['time_total'] for r in ch if r['error_max'] == min(x['error_max'] for x in ch)))} s."
                " On smooth 1D problems a global spectral method wins; particle methods earn their keep on"
                " irregular particles and complex geometry, which the jittered tests exercise."
            )
        lines.append("")
    fails = [r for r in rows if r["status"] != "ok"]
    lines += [
        "## 5. Failures and warnings",
        "",
        f"{len(fails)} of {len(rows)} sweep runs ended in a clear error (recorded in `error_vs_time.csv`, column `message`);"
        f" {sum(1 for r in rows if r['status'] == 'ok' and r['message'])} finished with a warning.",
        "",
        *heat_lines,
        "",
        *estimate_lines,
    ]
    path.write_text("\n".join(lines) + "\n")
    return path
