"""Small 1D solves: ``sphkit.bvp.solve_bvp`` against a scipy 3-point finite-difference solve at the
same n, side by side in one run.

    PYTHONPATH=python python bench/small_solves.py [--runs 201] [--out docs/small_solves_table.md]

The problem is f'' = e^x on (0, pi), f(0) = f(pi) = 0; sphkit runs the whole pipeline (plan,
particles, neighbours, operators, boundary rows, solve with its condition estimate) with Wendland
C4, the corrected Laplacian of degree 7 and h = 5 dx (the paper sweep's rule for degree 7). The
peer is what a scipy user writes for the same equation: ``diags_array`` of the 3-point stencil
in CSC form with Dirichlet rows, and ``spsolve`` (SuperLU). The two run alternately, each timed
``--runs`` times after a warm-up; medians. The goal is sphkit within 2.5x of the
finite differences at n = 60, 250 and 1000: this case decides the low end of every
error-against-run-time plot.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
import scipy
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from machine import cpu_model, report

import sphkit
from sphkit.bvp import Method, solve_bvp
from sphkit.studies.paper.problems import exp_problem

NS = (60, 250, 1000)


def finite_differences(n: int) -> np.ndarray:
    """u'' = e^x on n nodes from 0 to pi with u = 0 at both ends: the 3-point stencil, SuperLU."""
    x = np.linspace(0.0, np.pi, n)
    dx = x[1] - x[0]
    main = np.full(n, -2.0 / dx**2)
    lower = np.full(n - 1, 1.0 / dx**2)
    upper = lower.copy()
    main[[0, -1]] = 1.0
    upper[0] = lower[-1] = 0.0
    A = sp.diags_array([lower, main, upper], offsets=[-1, 0, 1], format="csc")
    b = np.exp(x)
    b[[0, -1]] = 0.0
    return spla.spsolve(A, b)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=201)
    parser.add_argument("--out", default=None, help="also write the table (Markdown) here")
    args = parser.parse_args()
    problem = exp_problem()
    rows = []
    for n in NS:
        method = Method(n=n, kernel="wendland_c4", hdx=5.0, form="corrected", degree=7)
        solve_bvp(problem, method)
        finite_differences(n)
        ours, fd, stages = [], [], []
        for _ in range(args.runs):
            t = time.perf_counter()
            res = solve_bvp(problem, method)
            ours.append(time.perf_counter() - t)
            stages.append(res.times)
            t = time.perf_counter()
            finite_differences(n)
            fd.append(time.perf_counter() - t)
        x = np.linspace(0.0, np.pi, n)
        fd_error = float(np.max(np.abs(finite_differences(n) - problem.exact(x[:, None]))))
        t_ours, t_fd = statistics.median(ours), statistics.median(fd)
        stage = {k: statistics.median(s[k] for s in stages) for k in stages[0] if k != "total"}
        rows.append((n, t_ours, t_fd, res.errors["max"], fd_error, stage))
        print(f"n={n}: sphkit {t_ours * 1e3:.3f} ms, FD {t_fd * 1e3:.3f} ms, ratio {t_ours / t_fd:.2f}", flush=True)
    lines = [
        f"Machine: {cpu_model()}, {os.cpu_count()} cores; Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}, sphkit {sphkit.__version__}; medians of {args.runs} alternated runs; "
        f"load average {os.getloadavg()[0]:.2f} at the end.",
        "",
        "| n | sphkit solve_bvp (ms) | scipy 3-point FD (ms) | ratio | sphkit max error | FD max error | sphkit stages (ms): "
        "plan / particles / neighbours / operators / boundary / solve |",
        "|---:|---:|---:|---:|---:|---:|---|",
    ]
    for n, t_ours, t_fd, err, fd_err, stage in rows:
        parts = " / ".join(f"{stage[k] * 1e3:.3f}" for k in stage)
        lines.append(
            f"| {n} | {t_ours * 1e3:.3f} | {t_fd * 1e3:.3f} | {t_ours / t_fd:.2f} | {err:.1e} | {fd_err:.1e} | {parts} |"
        )
    report(lines, args.out)


if __name__ == "__main__":
    main()
