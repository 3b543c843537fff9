"""The paper's Figures 3 and 4, and the error-against-time plot."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from ...figures._plot import caption, figure, save
from .sweep import pareto
from .table1 import ALTERNATIVES, KERNELS, PAPER_TABLE, PRIMARY, direct_collocation, smoothing_length

#: each problem of :data:`sphkit.studies.paper.problems.PROBLEMS` as (equation and boundary conditions,
#: exact solution), in matplotlib mathtext
PROBLEM_TEXT = {
    "sin": (
        r"$f'' = \sin x$ on $(0, \pi)$, $f(0) = f(\pi) = 0$",
        r"exact $f = -\sin x$ (the paper's problem; an eigenfunction of $d^2/dx^2$)",
    ),
    "exp": (
        r"$f'' = e^x$ on $(0, \pi)$, $f(0) = f(\pi) = 0$",
        r"exact $f = e^x - 1 - (e^\pi - 1)\,x/\pi$",
    ),
    "mixed": (
        r"$f'' = 2 - \cos x$ on $(0, \pi)$, $f(0) = 1$, $f\,'(\pi) = 2\pi$ (Neumann right end)",
        r"exact $f = \cos x + x^2$",
    ),
}
FLOOR = 1e-17  # errors below this (exact zeros) are drawn here on the log axes
FORM_COLOURS = {
    "direct": "tab:purple",
    "brookshaw": "tab:blue",
    "corrected3": "tab:orange",
    "corrected5": "tab:green",
    "corrected7": "tab:red",
}
KERNEL_MARKERS = "osD^vPX*<>hp"
KERNEL_NAMES = {"w_eps": "W_eps", "gaussian": "W_G", "cubic_bspline": "W_B"}
PAPER_SIN = r"$f'' = \sin x$ on $(0, \pi)$, $f(0) = f(\pi) = 0$ (exact $f = -\sin x$)"
PRIMARY_TEXT = (
    "Primary reading of what the paper leaves unstated: n nodes x_i = i pi/(n - 1) including both ends, "
    "volumes m_j/rho_j = dx, the two end rows replaced by f = 0, h = dx for W_G and W_B, "
    "eps = c h^3 read with h = 1 (eps = c, about 20 dx at n = 250), W_eps with the printed constant 4/pi; "
    "error = max over nodes of |u_i - f(x_i)| (absolute)."
)


def problem_title(problem: str) -> str:
    """The problem's equation, boundary conditions and exact solution, one line each."""
    eq, exact = PROBLEM_TEXT.get(problem, (f"problem '{problem}'", ""))
    return eq + ("\n" + exact if exact else "")


def fig3_eps_sensitivity(out: Path, n: int = 250, sweep_rows=None) -> Path:
    """The paper's Figure 3: W_eps solutions at n = 250 for eps = 0.249, 0.4, 0.2 (times h^3,
    h = 1), their pointwise error, and the error over an eps sweep."""
    fig, (ax, ax1, ax2) = figure(1, 3, figsize=(16, 4.8))
    dx = math.pi / (n - 1)
    x = np.linspace(0, math.pi, 400)
    ax.plot(x, -np.sin(x), "k-", lw=2, label=r"exact $f = -\sin x$", zorder=5)
    for c, colour in zip((0.249, 0.4, 0.2), ("tab:blue", "tab:orange", "tab:green"), strict=True):
        res = direct_collocation("w_eps", n, PRIMARY, eps=c)
        if res["x"] is None:
            ax.plot([], [], ls="", label=f"eps = {c}: solve failed ({res['failure'][:40]})")
            continue
        label = f"eps = {c} = {c / dx:.1f} dx (max abs error {res['error']:.2g})"
        ax.plot(res["x"], res["u"], ".", ms=2.5, color=colour, label=f"eps = {c} (dots)")
        ax1.semilogy(
            res["x"], np.maximum(np.abs(res["u"] + np.sin(res["x"])), FLOOR), lw=0.8, color=colour, label=label
        )
    ax.set_yscale("symlog", linthresh=1.0)
    top = max([1.0, *(abs(v) for line in ax.get_lines() for v in np.asarray(line.get_ydata(), float))])
    ax.set_ylim(-3 * top, 1e4 * top)  # headroom above the dots for the legend
    ax.set_xlabel("x")
    ax.set_ylabel(r"numerical solution $u_i$ (symlog axis)")
    ax.set_title("(a) solutions, one dot per node (axis linear in [-1, 1])", fontsize=10)
    ax.legend(fontsize=7, loc="upper center", ncol=2)
    ax1.set_xlabel("x")
    ax1.set_ylabel(r"absolute error $|u_i - f(x_i)|$")
    ax1.set_title(f"(b) pointwise error (end nodes exact, drawn at {FLOOR:.0e})", fontsize=10)
    ax1.legend(fontsize=7, loc="lower center")
    ax2.set_title("(c) max error over an eps sweep (a sweep, not a tuning)", fontsize=10)
    if sweep_rows:
        norms = {r.label: r.norm for r in ALTERNATIVES}
        for label in sorted({r["reading"] for r in sweep_rows}):
            pts = [(r["eps_over_dx"], r["error"]) for r in sweep_rows if r["reading"] == label]
            ns = sorted({r["n"] for r in sweep_rows if r["reading"] == label})
            ax2.loglog(*zip(*pts, strict=False), ".-", ms=3, lw=0.8, label=f"{label}, n = {', '.join(map(str, ns))}")
        ax2.axvline(
            smoothing_length("w_eps", n, PRIMARY) / dx, color="0.5", ls=":", label=f"paper's eps = {PAPER_TABLE[n][0]}"
        )
        ax2.axhline(PAPER_TABLE[n][1], color="r", ls="--", lw=0.8, label=f"paper's error {PAPER_TABLE[n][1]:.4g}")
        ax2.set_xlabel("eps / dx  (dx = pi/(n - 1); pi/n with odd ghosts)")
        kinds = {norms.get(r["reading"], "max") for r in sweep_rows}
        ax2.set_ylabel("max over nodes of |u_i - f(x_i)| (absolute)" if kinds == {"max"} else "error")
        ax2.legend(fontsize=7)
    else:
        ax2.text(0.5, 0.5, "no eps sweep given", ha="center", transform=ax2.transAxes)
    fig.suptitle(
        f"The paper's Figure 3: {PAPER_SIN}, n = {n} nodes, kernel W_eps, direct W'' collocation "
        r"$\sum_j V_j u_j W''(x_i - x_j) = \sin x_i$",
        fontsize=11,
        y=1.03,
    )
    caption(
        fig,
        PRIMARY_TEXT + " (c) also shows the reading 'odd ghosts at the ends' (cell-centred nodes, "
        "odd images across each end). The paper reports an error of 1.249e-08 at eps = 0.249; with its own "
        "operator no eps comes near it.",
        width=200,
    )
    return save(fig, out)


def fig4_pointwise_error(out: Path, n: int = 250) -> Path:
    """The paper's Figure 4: pointwise error of the three kernels with the paper's operator (primary reading)."""
    fig, ax = figure(figsize=(8, 4.6))
    dx = math.pi / (n - 1)
    for label, name in KERNELS:
        res = direct_collocation(name, n, PRIMARY)
        h = smoothing_length(name, n, PRIMARY)
        length = f"eps = {h:g} = {h / dx:.1f} dx" if name == "w_eps" else f"h = {h / dx:g} dx = {h:.3g}"
        if res["x"] is None:
            ax.plot([], [], ls="", label=f"{label} ({name}), {length}: solve failed")
            continue
        err = np.abs(res["u"] + np.sin(res["x"]))
        ax.semilogy(
            res["x"],
            np.maximum(err, 1e-18),
            lw=1,
            label=f"{label} ({name}), {length}: max {res['error']:.3g}",
        )
    ax.set_xlabel("x")
    ax.set_ylabel(r"absolute error $|u_i - f(x_i)|$")
    ax.set_title(
        f"The paper's Figure 4: pointwise error at n = {n} nodes, direct W'' collocation\n{PAPER_SIN}", fontsize=10
    )
    ax.legend(fontsize=8)
    caption(
        fig,
        PRIMARY_TEXT
        + " The end nodes are set to f = 0: error 0 at x = 0 (drawn at 1e-18) and sin(pi) ~ 1.2e-16 at x = pi.",
        width=120,
    )
    return save(fig, out)


def _header(label: str) -> Line2D:
    return Line2D([], [], ls="", marker="", label=label)


def error_vs_time(out: Path, rows: list[dict], refs: list[dict], problem: str) -> Path:
    """Log-log absolute max error against wall time of every sphkit run of `problem` (colour:
    Laplacian form, marker: kernel, filled: boundary rows, open: ghosts, size: n), with their
    Pareto front and the finite-difference and Chebyshev references."""
    fig, ax = figure(figsize=(10, 6.5))
    mine = [r for r in rows if r["problem"] == problem]
    ok = [r for r in mine if r["status"] == "ok" and np.isfinite(r["error_max"])]
    forms = sorted({r["form"] for r in ok}, key=lambda f: (list(FORM_COLOURS).index(f) if f in FORM_COLOURS else 99, f))
    spare = iter(["tab:brown", "tab:pink", "tab:olive", "tab:cyan", "0.3"] * 4)
    colours = {f: FORM_COLOURS.get(f) or next(spare) for f in forms}
    kernels = sorted({r["kernel"] for r in ok})
    markers = {k: KERNEL_MARKERS[i % len(KERNEL_MARKERS)] for i, k in enumerate(kernels)}
    ns = sorted({r["n"] for r in ok})
    lo, hi = math.log(ns[0]) if ns else 0.0, math.log(ns[-1]) if ns else 1.0

    def size(n):
        return 10 + 80 * ((math.log(n) - lo) / (hi - lo) if hi > lo else 0.5)

    for r in ok:
        c = colours[r["form"]]
        ax.scatter(
            r["time_total"],
            max(r["error_max"], FLOOR),
            s=size(r["n"]),
            marker=markers[r["kernel"]],
            facecolors=c if r["boundary"] == "rows" else "none",
            edgecolors=c,
            linewidths=0.9,
            alpha=0.7,
        )
    front = pareto([(r["time_total"], max(r["error_max"], FLOOR)) for r in ok])
    if front:
        ax.loglog(*zip(*front, strict=False), "k-", lw=1.5, zorder=4)
        best = min(ok, key=lambda r: (r["error_max"], r["time_total"]))
        ax.annotate(
            f"best: {best['kernel']}, {best['form']}, {best['boundary']}, n = {best['n']}",
            (best["time_total"], max(best["error_max"], FLOOR)),
            xytext=(-8, -14),
            textcoords="offset points",
            ha="right",
            fontsize=7,
        )
    ref_handles = []
    for method, colour, marker, what in (
        ("fd3", "r", "+", "3-point finite differences"),
        ("chebyshev", "b", "x", "Chebyshev collocation"),
    ):
        sel = sorted(
            (r["time_total"], max(r["error_max"], FLOOR), r["n"])
            for r in refs
            if r["problem"] == problem and r["method"] == method
        )
        if not sel:
            continue
        ax.scatter([t for t, _, _ in sel], [e for _, e, _ in sel], marker=marker, color=colour, s=30, zorder=5)
        for t, e, n in sel:
            ax.annotate(
                f"{'N' if method == 'chebyshev' else 'n'}={n}",
                (t, e),
                xytext=(4, 2),
                textcoords="offset points",
                fontsize=6,
                color=colour,
            )
        ref_front = pareto([(t, e) for t, e, _ in sel])  # sorted by time, error falling
        ax.loglog(*zip(*ref_front, strict=False), color=colour, ls="--", lw=1.1)
        nname = "N" if method == "chebyshev" else "n"
        ref_handles.append(
            Line2D(
                [],
                [],
                color=colour,
                ls="--",
                marker=marker,
                label=f"{what}, {nname} = {sel and min(s[2] for s in sel)}..{max(s[2] for s in sel)}",
            )
        )
    ax.set_xscale("log")
    ax.set_yscale("log")

    handles = [_header("Laplacian form (colour)")]
    handles += [Line2D([], [], ls="", marker="o", color=colours[f], label=f) for f in forms]
    handles += [_header("kernel (marker)")]
    handles += [Line2D([], [], ls="", marker=markers[k], color="0.35", label=k) for k in kernels]
    handles += [_header("boundary treatment (fill)")]
    handles += [
        Line2D([], [], ls="", marker="o", color="0.35", label="rows: filled"),
        Line2D([], [], ls="", marker="o", mfc="none", color="0.35", label="ghost: open"),
    ]
    handles += [_header("n particles (marker size)")]
    handles += [Line2D([], [], ls="", marker="o", color="0.35", ms=math.sqrt(size(n)), label=f"n = {n}") for n in ns]
    handles += [_header("lines")]
    handles += [Line2D([], [], color="k", lw=1.5, label="Pareto front of sphkit runs")]
    handles += ref_handles
    leg = ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    for text, h in zip(leg.get_texts(), handles, strict=True):
        if not h.get_marker() and h.get_linestyle() in ("", "None"):
            text.set_fontweight("bold")
    ax.set_xlabel("wall time per solve (s): sphkit one run, all stages; references median of 3 runs")
    ax.set_ylabel(r"absolute max error: max over nodes of $|u_i - f(x_i)|$")
    ax.set_title("Error against run time: " + problem_title(problem), fontsize=10)
    ax.grid(alpha=0.25, which="major")
    failed = len(mine) - len(ok)
    caption(
        fig,
        f"Each marker is one sphkit solve_bvp run ({len(ok)} shown; "
        + (f"{failed} failed runs not shown" if failed else "none failed")
        + "): every "
        "kernel x Laplacian form x boundary treatment x n. h is fixed per form before any error was seen (not "
        f"tuned): support radius 2.6 dx for direct and Brookshaw, max(2.6, 1.25 (degree + 1)) dx for corrected. "
        f"sphkit time covers plan, particles, neighbours, operators, boundary and the solve; the references "
        f"(numpy/scipy: assembly and solve) are the median of 3 runs, their dashed line is their own Pareto "
        f"front. Errors below {FLOOR:.0e} are drawn at {FLOOR:.0e}.",
        width=150,
    )
    return save(fig, out)
