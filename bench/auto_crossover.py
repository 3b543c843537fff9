"""``method="auto"`` against both of the paths it chooses between, up to 100,000 unknowns.

    PYTHONPATH=python python bench/auto_crossover.py [--runs 7] [--out FILE]

Poisson on the unit square and cube as ``sphkit.bvp`` builds it (corrected Laplacian degree 3,
Wendland C4, h = 1.3 dx, Dirichlet rows), solved through ``solve_bvp`` with ``solver="auto"``,
``"sparse_lu"`` (with the particles' nested dissection, as ``auto`` would use it) and
``"gmres"`` (with multigrid); the time is the solve stage's (``times["solve"]``: the choice,
the ordering, the factorisation or the iterations), median of ``--runs``, the three solvers
alternating. Goal (issue 13): ``auto`` never more than 1.2x slower than the better of the two.
3D stops at 30^3 (27,000 unknowns): the 3D sparse LU's time grows like n^2 (4 s at 30^3, 126 s
at 50^3 in an earlier measurement), far past the iterative solve's.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics

from iterative import method, poisson
from machine import cpu_model, report

import sphkit.bvp as bvp

CASES = [(2, m) for m in (16, 22, 23, 30, 45, 70, 100, 150, 220, 316)] + [(3, m) for m in (7, 8, 10, 14, 20, 30)]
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
        "| case | unknowns | auto picks | auto (ms) | sparse LU (ms) | GMRES + AMG (ms) | auto / better |",
        "|---|---:|---|---:|---:|---:|---:|",
    ]
    worst = 0.0
    for dim, m in CASES:
        problem = poisson(dim)
        times: dict[str, list[float]] = {s: [] for s in SOLVERS}
        picked = ""
        for _ in range(args.runs):
            for solver in SOLVERS:
                res = bvp.solve_bvp(problem, method(m, solver))
                times[solver].append(res.times["solve"])
                if solver == "auto":
                    picked = res.method
        med = {s: statistics.median(t) * 1e3 for s, t in times.items()}
        ratio = med["auto"] / min(med["sparse_lu"], med["gmres"])
        worst = max(worst, ratio)
        lines.append(
            f"| {dim}D {m}^{dim} | {m**dim:,} | {picked} | {med['auto']:.2f} | {med['sparse_lu']:.2f} | "
            f"{med['gmres']:.2f} | {ratio:.2f} |"
        )
        print(lines[-1], flush=True)
    lines += ["", f"Worst auto / better: {worst:.2f}."]
    report(lines, args.out)


if __name__ == "__main__":
    main()
