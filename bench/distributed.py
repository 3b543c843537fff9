"""The distributed path against the serial one: 2D Poisson on n x n particles of the unit
square, degree 3, end to end (``solve_bvp``), each configuration in its own process.

    PYTHONPATH=python python bench/distributed.py [--n 1000] [--runs 3] [--out FILE]

Configurations: the serial path on all cores; the distributed path under ``mpiexec -n P``
(P = 1, 2, 3; 3 is oversubscribed on a 2-core machine) with one thread per rank. Each process
reports its wall time for the whole solve (the slowest rank's for the distributed runs), the
stage times and its peak resident memory (``ru_maxrss``, the largest over the ranks).
Medians over ``--runs`` runs, alternating the configurations.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def case(n: int, distributed: bool) -> None:
    """One solve in this process; prints a JSON line (rank 0 for the distributed runs)."""
    import numpy as np

    import sphkit
    from sphkit import Method, Problem
    from sphkit.boundary import Condition

    def u(p):
        return np.sin(2 * p[:, 0]) * np.cos(p[:, 1])

    walls = {s: Condition("dirichlet", u) for s in ("left", "right", "bottom", "top")}
    problem = Problem(2, [(0, 1), (0, 1)], rhs=lambda p: -5 * u(p), boundary=walls, exact=u)
    method = Method(n=n, degree=3)
    comm = None
    if distributed:
        from mpi4py import MPI

        comm = MPI.COMM_WORLD
        comm.Barrier()
    t0 = time.perf_counter()
    result = sphkit.solve_bvp(problem, method, estimate=False, comm=comm if distributed else False)
    seconds = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    line = {"seconds": seconds, "peak": peak, "error": result.errors["max"], "iterations": result.iterations}
    line["times"] = {k: v for k, v in result.times.items() if k != "total"}
    if distributed:
        from mpi4py import MPI

        line["seconds"] = comm.allreduce(seconds, op=MPI.MAX)
        line["peak"] = comm.allreduce(peak, op=MPI.MAX)
        if comm.Get_rank() != 0:
            return
    print(json.dumps(line), flush=True)


def run(label: str, n: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "python")}
    me = [sys.executable, "-W", "ignore", __file__, "--case", str(n)]
    if label == "serial":
        command = me
    else:
        ranks = int(label.split("=")[1])
        env.update(RAYON_NUM_THREADS="1", OMP_NUM_THREADS="1")
        command = ["mpiexec", "--allow-run-as-root", "--oversubscribe", "-n", str(ranks), *me, "--distributed"]
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--ranks", default="1,2,3")
    parser.add_argument("--out", default=None)
    parser.add_argument("--case", type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--distributed", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case is not None:
        case(args.case, args.distributed)
        return
    labels = ["serial", *(f"P={p}" for p in args.ranks.split(","))]
    results: dict[str, list[dict]] = {label: [] for label in labels}
    for _ in range(args.runs):
        for label in labels:
            results[label].append(run(label, args.n))
            print(label, json.dumps(results[label][-1]), flush=True)
    serial = statistics.median(r["seconds"] for r in results["serial"])
    one = statistics.median(r["seconds"] for r in results.get("P=1", results["serial"]))
    serial_peak = statistics.median(r["peak"] for r in results["serial"])
    lines = [
        f"2D Poisson, {args.n}^2 particles, degree 3, end to end; medians of {args.runs} runs; load average "
        f"{os.getloadavg()[0]:.2f} at the end.",
        "",
        "| configuration | seconds | / serial | / P=1 | peak memory per process (MB) | / serial | iterations | max error "
        "| stages (s) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for label in labels:
        rs = results[label]
        t = statistics.median(r["seconds"] for r in rs)
        peak = statistics.median(r["peak"] for r in rs)
        stages = ", ".join(f"{k} {statistics.median(r['times'][k] for r in rs):.2f}" for k in rs[0]["times"])
        lines.append(
            f"| {label} | {t:.2f} | {t / serial:.2f} | {t / one:.2f} | {peak / 1e6:.0f} | {peak / serial_peak:.2f} | "
            f"{rs[-1]['iterations']} | {rs[-1]['error']:.2e} | {stages} |"
        )
    table = "\n".join(lines)
    print(table)
    if args.out:
        Path(args.out).write_text(table + "\n")


if __name__ == "__main__":
    main()
