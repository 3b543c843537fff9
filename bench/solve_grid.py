"""The iterative path over the operators sphkit assembles: GMRES with smoothed-aggregation
multigrid against the sparse LU and pyamg, on a grid of configurations, each in its own process.

    PYTHONPATH=python python bench/solve_grid.py [--only NAME,...] [--quick] [--out docs/solve_grid.md]

Every configuration is a manufactured Poisson problem, ``a lap u = f`` with u = sin(2x) cos(y)
(2D) or sin(2x) cos(y) exp(z) (3D), its system built by the stages of ``sphkit.bvp`` (plan,
particles, neighbours, operators, boundary) and row-equilibrated as the solve stage does. The
grid spans 2D and 3D; degrees 3, 5 and 7 at the h each degree needs and about 1.5x it; lattices,
jittered lattices (jitter 0.3) and particles generated on a disc, a plate with a hole and a
ball; Dirichlet walls, and a Neumann condition on the hole; ``damping="auto"`` (residual damping
where the lattice symbol is positive) and ``"none"``.

For each configuration, in one process and the same run:

- ``sparse LU``: ``sphkit.solve(solver="sparse_lu")`` with the particles' nested dissection (the
  reference: the iterative path must reach rtol 1e-10 wherever it solves);
- ``sphkit``: ``sphkit.solve(solver="gmres", preconditioner="amg", rtol=1e-10, maxiter=100)``,
  which stops on the true residual; setup and solve together;
- ``surrogate``: the same GMRES with the multigrid built from the pipeline's low-order
  surrogate (``sphkit.pipeline.surrogate``: degree 3 at h = 1.3 dx, the system's boundary rows,
  rows scaled as the system's), Gauss-Seidel smoothing, its sweeps and V-cycles per iteration;
  marked ``*`` where the solve stage's rule uses it;
- ``pyamg``: ``smoothed_aggregation_solver(A, strength=("classical", {"theta": 0.25}))`` and its
  GMRES, with ``tol`` tightened by 10x until the true residual reaches 1e-10 (its ``tol``
  applies to the preconditioned residual), at most 300 iterations; setup and solve together;
- ``auto``: the pipeline's solve stage (``solver="auto"``, with the surrogate where its rule
  says): what it chose ("+ surrogate" when it used one).

A solve that does not converge shows the relative residual it reached in parentheses.

Times are single runs (each case takes seconds; the ratios between peers of one row are what the
table is for). ``--quick`` halves the sizes.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
from machine import cpu_model, report

PYAMG_TOLS = (1e-10, 1e-11, 1e-12, 1e-13, 1e-14)
ITERATIONS = 100


def _configs() -> dict[str, dict]:
    """Name -> configuration (shape, degree, h in spacings, size, layout, damping)."""
    out: dict[str, dict] = {}

    def add(shape, degree, h, size, layout="auto", dampings=("auto", "none"), neumann=False):
        for damping in dampings:
            tag = f"{shape}{'-neumann' if neumann else ''}-{layout if layout != 'auto' else 'default'}"
            name = f"{tag}-d{degree}-h{h:g}-{damping}"
            out[name] = dict(
                shape=shape, degree=degree, h=h, size=size, layout=layout, damping=damping, neumann=neumann
            )

    for degree, h in ((3, 1.3), (3, 2.0), (5, 2.5), (5, 3.75), (7, 3.5), (7, 5.0)):
        add("square", degree, h, 100)
    for degree, h in ((3, 1.3), (5, 2.5), (7, 3.5)):
        add("square", degree, h, 100, layout="jittered")
    for degree, h in ((3, 2.0), (5, 2.5), (7, 3.5)):
        add("disc", degree, h, 0.01)
    for degree, h in ((3, 2.0), (5, 2.5)):
        add("plate", degree, h, 0.01, neumann=True)
    add("plate", 7, 3.5, 0.01)
    for degree, h in ((3, 1.3), (3, 2.5), (5, 2.5), (5, 3.75)):
        add("cube", degree, h, 20 if h < 3 else 14)
    add("cube", 3, 2.5, 20, layout="jittered")
    for degree, h in ((3, 2.0), (5, 2.5)):
        add("ball", degree, h, 0.08)
    return out


CONFIGS = _configs()


def _problem(shape: str, neumann: bool):
    from sphkit import geometry
    from sphkit.boundary import Condition
    from sphkit.bvp import Problem

    if shape in ("square", "disc", "plate"):

        def u(p):
            return np.sin(2 * p[:, 0]) * np.cos(p[:, 1])

        def grad(p):
            return np.stack([2 * np.cos(2 * p[:, 0]) * np.cos(p[:, 1]), -np.sin(2 * p[:, 0]) * np.sin(p[:, 1])], 1)

        rhs, dim = (lambda p: -5 * u(p)), 2
    else:

        def u(p):
            return np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) * np.exp(p[:, 2])

        rhs, dim = (lambda p: -4 * u(p)), 3
    if shape == "square":
        domain = [(0.0, 1.0)] * 2
        parts = ("left", "right", "bottom", "top")
    elif shape == "cube":
        domain = [(0.0, 1.0)] * 3
        parts = ("left", "right", "bottom", "top", "back", "front")
    else:
        domain = {
            "disc": geometry.Disc([0.5, 0.5], 0.5),
            "plate": geometry.Box([0, 0], [1, 1]) - geometry.Disc([0.5, 0.5], 0.2).rename(outer="hole"),
            "ball": geometry.Ball([0.5, 0.5, 0.5], 0.5),
        }[shape]
        parts = domain.parts
    boundary = {part: Condition("dirichlet", u) for part in parts}
    if neumann:
        # outward from the plate: into the hole, towards its centre
        def normal_derivative(p):
            towards = np.array([0.5, 0.5]) - p
            return np.sum(grad(p) * towards / np.linalg.norm(towards, axis=1, keepdims=True), axis=1)

        boundary["hole"] = Condition("neumann", normal_derivative)
    return Problem(dim, domain, rhs=rhs, boundary=boundary, exact=u)


def _system(config: dict):
    """(A equilibrated, b, particles, exact, reach, damping, the surrogate's matrix with A's row
    scales (None when the particles leave it too few neighbours), whether the solve stage's rule
    uses it, and the raw system for the solve stage) as the pipeline's stages build them."""
    import scipy.sparse as sp

    from sphkit import bvp
    from sphkit.pipeline.compose import assemble_system
    from sphkit.pipeline.surrogate import build_surrogate, surrogate_assembly, surrogate_reason

    problem = _problem(config["shape"], config["neumann"])
    size = config["size"]
    sizing = {"n": size} if isinstance(size, int) else {"spacing": size}
    method = bvp.Method(hdx=config["h"], degree=config["degree"], layout=config["layout"], jitter=0.3,
                        damping=config["damping"], **sizing)  # fmt: skip
    system = assemble_system(problem, method)
    plan, placed, b = system.plan, system.placed, system.b
    raw = sp.csr_array(system.A)
    scale = 1.0 / np.asarray(abs(raw).max(axis=1).todense()).ravel()
    A = sp.csr_array(sp.diags_array(scale) @ raw)
    A.sort_indices()
    # the neighbours stage searches for the surrogate only where the plan will use it; the
    # grid builds it everywhere, for comparison
    search = system.surrogate_search or surrogate_assembly(plan, placed)
    surrogate = build_surrogate(plan, placed, search, raw)
    S = None if surrogate is None else sp.csr_array(sp.diags_array(scale) @ surrogate.matrix)
    ruled = surrogate_reason(plan, system.surrogate_search, raw) == ""
    ps = placed.particles
    return A, scale * b, ps, problem.exact(ps.points), plan.reach, plan.damping, S, ruled, system


def run_case(name: str) -> dict:
    """Every solver on configuration `name` (in this process)."""
    import pyamg

    import sphkit
    from sphkit.pipeline.solve import solve_system
    from sphkit.pipeline.surrogate import SURROGATE_CYCLES, SURROGATE_SWEEPS

    config = CONFIGS[name]
    t0 = time.perf_counter()
    A, b, ps, exact, reach, damping, S, ruled, system = _system(config)
    out: dict = {"name": name, "n": A.shape[0], "nnz_row": A.nnz / A.shape[0], "damping": damping}
    out["assembly"] = time.perf_counter() - t0
    scale = max(np.abs(exact).max(), 1e-300)
    order = sphkit.nested_dissection(ps.points, reach)
    t = time.perf_counter()
    try:
        lu = sphkit.solve(A, b, solver="sparse_lu", ordering=order)
        out["lu"] = {"seconds": time.perf_counter() - t, "error": float(np.abs(lu.u - exact).max() / scale)}
    except Exception as exc:  # a row of the table, not a crash
        out["lu"] = {"failed": f"{type(exc).__name__}: {exc}"[:200]}
    t = time.perf_counter()
    try:
        it = sphkit.solve(A, b, solver="gmres", preconditioner="amg", rtol=1e-10, maxiter=ITERATIONS)
        out["sphkit"] = {
            "seconds": time.perf_counter() - t,
            "iterations": it.iterations,
            "smoother": it.smoother,
            "escalated_after": it.escalated_after,
            "error": float(np.abs(it.u - exact).max() / scale),
        }
    except Exception as exc:
        out["sphkit"] = _failure(exc, t)
    t = time.perf_counter()
    if S is None:
        out["surrogate"] = {"failed": "the particles leave a surrogate row too few neighbours", "seconds": 0.0}
    else:
        try:
            it = sphkit.solve(
                A, b, solver="gmres", preconditioner="amg", rtol=1e-10, maxiter=ITERATIONS, preconditioner_matrix=S,
                smoother="gauss_seidel", sweeps=SURROGATE_SWEEPS, cycles=SURROGATE_CYCLES,
            )  # fmt: skip
            out["surrogate"] = {
                "seconds": time.perf_counter() - t,
                "iterations": it.iterations,
                "error": float(np.abs(it.u - exact).max() / scale),
            }
        except Exception as exc:
            out["surrogate"] = _failure(exc, t)
    out["surrogate"]["ruled"] = ruled
    t = time.perf_counter()
    ml = pyamg.smoothed_aggregation_solver(A, strength=("classical", {"theta": 0.25}))
    setup = time.perf_counter() - t
    out["pyamg"] = {"failed": "no tol reached a true residual of 1e-10 in 300 iterations"}
    for tol in PYAMG_TOLS:
        t = time.perf_counter()
        residuals: list = []
        u = ml.solve(b, tol=tol, accel="gmres", maxiter=300, residuals=residuals)
        true = float(np.linalg.norm(b - A @ u) / np.linalg.norm(b))
        if true <= 1e-10:
            seconds = setup + time.perf_counter() - t
            out["pyamg"] = {"seconds": seconds, "iterations": len(residuals) - 1, "tol": tol}
            break
    t = time.perf_counter()
    try:
        (auto, _), records = solve_system(system.plan, system.placed, (system.A, system.b), system.surrogate_search)
        used = bool(records[0].details.get("surrogate"))
        out["auto"] = {
            "solver": auto.solver + (" + surrogate" if used and auto.solver == "gmres" else ""),
            "seconds": time.perf_counter() - t,
            "fallback": auto.fallback_kind,
        }
    except Exception as exc:
        out["auto"] = {"solver": type(exc).__name__, "seconds": time.perf_counter() - t}
    return out


def _failure(exc: Exception, started: float) -> dict:
    """A solve that raised: what, the relative residual it reached (if it says) and the time."""
    return {
        "failed": f"{type(exc).__name__}: {exc}"[:300],
        "seconds": time.perf_counter() - started,
        "reached": getattr(exc, "relative_residual", None),
    }


def _unconverged(cell: dict) -> tuple[str, str]:
    """The iterations and time cells of a solve that did not converge."""
    reached = cell.get("reached")
    return ("no" + (f" ({reached:.0e})" if reached is not None else ""), f"({cell['seconds']:.2f})")


def _row(r: dict) -> str:
    lu, it, pa, auto, sur = r["lu"], r["sphkit"], r["pyamg"], r["auto"], r["surrogate"]
    lu_cell = f"{lu['seconds']:.2f} s" if "seconds" in lu else "fails"
    if "iterations" in it:
        smoother = it["smoother"].replace("_", "-")
        if it["escalated_after"] is not None:
            smoother += f" from {it['escalated_after']}"
        it_cell = f"{it['iterations']} ({smoother})"
        it_time = f"{it['seconds']:.2f}"
    else:
        it_cell, it_time = _unconverged(it)
    if "iterations" in sur:
        sur_cell, sur_time = f"{sur['iterations']}", f"{sur['seconds']:.2f}"
    elif sur["seconds"]:
        sur_cell, sur_time = _unconverged(sur)
    else:
        sur_cell, sur_time = "none", ""
    sur_cell += "*" if sur["ruled"] else ""
    if "seconds" in pa:
        pa_cell = f"{pa['iterations']} / {pa['seconds']:.2f}"
        ratio = f"{pa['seconds'] / it['seconds']:.1f}" if "iterations" in it else ""
    else:
        pa_cell, ratio = "no", ""
    return (
        f"| {r['name']} | {r['n']:,} | {r['nnz_row']:.0f} | {r['damping']} | {lu_cell} | {it_cell} | {it_time} | "
        f"{sur_cell} | {sur_time} | {pa_cell} | {ratio} | {auto['solver']} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", default="", help="comma-separated configuration names (default: all)")
    parser.add_argument("--quick", action="store_true", help="half the sizes")
    parser.add_argument("--case", help=argparse.SUPPRESS)  # one configuration, in this process
    parser.add_argument("--out")
    args = parser.parse_args()
    if args.quick:
        for c in CONFIGS.values():
            c["size"] = c["size"] // 2 if isinstance(c["size"], int) else c["size"] * 2
    if args.case:
        print(json.dumps(run_case(args.case)))
        return
    names = [n for n in args.only.split(",") if n] or list(CONFIGS)
    rows = []
    for name in names:
        cmd = [sys.executable, __file__, "--case", name] + (["--quick"] if args.quick else [])
        done = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy())
        if done.returncode != 0:
            print(f"{name}: exit {done.returncode}: {done.stderr[-500:]}", file=sys.stderr)
            continue
        r = json.loads(done.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(_row(r), file=sys.stderr, flush=True)
    converged = [r for r in rows if "iterations" in r["sphkit"]]
    ruled = [r for r in rows if r["surrogate"]["ruled"]]
    either = [r for r in rows if "iterations" in r["sphkit"] or "iterations" in r["surrogate"]]
    path = [r for r in rows if "iterations" in (r["surrogate"] if r["surrogate"]["ruled"] else r["sphkit"])]
    solvable = [r for r in rows if "seconds" in r["lu"]]
    reached = [r for r in solvable if "iterations" in r["sphkit"]]
    faster = [r for r in converged if "seconds" in r["pyamg"]]
    ratios = sorted(r["pyamg"]["seconds"] / r["sphkit"]["seconds"] for r in faster)
    lines = [
        f"Machine: {cpu_model()}, {os.cpu_count()} cores; single runs per cell.",
        "",
        "| configuration | unknowns | entries / row | damping | sparse LU | sphkit iterations (smoother) | "
        "sphkit s | surrogate iterations | surrogate s | pyamg iterations / s | pyamg / sphkit | auto |",
        "|---|---:|---:|---|---:|---|---:|---:|---:|---:|---:|---|",
        *(_row(r) for r in rows),
        "",
        f"The iterative path reached rtol 1e-10 within {ITERATIONS} iterations in {len(reached)} of the "
        f"{len(solvable)} configurations the sparse LU solves ({len(converged)} of {len(rows)} in all).",
        f"With the surrogate where the solve stage's rule puts it ({len(ruled)} configurations, marked *), "
        f"{len(path)} of {len(rows)} converge; with the better of the two, {len(either)}.",
    ]
    if ratios:
        lines.append(
            f"Where both converged ({len(ratios)}), pyamg's time over sphkit's: median {np.median(ratios):.1f}, "
            f"smallest {ratios[0]:.1f}, largest {ratios[-1]:.1f}."
        )
    report(lines, args.out)


if __name__ == "__main__":
    main()
