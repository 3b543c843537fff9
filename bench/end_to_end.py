"""End-to-end `solve_bvp` at scale: time, peak memory, the solve path taken and the error.

    PYTHONPATH=python python bench/end_to_end.py [--cases 3d50,2d500] [--runs 1] [--path DIR]

Each case is a manufactured Poisson problem on the unit box with Dirichlet walls, solved by
``sphkit.solve_bvp`` with ``Method(n=, degree=, hdx=)`` and everything else at its default
(``estimate=False``), in a fresh process: the peak is that process's ``ru_maxrss``. Cases:

- ``3d50``: 3D 50^3 particles, degree 5, h 2.5 dx;
- ``2d500``: 2D 500^2, degree 7, h 3.5 dx (``auto`` damps it);
- ``3d100``: 3D 100^3, degree 3, h 2.5 dx (about 1e6 unknowns and 5e8 operator entries).

Prints one table row per case: the median time over ``runs`` processes, the largest peak, the
stage times of the median run, the solver and its iterations, and the max error.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CASES = {  # name: (dim, particles per axis, degree, h / dx)
    "3d50": (3, 50, 5, 2.5),
    "2d500": (2, 500, 7, 3.5),
    "3d100": (3, 100, 3, 2.5),
}

CHILD = r"""
import json, resource, sys, time
import numpy as np
import sphkit
from sphkit import Method, Problem
from sphkit.boundary import Condition
dim, n, degree, hdx = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
sides = ("left", "right", "bottom", "top", "back", "front")[: 2 * dim]
if dim == 2:  # lap u = -5 u
    u = lambda p: np.sin(2 * p[:, 0]) * np.cos(p[:, 1]); c = -5.0
else:  # lap u = (-1 - 1 + 1/4) u
    u = lambda p: np.sin(p[:, 0]) * np.cos(p[:, 1]) * np.exp(p[:, 2] / 2); c = -1.75
problem = Problem(dim, [(0, 1)] * dim, rhs=lambda p: c * u(p), boundary={s: Condition("dirichlet", u) for s in sides}, exact=u)
t = time.perf_counter()
r = sphkit.solve_bvp(problem, Method(n=n, degree=degree, hdx=hdx), estimate=False)
seconds = time.perf_counter() - t
print(json.dumps({
    "seconds": seconds,
    "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6,
    "solver": r.solver,
    "iterations": r.iterations,
    "error": r.errors["max"],
    "times": {k: v for k, v in r.times.items() if k != "total"},
}))
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default="3d50,2d500", help=f"comma-separated, of {', '.join(CASES)}")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--path", help="PYTHONPATH of the sphkit to run (default: this tree's)")
    args = ap.parse_args()
    names = args.cases.split(",")
    unknown = [c for c in names if c not in CASES]
    if unknown:
        ap.error(f"unknown case {unknown[0]!r}: choose from {', '.join(CASES)}")
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python")
    env = dict(os.environ, PYTHONPATH=args.path or here)
    print("load average at the start: " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    print("| case | unknowns | seconds | peak (GB) | stages (s) | solver | iterations | max error |")
    print("|---|---:|---:|---:|---|---|---:|---:|")
    for name in names:
        dim, n, degree, hdx = CASES[name]
        runs = []
        for _ in range(args.runs):
            out = subprocess.run(
                [sys.executable, "-c", CHILD, str(dim), str(n), str(degree), str(hdx)],
                env=env,
                capture_output=True,
                text=True,
            )
            if out.returncode != 0:
                last = (out.stderr.strip().splitlines() or ["no output"])[-1]
                print(f"| {name} | {n**dim} | failed: {last} | | | | | |")
                break
            runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
        if not runs:
            continue
        runs.sort(key=lambda r: r["seconds"])
        median = runs[len(runs) // 2]
        stages = ", ".join(f"{k} {v:.1f}" for k, v in median["times"].items() if v >= 0.05)
        peak = max(r["peak_gb"] for r in runs)
        label = f"{dim}D {n}^{dim}, degree {degree}, h {hdx} dx"
        print(
            f"| {label} | {n**dim} | {statistics.median(r['seconds'] for r in runs):.1f} | {peak:.2f} | {stages} "
            f"| {median['solver']} | {median['iterations']} | {median['error']:.2e} |"
        )
    print("load average at the end: " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))


if __name__ == "__main__":
    main()
