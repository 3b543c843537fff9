"""``method="auto"`` against both of the paths it chooses between, up to 100,000 unknowns.

    PYTHONPATH=python python bench/auto_crossover.py [--runs 7] [--out FILE]

Poisson on the unit square and cube as ``sphkit.bvp`` builds it (corrected Laplacian degree 3,
Wendland C4, h = 1.3 dx, Dirichlet rows; and the wider stencils ``tolerance`` and the sweep use:
degree 3 at h = 2.5 dx, degree 5 at 3.75 dx in 2D and 2.5 dx in 3D), solved through ``solve_bvp``
with ``solver="auto"``,
``"sparse_lu"`` (with the particles' nested dissection, as ``auto`` would use it) and
``"gmres"`` (with multigrid); the time is the solve stage's (``times["solve"]``: the choice,
the ordering, the factorisation or the iterations), median of ``--runs``, the three solvers
alternating. Goal: ``auto`` never more than 1.2x slower than the better of the two
(on the wide degree-5 stencils GMRES converges too slowly to win, and ``auto`` pays the
iterations it takes to see that).
3D stops at 30^3 (27,000 unknowns): the 3D sparse LU's time grows like n^2 (4 s at 30^3, 126 s
at 50^3 in an earlier measurement), far past the iterative solve's.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
from dataclasses import replace

from iterative import method, poisson
from machine import cpu_model, report

import sphkit.bvp as bvp
from sphkit import ConvergenceError

NARROW = (3, 1.3)
#: (dim, m, (degree, h in spacings))
CASES = (
    [(2, m, NARROW) for m in (16, 22, 23, 30, 45, 70, 100, 150, 220, 316)]
    + [(3, m, NARROW) for m in (7, 8, 10, 14, 20, 30)]
    + [(2, m, (3, 2.5)) for m in (24, 49, 88)]
    + [(2, m, (5, 3.75)) for m in (24, 36, 49, 88)]
    + [(3, m, (3, 2.5)) for m in (8, 12, 16)]
    + [(3, m, (5, 2.5)) for m in (12, 16)]
)
SOLVERS = ("auto", "sparse_lu", "gmres")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    load = os.getloadavg()[0]
    lines = [
        f"Command: `PYTHONPATH=python python bench/auto_crossover.py --runs {args.runs}`  ",
        f"Machine: {cpu_model()}, nproc = {os.cpu_count()}; Python {platform.python_version()}; medians of "
        f"{args.runs} alternated runs; load average {load:.1f} at the start.",
        "",
        "| case | stencil | unknowns | auto picks | auto (ms) | sparse LU (ms) | GMRES + AMG (ms) | GMRES iterations "
        "| auto / better |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    worst = 0.0
    for dim, m, (degree, h) in CASES:
        problem = poisson(dim)
        times: dict[str, list[float]] = {s: [] for s in SOLVERS}
        picked, iterations = "", "no convergence"
        for _ in range(args.runs):
            for solver in SOLVERS:
                try:
                    res = bvp.solve_bvp(problem, replace(method(m, solver), degree=degree, h=h))
                except ConvergenceError:  # GMRES alone, short of rtol in maxiter
                    times[solver].append(math.inf)
                    continue
                times[solver].append(res.times["solve"])
                if solver == "auto":
                    picked = res.method
                if solver == "gmres":
                    iterations = str(res.iterations)
        med = {s: statistics.median(t) * 1e3 for s, t in times.items()}
        ratio = med["auto"] / min(med["sparse_lu"], med["gmres"])
        if (degree, h) == NARROW:
            worst = max(worst, ratio)
        lines.append(
            f"| {dim}D {m}^{dim} | degree {degree}, h = {h} dx | {m**dim:,} | {picked} | {med['auto']:.2f} | "
            f"{med['sparse_lu']:.2f} | {med['gmres']:.2f} | {iterations} | {ratio:.2f} |"
        )
        print(lines[-1], flush=True)
    lines += ["", f"Worst auto / better on the narrow stencils: {worst:.2f}."]
    report(lines, args.out)


if __name__ == "__main__":
    main()
