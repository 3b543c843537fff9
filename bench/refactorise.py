"""``Factorisation.refactorise`` against a fresh ``sphkit.factorise``, on the systems a time
loop refactorises: ``sphkit.bvp`` Poisson systems (corrected Laplacian, degree 4, h = 2 dx,
Wendland C4, Dirichlet rows) on a disc (advancing-front particles) and on a square lattice,
about 2k to 40k unknowns; and the column orderings for a user's own matrix (no points).

    RAYON_NUM_THREADS=1 PYTHONPATH=python python bench/refactorise.py [--runs 5] [--sizes small]
        [--part refactorise|orderings|both] [--out docs/refactorise_table.md]

(a) refactorise: each matrix is factorised once with the particles' nested dissection
    (``sphkit.nested_dissection(points, reach)``, as ``sphkit.bvp`` orders its solve), then
    ``A + 1e-3 I`` (same pattern, new values, as ``I - dt L`` with another ``dt``) is
    factorised fresh and refactorised, alternately, ``--runs`` times each, for lu_kernel
    auto, simplicial (up to 10,000 unknowns) and supernodal; the table has the medians and their ratio (refactorise /
    fresh, below 1 is a win). Both times include the Python-side conversion and checks.
(b) orderings: ``sphkit.factorise`` of the same matrices with COLAMD, AMD on the pattern of
    ``A + A^T`` and the nested dissection (its computation included), median time and the fill
    ``nnz(L + U)`` (faer's supernodal factors store dense blocks: the stored entries).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
import scipy.sparse as sp
from machine import cpu_model, report

import sphkit
from sphkit import geometry
from sphkit.bvp import Condition, Method, Problem
from sphkit.pipeline.compose import assemble_system

#: (domain, size parameter): disc particle spacings and square lattice points per side
SIZES = {
    "small": [("disc", 0.04), ("disc", 0.024), ("square", 68), ("disc", 0.012)],
    "full": [
        ("disc", 0.04),
        ("square", 45),
        ("disc", 0.024),
        ("square", 68),
        ("disc", 0.017),
        ("square", 100),
        ("disc", 0.012),
        ("square", 141),
        ("disc", 0.0085),
        ("square", 200),
    ],
}


#: the simplicial kernel takes seconds beyond this (14 s at 19k unknowns): not timed there
SIMPLICIAL_MAX_N = 10_000


def system(domain: str, size: float) -> tuple[sp.csr_array, np.ndarray, float]:
    """The matrix ``sphkit.bvp`` builds (plan, particles, neighbours, operators, boundary rows),
    canonical CSR, with the particles and the kernel's reach (the nested dissection's radius)."""
    if domain == "disc":
        region = geometry.Disc([0.0, 0.0], 1.0)
        problem = Problem(2, region, rhs=1.0, boundary={p: Condition("dirichlet", 0.0) for p in region.parts})
        method = Method(spacing=size, degree=4, hdx=2.0)
    else:
        sides = ("left", "right", "bottom", "top")
        problem = Problem(
            2, [[0.0, 1.0], [0.0, 1.0]], rhs=1.0, boundary={s: Condition("dirichlet", 0.0) for s in sides}
        )
        method = Method(n=int(size), degree=4, hdx=2.0)
    system = assemble_system(problem, method)
    p, placed = system.plan, system.placed
    A = sp.csr_array(system.A)
    A.sum_duplicates()
    A.sort_indices()
    return A, placed.particles.points, p.reach


def shifted(A: sp.csr_array, eps: float) -> sp.csr_array:
    """``A + eps I`` on the pattern of ``A`` (every row stores its diagonal here)."""
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    diag = np.flatnonzero(rows == A.indices)
    assert len(diag) == A.shape[0], "a row without its diagonal"
    B = A.copy()
    B.data[diag] += eps
    return B


def timed(fn) -> tuple[float, object]:
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def refactorise_rows(name, A, perm, runs):
    rows = []
    A2 = shifted(A, 1e-3)
    for kernel in ("auto", "simplicial", "supernodal"):
        if kernel == "simplicial" and A.shape[0] > SIMPLICIAL_MAX_N:
            continue
        f = sphkit.factorise(A, solver="sparse_lu", lu_kernel=kernel, ordering=perm)
        fresh, again = [], []
        for _ in range(runs):
            t, g = timed(lambda k=kernel: sphkit.factorise(A2, solver="sparse_lu", lu_kernel=k, ordering=perm))
            fresh.append(t)
            del g
            again.append(timed(lambda f=f: f.refactorise(A2))[0])
        b = np.ones(A.shape[0])
        res = np.linalg.norm(A2 @ f.solve(b) - b) / np.linalg.norm(b)
        tf, tr = statistics.median(fresh), statistics.median(again)
        rows.append(
            f"| {name} | {kernel} [{f.lu_kernel}] | {tf * 1e3:.1f} | {tr * 1e3:.1f} | {tr / tf:.2f} | {res:.1e} |"
        )
        del f
    return rows


def ordering_rows(name, A, points, reach, runs):
    rows = []
    variants = [
        ("colamd", "colamd"),
        ("amd", "amd"),
        ("nested dissection", lambda: sphkit.nested_dissection(points, reach)),
    ]
    base = None
    for label, ordering in variants:
        if ordering == "amd" and "amd" not in sphkit.linalg.ORDERINGS:
            continue
        times, f = [], None
        for _ in range(runs):
            f = None
            t, f = timed(lambda o=ordering: sphkit.factorise(A, solver="sparse_lu", ordering=o() if callable(o) else o))
            times.append(t)
        t = statistics.median(times)
        base = base or t
        fill = f.fill if hasattr(f, "fill") else float("nan")
        rows.append(f"| {name} | {label} [{f.lu_kernel}] | {t * 1e3:.1f} | {t / base:.2f} | {fill:,} |")
        del f
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=5, help="runs per timing (median)")
    parser.add_argument("--sizes", choices=sorted(SIZES), default="full")
    parser.add_argument("--part", choices=["refactorise", "orderings", "both"], default="both")
    parser.add_argument("--out", default=None, help="write the Markdown table here")
    args = parser.parse_args()
    load_start = os.getloadavg()
    refac, orders = [], []
    for domain, size in SIZES[args.sizes]:
        A, points, reach = system(domain, size)
        name = f"{domain} {A.shape[0]:,} (nnz {A.nnz:,})"
        if args.part in ("refactorise", "both"):
            refac += refactorise_rows(name, A, sphkit.nested_dissection(points, reach), args.runs)
        if args.part in ("orderings", "both"):
            orders += ordering_rows(name, A, points, reach, args.runs)
        print(name, flush=True)
    load_end = os.getloadavg()
    threads = os.environ.get("RAYON_NUM_THREADS", f"all ({os.cpu_count()})")
    lines = [
        f"Command: `RAYON_NUM_THREADS={os.environ.get('RAYON_NUM_THREADS', '')} PYTHONPATH=python python "
        f"bench/refactorise.py --runs {args.runs} --sizes {args.sizes} --part {args.part}`  ",
        f"Machine: {cpu_model()}, nproc = {os.cpu_count()}, threads {threads}; Python "
        f"{platform.python_version()}; median of {args.runs} runs; load average {load_start[0]:.1f} at the "
        f"start, {load_end[0]:.1f} at the end.",
        "",
    ]
    if refac:
        lines += [
            "| matrix | lu_kernel [ran] | fresh factorise (ms) | refactorise (ms) | refactorise / fresh | rel. residual |",
            "|---|---|---:|---:|---:|---:|",
            *refac,
            "",
        ]
    if orders:
        lines += [
            "| matrix | ordering [kernel] | factorise (ms) | / COLAMD | nnz(L+U) |",
            "|---|---|---:|---:|---:|",
            *orders,
        ]
    report(lines, args.out)


if __name__ == "__main__":
    main()
