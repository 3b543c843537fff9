"""The main job: tables, figures and report.md in one folder."""

from __future__ import annotations

import math
import platform
import sys
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ... import KERNELS
from ...figures.kernels import plot_kernel
from ...figures.tables import write_csv
from ...operators import form_label
from . import estimates, figures, heat, sweep, table1
from .report import consistent_markdown, orders_markdown, table1_markdown, write_report


class Progress:
    """A progress bar on stderr (tqdm: the rate and the time left, and nothing where stderr is
    not a terminal), closed when `total` steps are done."""

    def __init__(self, total: int, label: str):
        self.bar = tqdm(total=max(total, 1), desc=label, unit="run", file=sys.stderr, disable=None, leave=True)

    def __call__(self):
        self.bar.update(1)
        if self.bar.n >= self.bar.total:
            self.bar.close()


def consistent_table(ns, problems=("sin", "exp")) -> list[dict]:
    """Table 1 again with sphkit's consistent operators (Wendland C4, boundary rows): the max
    error per form, and its solve's failure message (``corrected7_failure``; "" when it ran)."""
    rows = []
    for p in problems:
        for n in ns:
            row = {"problem": p, "n": n}
            failures = {}
            for form, degree in (("brookshaw", 3), ("corrected", 3), ("corrected", 5), ("corrected", 7)):
                r = sweep.sweep(
                    [n], kernels=("wendland_c4",), forms=((form, degree),), boundaries=("rows",), problems=(p,)
                )[0]
                row[form_label(form, degree)] = r["error_max"]
                failures[f"{form_label(form, degree)}_failure"] = r["message"] if r["status"] != "ok" else ""
            rows.append({**row, **failures})
    return rows


def run_paper(out: str | Path = "sphkit-report", quick: bool = False) -> list[Path]:
    """Write every table, figure and report.md into `out`; `quick` runs a reduced sweep."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    paths: list[Path] = []
    ns_table = [250, 500, 1000] if quick else list(table1.PAPER_TABLE)
    readings = table1.ALTERNATIVES

    prog = Progress(len(readings) * len(ns_table) * 3, "Table 1 readings")
    t1 = table1.table1_rows(ns_table, readings, progress=prog)
    paths.append(write_csv(t1, out / "table1.csv"))
    cons = consistent_table(ns_table)
    paths.append(write_csv(cons, out / "table1_consistent.csv"))

    ratios = np.geomspace(0.6, 150, 60 if quick else 240)
    eps_rows = table1.eps_sweep(250, ratios) + table1.eps_sweep(250, ratios, table1.ALTERNATIVES[3])
    paths.append(write_csv(eps_rows, out / "eps_sweep.csv"))

    for name in KERNELS:
        paths.append(plot_kernel(name, out / f"fig1_2_kernel_{name}.png"))
    paths.append(plot_kernel("w_eps", out / "fig2_w_eps_as_printed.png", normalisation="paper"))
    paths.append(figures.fig3_eps_sensitivity(out / "fig3_eps_sensitivity.png", sweep_rows=eps_rows))
    paths.append(figures.fig4_pointwise_error(out / "fig4_pointwise_error.png"))

    ns_sweep = [50, 100, 200, 400] if quick else [60, 125, 250, 500, 1000, 2000, 4000, 8000]
    kernels = ("cubic_bspline", "wendland_c4", "w_eps") if quick else KERNELS
    total = len(kernels) * len(sweep.FORMS) * len(sweep.BOUNDARIES) * len(ns_sweep) * len(sweep.PROBLEMS)
    rows = sweep.sweep(ns_sweep, kernels=kernels, progress=Progress(total, "error vs time sweep"))
    paths.append(write_csv(rows, out / "error_vs_time.csv"))
    refs = sweep.reference_rows(
        [250, 500, 1000, 2000, 4000, 8000] if not quick else [100, 200, 400], [4, 8, 12, 16, 24, 32]
    )
    paths.append(write_csv(refs, out / "references.csv"))
    orders = sweep.observed_orders(rows)
    paths.append(write_csv(orders, out / "convergence_orders.csv"))
    for p in sweep.PROBLEMS:
        paths.append(figures.error_vs_time(out / f"error_vs_time_{p}.png", rows, refs, p))

    heat_rows = heat.heat_sweep(
        [30, 60, 125] if quick else [30, 60, 125, 250, 500],
        [25, 50, 100] if quick else [25, 50, 100, 200, 400, 800],
        kernels=("wendland_c4",) if quick else ("wendland_c4", "cubic_bspline", "gaussian"),
    )
    paths.append(write_csv(heat_rows, out / "heat_error_vs_time.csv"))
    for p in heat.HEAT_PROBLEMS:
        paths.append(heat.plot_heat(out / f"heat_error_vs_time_{p}.png", heat_rows, p))
    heat_orders = heat.observed_orders(heat_rows) + heat.rk4_time_orders(125 if quick else 250)
    heat_lines = heat.heat_section(heat_rows, heat.best_times(heat_rows), heat_orders)

    est_rows = estimates.estimate_rows(
        [60, 250] if quick else [60, 125, 250, 500, 1000],
        kernels=("wendland_c4",) if quick else ("wendland_c4", "cubic_bspline", "gaussian"),
    )
    paths.append(write_csv(est_rows, out / "estimates.csv"))
    tol_rows = estimates.tolerance_rows(
        rows, estimates.TOLERANCES[:2] if quick else estimates.TOLERANCES, two_d=not quick
    )
    paths.append(write_csv(tol_rows, out / "tolerance.csv"))
    estimate_lines = estimates.estimates_section(est_rows, tol_rows)

    meta = {
        "quick": quick,
        "seconds": time.perf_counter() - t_start,
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {__import__('os').cpu_count()} cores",
    }
    paths.append(
        write_report(out / "report.md", t1, cons, eps_rows, rows, refs, orders, meta, heat_lines, estimate_lines)
    )
    for name, text in (
        ("table1.md", table1_markdown(t1)),
        ("table1_consistent.md", consistent_markdown(cons)),
        ("convergence_orders.md", orders_markdown(orders)),
    ):
        (out / name).write_text(text)
        paths.append(out / name)
    return paths


def fmt(v) -> str:
    return "nan" if not (isinstance(v, float) and math.isfinite(v)) else f"{v:.3g}"
