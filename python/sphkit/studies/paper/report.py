"""report.md: what reproduces, what does not, and why, each claim with its number."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ... import KERNELS, kernel, laplacian
from .heat import HEAT_PROBLEMS
from .problems import PROBLEMS
from .sweep import pareto
from .table1 import KERNELS as TABLE1_KERNELS
from .table1 import PAPER_TABLE
from .text import failure_note, failure_word, footnotes, number, table

#: the kernels the paper plots (its Figures 1 and 2); the others are plotted the same way
PAPER_KERNELS = ("gaussian", "cubic_bspline", "w_eps")


def g(v) -> str:
    """Numbers to 3 significant figures; text and integers as they are (:func:`.text.number`)."""
    return number(v)


def figures(problems=tuple(PROBLEMS), heat_problems=tuple(HEAT_PROBLEMS)) -> list[tuple[str, list[str], str]]:
    """Every figure `run_paper` writes, as (label, files, one-line caption), in the report's order."""
    others = [name for name in KERNELS if name not in PAPER_KERNELS]
    out = [
        (
            "Figure 1",
            ["fig1_2_kernel_gaussian.png", "fig1_2_kernel_cubic_bspline.png"],
            "the paper's Figure 1, the Gaussian W_G and the cubic B-spline W_B with their first three derivatives.",
        ),
        (
            "Figure 2",
            ["fig1_2_kernel_w_eps.png", "fig2_w_eps_as_printed.png"],
            "the paper's Figure 2, W_eps and its first three derivatives, with unit mass and with the printed"
            " constant 4/pi; both jump from c/2 to 0 at the edge of the support.",
        ),
        (
            "Figure 3",
            ["fig3_eps_sensitivity.png"],
            "the paper's Figure 3, W_eps solutions of f'' = sin x at n = 250 for eps = 0.249, 0.4 and 0.2, their"
            " pointwise errors, and the max error over the eps sweep of `eps_sweep.csv`.",
        ),
        (
            "Figure 4",
            ["fig4_pointwise_error.png"],
            "the paper's Figure 4, the pointwise error of W_eps, W_G and W_B at n = 250 with the paper's"
            " direct-W'' operator (primary reading).",
        ),
    ]
    out += [
        (
            f"Figure 5{chr(ord('a') + k)}",
            [f"error_vs_time_{p}.png"],
            f"max error against run time on the `{p}` problem, every sweep run of `error_vs_time.csv` by kernel,"
            " Laplacian form, boundary treatment and n, the Pareto front, and 3-point FD and Chebyshev"
            " collocation for reference.",
        )
        for k, p in enumerate(problems)
    ]
    out += [
        (
            f"Figure 6{chr(ord('a') + k)}",
            [f"heat_error_vs_time_{p}.png"],
            f"the heat equation's `{p}` problem, max error at t = 1 against run time, explicit rk4 (open) and"
            " implicit crank_nicolson and bdf2 (filled) by degree and kernel, with each family's Pareto front.",
        )
        for k, p in enumerate(heat_problems)
    ]
    out.append(
        (
            "Figure 7",
            [f"fig1_2_kernel_{name}.png" for name in others],
            "the kernels the paper does not show (" + ", ".join(others) + "), drawn as in Figures 1 and 2,"
            " W and its first three derivatives.",
        )
    )
    return out


def figure_lines(problems=tuple(PROBLEMS), heat_problems=tuple(HEAT_PROBLEMS)) -> list[str]:
    """The report's list of figures: each one's label, files and caption."""
    return [
        f"- **{label}** ({', '.join(f'`{f}`' for f in files)}): {caption[0].upper()}{caption[1:]}"
        for label, files, caption in figures(problems, heat_problems)
    ]


#: the paper's columns for an n it does not print
NOT_IN_PAPER = "not in the paper"


def table1_markdown(t1: list[dict]) -> str:
    """table1.md: every reading and n, a failed solve's cell as its failure word, with the notes
    that explain the words."""
    columns = [k for k in t1[0] if not k.endswith("_failure")]
    failures = {f"{label}_ours": f"{label}_failure" for label, _ in TABLE1_KERNELS}
    missing = {k: NOT_IN_PAPER for k in columns if k.endswith("_paper")}
    text = table(t1, columns, missing=missing, failures=failures)
    return text + _notes(text, t1, "table1.csv, columns W_eps_failure, W_G_failure and W_B_failure")


def consistent_markdown(cons: list[dict]) -> str:
    """table1_consistent.md: the max error per form, a failed solve's cell as its failure word."""
    columns = [k for k in cons[0] if not k.endswith("_failure")]
    failures = {k: f"{k}_failure" for k in columns if f"{k}_failure" in cons[0]}
    text = table(cons, columns, failures=failures)
    return text + _notes(text, cons, "table1_consistent.csv, columns <form>_failure")


#: what an order of convergence that is not a number means
NO_ORDER = "*n/a*: fewer than two n ran, so there is no slope."


def orders_markdown(orders: list[dict], columns=None) -> str:
    """convergence_orders.md (or the `columns` of it), an order that is not a number explained."""
    text = table(orders, columns)
    return text + ("\n" + NO_ORDER + "\n" if "| n/a |" in text else "")


def _notes(text: str, rows: list[dict], where: str) -> str:
    """The footnotes of the failure words in `text`, from the failure messages of `rows`."""
    words = {failure_word(v) for r in rows for k, v in r.items() if k.endswith("_failure") and v}
    notes = {w: failure_note(w, where) for w in sorted(words)}
    if f"| {NOT_IN_PAPER} |" in text:
        notes[NOT_IN_PAPER] = f"*{NOT_IN_PAPER}*: the paper's Table 1 has no column for this n."
    lines = footnotes(text, notes)
    return "\n" + "\n\n".join(lines) + "\n" if lines else ""


def _failure_summary(t1: list[dict]) -> list[str]:
    """Where the solves of Table 1 failed, per kernel: how many rows, at which n and readings."""
    out = []
    for label, _ in TABLE1_KERNELS:
        failed = [r for r in t1 if r.get(f"{label}_failure")]
        if not failed:
            continue
        words = sorted({failure_word(r[f"{label}_failure"]) for r in failed})
        where = "; ".join(
            f"n = {n}: " + ", ".join(r["reading"] for r in failed if r["n"] == n)
            for n in sorted({r["n"] for r in failed})
        )
        out.append(
            f"The {label} solve fails in {len(failed)} of the {len(t1)} rows of `table1.csv` ({where}): its cells"
            f" read {' or '.join(f'*{w}*' for w in words)} here and in `table1.md`, and the column {label}_failure"
            " holds the message."
        )
    return [*out, ""] if out else []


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
    problems = tuple(sorted({r["problem"] for r in rows})) or tuple(PROBLEMS)
    labels = {files[0]: label for label, files, _ in figures(problems)}
    primary = table(
        sorted(prim, key=lambda r: r["n"]),
        ["n", "eps", "W_eps_ours", "W_eps_paper", "W_G_ours", "W_G_paper", "W_B_ours", "W_B_paper"],
        ["n", "eps", "W_eps, ours", "W_eps, paper", "W_G, ours", "W_G, paper", "W_B, ours", "W_B, paper"],
        missing={k: NOT_IN_PAPER for k in ("W_eps_paper", "W_G_paper", "W_B_paper")},
        failures={f"{label}_ours": f"{label}_failure" for label, _ in TABLE1_KERNELS},
    )
    primary += _notes(primary, prim, "table1.csv (column <kernel>_failure)")
    lines = [
        "# sphkit paper report",
        "",
        "Chen & Yuan, *An infinity differentiable kernel function and its application in SPH method*:",
        "f'' = sin x on (0, pi), f(0) = f(pi) = 0, solved by direct-W'' collocation",
        "sum_j (m_j/rho_j) f_j W''(x_i - x_j) = sin x_i, compared for W_eps, W_G and W_B.",
        "",
        f"Run: {'--quick' if meta['quick'] else 'full'} sweep, {meta['seconds']:.0f} s, Python {meta['python']}, {meta['machine']}.",
        "Every number below is read from the CSV files beside this report, printed to 3 significant figures"
        " (the CSV files hold them in full); a cell that holds no number says why, in a note under its table.",
        "",
        "## Figures",
        "",
        *figure_lines(problems),
        "",
        "## 1. Table 1 as printed: does not reproduce",
        "",
        "The paper does not state volumes, node placement, how the boundary conditions enter, h for",
        "W_G and W_B, what h means in eps = 0.249 h^3, or the error norm. `table1.csv` runs every",
        "reading listed in `sphkit.studies.paper.table1` (the primary reading first; all of them in `table1.md`)."
        " The primary reading at every n, max error (W_G and W_B at h = dx):",
        "",
        primary,
        *_failure_summary(t1),
        "Across all readings, the smallest W_eps error we obtain at each n is "
        + ", ".join(
            f"{g(best_eps[n])} (n = {n})" if math.isfinite(best_eps[n]) else f"none: every reading failed (n = {n})"
            for n in ns
        )
        + f"; the paper prints {', '.join(g(PAPER_TABLE[n][1]) for n in ns if n in PAPER_TABLE)}.",
        f"W_B with h = dx is exactly the 3-point finite-difference stencil: ours {g(p0['W_B_ours'])} at n = {n0}"
        " (the 3-point stencil's error, dx^2/12 max |f''''|, is 1.327e-5 at n = 250), not the paper's 0.0100. The paper's W_G and W_B columns agree to"
        " four digits with each other and fall as 2.48/n at every n, which no kernel-dependent error does:"
        " we could not find the reading that produces them.",
        "",
        "### Why W_eps fails with this operator",
        "",
        "Figure 2 shows the kernel and Figure 4 the pointwise errors of the three kernels at n = 250.",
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
            f" {g(bg['error'])} at eps = {g(bg['eps_over_dx'])} dx, and it would go to zero at the root of"
            " lambda(eps) = 1 with a fine enough sweep. A tiny error on this problem can be bought by tuning eps; it"
            " says nothing about whether the operator approximates f''. Figure 3 shows the solutions, their errors"
            " and the sweep.",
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
        consistent_markdown(cons),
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
            orders_markdown(key, ("problem", "form", "order", "n_from", "n_to", "smallest_error", "error_at_largest_n"))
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
        lines += [
            f"**{p}** ({labels[f'error_vs_time_{p}.png']}, `error_vs_time_{p}.png`): the Pareto front, the runs"
            " no other run beats in both time and error,"
            " fastest first:",
            "",
            table(
                on_front,
                ["kernel", "form", "boundary", "n", "error_max", "time_total"],
                ["kernel", "form", "boundary", "n", "max error", "time (s)"],
            ),
        ]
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
        f" {sum(1 for r in rows if r['status'] == 'ok' and r['message'])} finished with a warning."
        + (
            " The errors: "
            + ", ".join(
                f"{sum(failure_word(r['message']) == w for r in fails)} {w}"
                for w in sorted({failure_word(r["message"]) for r in fails})
            )
            + "."
            if fails
            else ""
        ),
        "",
        *heat_lines,
        "",
        *estimate_lines,
    ]
    path.write_text("\n".join(lines) + "\n")
    return path
