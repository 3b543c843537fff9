"""The paper's Figures 3 and 4, and the error-against-time plot."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..figures._plot import figure, save
from .sweep import pareto
from .table1 import KERNELS, PAPER_TABLE, PRIMARY, direct_collocation, smoothing_length


def fig3_eps_sensitivity(out: Path, n: int = 250, sweep_rows=None) -> Path:
    """Solutions at n = 250 for eps = 0.249, 0.4, 0.2 (times h^3, h = 1) and the error over an eps sweep."""
    fig, (ax, ax2) = figure(1, 2, figsize=(11, 4))
    x = np.linspace(0, math.pi, 400)
    ax.plot(x, -np.sin(x), "k-", lw=2, label="exact -sin x")
    for c in (0.249, 0.4, 0.2):
        res = direct_collocation("w_eps", n, PRIMARY, eps=c)
        if res["x"] is not None:
            ax.plot(res["x"], res["u"], lw=1, label=f"eps = {c} (max error {res['error']:.2g})")
    ax.set_ylim(-3, 3)
    ax.set_title(f"W_eps, direct W'' collocation, n = {n} (primary reading)")
    ax.legend(fontsize=7)
    if sweep_rows:
        for label in sorted({r["reading"] for r in sweep_rows}):
            pts = [(r["eps_over_dx"], r["error"]) for r in sweep_rows if r["reading"] == label]
            ax2.loglog(*zip(*pts, strict=False), ".-", ms=3, lw=0.8, label=label)
        ax2.axvline(
            smoothing_length("w_eps", n, PRIMARY) / (math.pi / (n - 1)), color="0.5", ls=":", label="paper's eps"
        )
        ax2.axhline(PAPER_TABLE[n][1], color="r", ls="--", lw=0.8, label="paper's error")
        ax2.set_xlabel("eps / dx")
        ax2.set_ylabel("max error")
        ax2.set_title("error over an eps sweep (a sweep, not a tuning)")
        ax2.legend(fontsize=7)
    return save(fig, out)


def fig4_pointwise_error(out: Path, n: int = 250) -> Path:
    """Pointwise error of the three kernels with the paper's operator (primary reading)."""
    fig, ax = figure(figsize=(7, 4))
    for label, name in KERNELS:
        res = direct_collocation(name, n, PRIMARY)
        if res["x"] is not None:
            ax.semilogy(res["x"], np.abs(res["u"] + np.sin(res["x"])) + 1e-18, lw=1, label=label)
    ax.set_xlabel("x")
    ax.set_ylabel("|f_num - f|")
    ax.set_title(f"pointwise error, direct W'' collocation, n = {n}")
    ax.legend()
    return save(fig, out)


def error_vs_time(out: Path, rows: list[dict], refs: list[dict], problem: str) -> Path:
    """Log-log error against total time for every method, with the Pareto front and references."""
    fig, ax = figure(figsize=(8, 5.5))
    ok = [r for r in rows if r["problem"] == problem and r["status"] == "ok" and np.isfinite(r["error_max"])]
    forms = sorted({r["form"] for r in ok})
    markers = dict(zip(forms, "os^vDP*x", strict=False))
    for form in forms:
        sel = [r for r in ok if r["form"] == form]
        ax.loglog(
            [r["time_total"] for r in sel],
            [max(r["error_max"], 1e-17) for r in sel],
            markers[form],
            ms=3,
            alpha=0.5,
            label=form,
        )
    front = pareto([(r["time_total"], max(r["error_max"], 1e-17)) for r in ok])
    ax.loglog(*zip(*front, strict=False), "k-", lw=1.5, label="Pareto front (sphkit)")
    for method, style in (("fd3", "r--"), ("chebyshev", "b--")):
        sel = sorted(
            (r["time_total"], max(r["error_max"], 1e-17))
            for r in refs
            if r["problem"] == problem and r["method"] == method
        )
        if sel:
            ax.loglog(*zip(*sel, strict=False), style, lw=1.2, label=method)
    ax.set_xlabel("wall time per solve (s)")
    ax.set_ylabel("max error")
    ax.set_title(f"error against run time: problem '{problem}'")
    ax.legend(fontsize=7, ncol=2)
    return save(fig, out)
