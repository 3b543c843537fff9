"""A weak-scaling model of the distributed path, from per-rank costs measured at P = 1, 2, 3.

    PYTHONPATH=python python bench/distributed_model.py [--n 30] [--out docs/distributed_model.md]

Measured, each P in its own ``mpiexec`` run with one thread per rank, on a 3D box of n^3
particles (Poisson, degree 3), and at P = 1 also on (n/2)^3 so that per-row costs are slopes
(fixed costs, such as the interpreter's memory, cancel): per rank its owned rows and halo, the
assembly stages (neighbours, operators, boundary) and PETSc's (matrix, KSP setup, solve), the
iterations and its peak memory. Computed from the plans alone: the halo width per degree and dimension. Projected
from both: time and memory per rank for 1e8 particles in 3D on 256 ranks; the assumptions are
printed with the table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: the projection's assumptions (printed with it)
TARGET_PARTICLES = 1e8
TARGET_RANKS = 256
LATENCY = 2e-6  # seconds per message
BANDWIDTH = 5e9  # bytes per second per rank
NEIGHBOUR_RANKS_3D = 26
#: what --out writes above the tables
HEADER = """# The distributed path: a weak-scaling model

Written by `PYTHONPATH=python python bench/distributed_model.py --out docs/distributed_model.md`
(the script's docstring says what it measures and how it projects); see [distributed.md](distributed.md).

"""
#: matrix-vector products per GMRES iteration with a multigrid V-cycle (one for GMRES, about two
#: smoothing sweeps down and up on the finest level; coarser levels are small)
PRODUCTS_PER_ITERATION = 5


def measure(n: int) -> None:
    """One distributed solve under mpiexec; rank 0 prints every rank's costs as JSON."""
    import numpy as np
    from mpi4py import MPI

    from sphkit import Method, Problem
    from sphkit.boundary import Condition
    from sphkit.distributed import solve_bvp

    comm = MPI.COMM_WORLD

    def u(p):
        return np.sin(p[:, 0]) * np.cos(p[:, 1]) * np.exp(p[:, 2] / 2)

    sides = ("left", "right", "bottom", "top", "back", "front")
    problem = Problem(
        3, [(0, 1)] * 3, rhs=lambda p: -1.25 * u(p), boundary={s: Condition("dirichlet", u) for s in sides}, exact=u
    )
    comm.Barrier()
    t0 = time.perf_counter()
    result = solve_bvp(problem, Method(n=n, degree=3), comm=comm)
    seconds = time.perf_counter() - t0
    solve = next(r for r in result.built if r.stage == "solve").details
    partition = next(r for r in result.built if r.details.get("halo") is not None and r.stage == "particles").details
    own = len(result.u)
    line = {
        "rank": comm.Get_rank(),
        "owned": own,
        "halo": partition["halo"][comm.Get_rank()],
        "seconds": seconds,
        "times": {k: v for k, v in result.times.items() if k != "total"},
        "petsc": solve["times"],
        "iterations": result.iterations,
        "peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
    }
    every = comm.gather(line, root=0)
    if comm.Get_rank() == 0:
        print(json.dumps(every), flush=True)


def halo_widths() -> list[tuple[int, int, float, float]]:
    """(dim, degree, hdx, halo width in spacings) from the plans of the default methods."""
    from sphkit import Method, Problem
    from sphkit.boundary import Condition
    from sphkit.distributed.local import halo_width
    from sphkit.pipeline.plan import plan

    rows = []
    for dim in (2, 3):
        sides = ("left", "right", "bottom", "top", "back", "front")[: 2 * dim]
        problem = Problem(dim, [(0, 1)] * dim, rhs=1.0, boundary={s: Condition("dirichlet", 0.0) for s in sides})
        for degree in (3, 5, 7):
            p, _ = plan(problem, Method(n=40, degree=degree, damping="none"))
            rows.append((dim, degree, p.hdx, halo_width(p) / p.spacing))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=40)
    parser.add_argument("--out", default=None)
    parser.add_argument("--measure", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure is not None:
        measure(args.measure)
        return
    env = {**os.environ, "PYTHONPATH": str(ROOT / "python"), "RAYON_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}

    def run(ranks: int, n: int) -> list[dict]:
        command = [
            "mpiexec",
            "--allow-run-as-root",
            "--oversubscribe",
            "-n",
            str(ranks),
            sys.executable,
            "-W",
            "ignore",
        ]
        done = subprocess.run(
            [*command, __file__, "--measure", str(n)], capture_output=True, text=True, env=env, check=True
        )
        return json.loads(done.stdout.strip().splitlines()[-1])

    small = run(1, args.n // 2)[0]
    runs = {ranks: run(ranks, args.n) for ranks in (1, 2, 3)}
    lines = [
        f"Measured: 3D box, {args.n}^3 particles, degree 3 (Poisson, Dirichlet walls), one thread per rank, each P in "
        f"its own mpiexec run (P = 3 oversubscribes the 2 cores); load average {os.getloadavg()[0]:.2f} at the end.",
        "",
        "| P | rank | owned rows | halo | halo / owned | assembly stages (s) | PETSc matrix (s) | KSP setup (s) | KSP solve (s) "
        "| iterations | peak memory (MB) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for ranks, every in runs.items():
        for r in every:
            assembly = sum(r["times"][k] for k in ("neighbours", "operators", "boundary"))
            lines.append(
                f"| {ranks} | {r['rank']} | {r['owned']} | {r['halo']} | {r['halo'] / r['owned']:.2f} | {assembly:.3f} | "
                f"{r['petsc']['assembly']:.3f} | {r['petsc']['setup']:.3f} | {r['petsc']['solve']:.3f} | "
                f"{r['iterations']} | {r['peak'] / 1e6:.0f} |"
            )
    lines += ["", "Halo widths of the default methods (from the plans; damping none):", ""]
    lines += [
        "| dim | degree | hdx | halo width (spacings) | halo / owned, cube of 390,625 particles |",
        "|---:|---:|---:|---:|---:|",
    ]
    side = TARGET_PARTICLES / TARGET_RANKS
    widths = halo_widths()
    for dim, degree, hdx, w in widths:
        s = side ** (1 / dim) if dim == 3 else math.sqrt(side)
        ratio = ((s + 2 * w) ** dim - s**dim) / s**dim
        lines.append(f"| {dim} | {degree} | {hdx:.3g} | {w:.3g} | {ratio:.2f} |")
    # the projection: per-row costs as slopes between the two P = 1 runs
    (one,) = runs[1]
    rows, drows = one["owned"], one["owned"] - small["owned"]

    def slope(cost) -> float:
        return max(cost(one) - cost(small), 0.0) / drows

    assembly_per_row = slope(lambda r: sum(r["times"][k] for k in ("neighbours", "operators", "boundary")))
    matrix_per_row = slope(lambda r: r["petsc"]["assembly"])
    setup_per_row = slope(lambda r: r["petsc"]["setup"])
    iteration_per_row = slope(lambda r: r["petsc"]["solve"] / max(r["iterations"], 1))
    memory_per_row = slope(lambda r: r["peak"])
    w3 = next(w for dim, degree, _, w in widths if dim == 3 and degree == 3)
    s = side ** (1 / 3)
    local = (s + 2 * w3) ** 3
    halo = local - s**3
    # iterations as a + b log n through the two sizes
    grow = (one["iterations"] - small["iterations"]) / math.log(rows / small["owned"])
    iterations = max(one["iterations"] + grow * math.log(TARGET_PARTICLES / rows), one["iterations"])
    exchange = NEIGHBOUR_RANKS_3D * LATENCY + 8 * halo / BANDWIDTH
    per_iteration = iteration_per_row * side + PRODUCTS_PER_ITERATION * exchange
    total = (assembly_per_row + matrix_per_row) * local + setup_per_row * side + iterations * per_iteration
    lines += [
        "",
        f"Projection: 1e8 particles in 3D on {TARGET_RANKS} ranks (degree 3), {side:,.0f} owned and {halo:,.0f} halo "
        f"particles per rank:",
        "",
        "| quantity | per rank |",
        "|---|---:|",
        f"| assembly (the rows' stages and PETSc's matrix, over owned + halo particles) | {(assembly_per_row + matrix_per_row) * local:.1f} s |",
        f"| KSP setup (the multigrid: BoomerAMG) | {setup_per_row * side:.1f} s |",
        f"| iterations ({small['iterations']} at {small['owned']:,} rows and {one['iterations']} at {rows:,}, "
        f"extrapolated in log n) | {iterations:.0f} |",
        f"| halo exchange per iteration ({PRODUCTS_PER_ITERATION} products, {NEIGHBOUR_RANKS_3D} neighbour ranks) | "
        f"{PRODUCTS_PER_ITERATION * exchange * 1e3:.2f} ms ({8 * halo / 1e6:.1f} MB a product) |",
        f"| solve | {iterations * per_iteration:.1f} s |",
        f"| total | {total:.1f} s |",
        f"| memory (peak per row at P = 1, times owned + halo) | {memory_per_row * local / 1e9:.2f} GB |",
        f"| rank 0's placement of every particle, where the particles are not a lattice (the advancing front, the jittered lattice) | "
        f"{TARGET_PARTICLES * 32 / 1e9:.1f} GB |",
        "",
        f"Assumptions: per-row costs as measured at P = 1 on this machine (one core per rank: the slopes between "
        f"{small['owned']:,} and {rows:,} rows); the iterations grow as log n; each iteration does "
        f"{PRODUCTS_PER_ITERATION} halo exchanges of 8 bytes per halo particle with {NEIGHBOUR_RANKS_3D} neighbours at "
        f"{LATENCY * 1e6:.0f} us latency and {BANDWIDTH / 1e9:.0f} GB/s; the coarse levels' communication and "
        "the multigrid setup's communication are left out; each rank places its own block of the box lattice (and of a "
        "geometry's lattice; on the advancing front, rank 0 places and partitions every particle: the memory above, "
        "the partition O(N log P)).",
    ]
    table = "\n".join(lines)
    print(table)
    if args.out:
        Path(args.out).write_text(HEADER + table + "\n")


if __name__ == "__main__":
    main()
