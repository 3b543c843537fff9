"""Iterative solves at scale: sphkit GMRES + smoothed-aggregation multigrid against pyamg's
smoothed aggregation + GMRES (and sphkit's direct sparse LU where it fits), side by side.

    PYTHONPATH=python python bench/iterative.py [--cases 2d:250,2d:500,2d:1000,3d:30,3d:50] [--runs 3] [--out FILE]

Each case is Poisson on the unit square or cube exactly as ``sphkit.bvp`` builds it (corrected
Laplacian degree 3, Wendland C4, h = 1.3 dx, Dirichlet rows, rows equilibrated), u = prod
sin(pi x_k). Every (case, solver) runs in a process of its own, so its peak memory (``ru_maxrss``,
the matrix and the solve together) is its own.

- sphkit: ``sphkit.solve(A, b, solver="gmres", preconditioner="amg", rtol=1e-10)``; it stops on
  the true residual ``||b - A u|| <= 1e-10 ||b||``.
- pyamg: ``smoothed_aggregation_solver(A)`` (its defaults) and ``ml.solve(b, tol, accel="gmres")``.
  pyamg's ``tol`` applies to the residual its GMRES sees, which is preconditioned: at ``tol=1e-10``
  the true relative residual stays far above 1e-10. The bench therefore tightens ``tol`` by 10x
  until the true residual reaches 1e-10 (at most 1e-14) and reports that run, with its ``tol``,
  and beside it the run at ``tol=1e-10`` (as a pyamg user would call it) with the residual it
  really reached.
- direct: ``method="sparse_lu"`` with the particles' nested dissection, as ``sphkit.bvp`` does
  (only for the cases in ``--direct``: its fill grows too fast for the others).

The "end to end" column is ``sphkit.bvp.solve_bvp`` with ``solver="gmres"`` (particles,
neighbours, assembly, boundary rows and the solve) and its peak memory.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time

import numpy as np
from machine import cpu_model, report

PYAMG_TOLS = (1e-10, 1e-11, 1e-12, 1e-13, 1e-14)


def poisson(dim: int):
    from sphkit.boundary import Condition
    from sphkit.bvp import Problem

    sides = [s for axis in (("left", "right"), ("bottom", "top"), ("back", "front"))[:dim] for s in axis]
    return Problem(
        dim,
        [[0.0, 1.0]] * dim,
        lambda p: -dim * np.pi**2 * np.prod(np.sin(np.pi * p), axis=1),
        {s: Condition("dirichlet", 0.0) for s in sides},
        exact=lambda p: np.prod(np.sin(np.pi * p), axis=1),
    )


def method(m: int, solver: str):
    from sphkit.bvp import Method

    return Method(n=m, kernel="wendland_c4", hdx=1.3, solver=solver)


def system(dim: int, m: int):
    """The equilibrated matrix, right-hand side and exact solution that ``solve_bvp`` solves."""
    import scipy.sparse as sp

    from sphkit.pipeline.compose import assemble_system

    system = assemble_system(poisson(dim), method(m, "gmres"))
    A, b = sp.csr_array(system.A), system.b
    scale = 1.0 / abs(A).max(axis=1).toarray().ravel()
    A = sp.csr_array(sp.diags_array(scale) @ A)
    ps = system.placed.particles
    return A, b * scale, poisson(dim).exact(ps.points), ps


def peak_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB on Linux


def child(dim: int, m: int, solver: str) -> dict:
    """One (case, solver), measured in this process."""
    if solver == "end_to_end":
        t = time.perf_counter()
        res = __import__("sphkit.bvp", fromlist=["solve_bvp"]).solve_bvp(poisson(dim), method(m, "gmres"))
        (record,) = [r for r in res.built if r.stage == "solve"]
        return dict(
            total=time.perf_counter() - t,
            iterations=record.details["iterations"],
            relative_residual=record.details["relative_residual"],
            error=res.errors["max"],
            peak_gb=peak_gb(),
            stages={k: round(v, 3) for k, v in res.times.items()},
        )
    A, b, exact, ps = system(dim, m)
    built_gb = peak_gb()
    rel = lambda u: float(np.linalg.norm(b - A @ u) / np.linalg.norm(b))  # noqa: E731
    out = dict(n=A.shape[0], nnz=int(A.nnz), built_gb=built_gb)
    if solver == "sphkit":
        import sphkit

        t = time.perf_counter()
        sol = sphkit.solve(A, b, solver="gmres", preconditioner="amg", rtol=1e-10)
        out.update(total=time.perf_counter() - t, setup=sol.times["setup"], solve=sol.times["solve"])
        out.update(iterations=sol.iterations, levels=sol.levels, u=sol.u)
    elif solver == "direct":
        import sphkit

        t = time.perf_counter()
        order = sphkit.nested_dissection(ps.points, sphkit.kernel("wendland_c4", dim).support * 1.3 * ps.spacing)
        sol = sphkit.solve(A, b, solver="sparse_lu", ordering=order)
        out.update(total=time.perf_counter() - t, iterations=0, u=sol.u)
    elif solver == "pyamg":
        import pyamg

        for tol in PYAMG_TOLS:
            residuals: list[float] = []
            t = time.perf_counter()
            ml = pyamg.smoothed_aggregation_solver(A)
            setup = time.perf_counter() - t
            u = ml.solve(b, tol=tol, accel="gmres", maxiter=1000, residuals=residuals)
            total = time.perf_counter() - t
            out.update(total=total, setup=setup, solve=total - setup)
            out.update(iterations=len(residuals) - 1, levels=len(ml.levels), u=u, tol=tol)
            if tol == PYAMG_TOLS[0]:  # pyamg as its users call it, whatever residual it reaches
                out["nominal"] = dict(total=total, iterations=len(residuals) - 1, relative_residual=rel(u))
            if rel(u) <= 1e-10:
                break
    u = out.pop("u")
    out.update(relative_residual=rel(u), error=float(np.max(np.abs(u - exact))), peak_gb=peak_gb())
    return out


def run_child(dim: int, m: int, solver: str) -> dict:
    cmd = [sys.executable, __file__, "--child", f"{dim}d:{m}:{solver}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ})
    if proc.returncode != 0:
        return dict(failed=proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"exit {proc.returncode}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def median_run(dim: int, m: int, solver: str, runs: int) -> dict:
    """The run with the median total time of ``runs`` processes (a failure ends it)."""
    results = []
    for _ in range(runs):
        r = run_child(dim, m, solver)
        if "failed" in r:
            return r
        results.append(r)
    return sorted(results, key=lambda r: r["total"])[len(results) // 2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", default="2d:250,2d:500,2d:1000,3d:30,3d:50")
    ap.add_argument("--direct", default="2d:250,2d:500,3d:30", help="cases that also run the direct solve")
    ap.add_argument("--end-to-end", default="3d:100", help="cases run end to end through solve_bvp (sphkit only)")
    ap.add_argument("--runs", type=int, default=1, help="processes per row; the median run is shown")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    if args.child:
        case, _, solver = args.child.rpartition(":")
        dim, m = case.split("d:")
        print(json.dumps(child(int(dim), int(m), solver)))
        return
    load = os.getloadavg()[0]
    lines = [
        f"Command: `PYTHONPATH=python python bench/iterative.py --cases {args.cases} --direct {args.direct} "
        f"--end-to-end {args.end_to_end} --runs {args.runs}`  ",
        f"Machine: {cpu_model()}, nproc = {os.cpu_count()}; Python {platform.python_version()}; each run in its own "
        f"process, the median of {args.runs} shown; load average {load:.1f} at the start.",
        "",
        "| case | n | nnz | solver | total (s) | setup (s) | solve (s) | iterations | true rel. residual | max error "
        "| peak memory (GB) | time / sphkit |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    direct = set(args.direct.split(",")) if args.direct else set()
    for case in args.cases.split(","):
        dim, m = (int(v) for v in case.split("d:"))
        rows = [("sphkit GMRES + AMG", median_run(dim, m, "sphkit", args.runs))]
        rows.append(("pyamg SA + GMRES", median_run(dim, m, "pyamg", args.runs)))
        if case in direct:
            rows.append(("sphkit sparse LU (nested dissection)", median_run(dim, m, "direct", args.runs)))
        base = rows[0][1].get("total", float("nan"))
        nominal = rows[1][1].pop("nominal", None)
        for name, r in rows:
            if "failed" in r:
                lines.append(f"| {dim}D {m}^{dim} | | | {name} | failed: {r['failed']} | | | | | | | |")
                continue
            label = name + (f" (tol {r['tol']:.0e})" if "tol" in r else "")
            fmt = lambda k: f"{r[k]:.2f}" if k in r else ""  # noqa: E731
            lines.append(
                f"| {dim}D {m}^{dim} | {r['n']:,} | {r['nnz']:,} | {label} | {r['total']:.2f} | {fmt('setup')} | "
                f"{fmt('solve')} | {r['iterations']} | {r['relative_residual']:.1e} | {r['error']:.3e} | "
                f"{r['peak_gb']:.2f} | {r['total'] / base:.2f} |"
            )
            if name.startswith("pyamg") and nominal and r["tol"] != PYAMG_TOLS[0]:
                lines.append(
                    f"| {dim}D {m}^{dim} | | | pyamg SA + GMRES (tol 1e-10, as called) | {nominal['total']:.2f} | | | "
                    f"{nominal['iterations']} | {nominal['relative_residual']:.1e} | | | {nominal['total'] / base:.2f} |"
                )
        print(f"{dim}D {m}^{dim} done", flush=True)
    for case in args.end_to_end.split(",") if args.end_to_end else []:
        dim, m = (int(v) for v in case.split("d:"))
        r = run_child(dim, m, "end_to_end")
        lines += ["", f"End to end, {dim}D {m}^{dim} through `solve_bvp(solver='gmres')`: " + json.dumps(r)]
        print(lines[-1], flush=True)
    report(lines, args.out)


if __name__ == "__main__":
    main()
