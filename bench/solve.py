"""faer sparse LU (through sphkit) against scipy's SuperLU on two model operators.

    PYTHONPATH=python python bench/solve.py [--repeat 3] [--out docs/solve.md]

(a) a 1D width-11 band matrix, n = 1e6, non-symmetric and diagonally dominant (like a
    corrected particle Laplacian with 5 neighbours each side);
(b) the 2D 5-point Poisson matrix on a 512 x 512 grid (262,144 unknowns).

faer timings: ``sphkit.factorise`` (CSR to CSC conversion, COLAMD ordering, symbolic analysis,
numeric LU) and ``Factorisation.solve``. SuperLU: ``scipy.sparse.linalg.splu`` on a CSC matrix
(conversion not timed, COLAMD ordering, its defaults) and ``SuperLU.solve``. Median of the runs.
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
from machine import cpu_model

import sphkit
from sphkit import _native


def band_1d(n: int, half_width: int = 5, seed: int = 0) -> sp.csr_array:
    rng = np.random.default_rng(seed)
    offsets = list(range(-half_width, half_width + 1))
    diags = [rng.uniform(-1.0, 1.0, n - abs(k)) if k else np.zeros(n) for k in offsets]
    A = sp.diags_array(diags, offsets=offsets, format="csr")
    return sp.csr_array(A + sp.diags_array(np.full(n, 2.0 * half_width + 1.0)))


def poisson_2d(m: int) -> sp.csr_array:
    T = sp.diags_array([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], offsets=[-1, 0, 1])
    eye = sp.eye_array(m)
    return sp.csr_array(sp.kron(T, eye) + sp.kron(eye, T))


def median_time(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def bench(name, A, repeat, configs):
    b = np.random.default_rng(1).normal(size=A.shape[0])
    rows = []
    A_csc = sp.csc_array(A)
    t_fact, lu = median_time(lambda: spla.splu(A_csc), repeat)
    t_solve, x = median_time(lambda: lu.solve(b), repeat)
    res = np.linalg.norm(A @ x - b) / np.linalg.norm(b)
    rows.append((name, "SuperLU (splu, COLAMD)", t_fact, t_solve, res, lu.L.nnz + lu.U.nnz))
    for label, threads, kernel in configs:
        _native.set_faer_threads(threads)
        t_fact, f = median_time(lambda k=kernel: sphkit.factorise(A, method="sparse_lu", lu_kernel=k), repeat)
        t_solve, x = median_time(lambda f=f: f.solve(b), repeat)
        res = np.linalg.norm(A @ x - b) / np.linalg.norm(b)
        rows.append((name, label, t_fact, t_solve, res, None))
    _native.set_faer_threads(0)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--n1d", type=int, default=1_000_000)
    parser.add_argument("--m2d", type=int, default=512)
    parser.add_argument("--out", default=None, help="write the Markdown table here")
    args = parser.parse_args()
    nproc = os.cpu_count()
    configs = [
        (f"faer, auto kernel, {nproc} threads", 0, "auto"),
        ("faer, auto kernel, 1 thread", 1, "auto"),
        ("faer, simplicial, 1 thread", 1, "simplicial"),
        ("faer, supernodal, 1 thread", 1, "supernodal"),
        (f"faer, supernodal, {nproc} threads", 0, "supernodal"),
    ]
    rows = []
    rows += bench(f"1D band width 11, n = {args.n1d:,}", band_1d(args.n1d), args.repeat, configs)
    rows += bench(f"2D 5-point Poisson, {args.m2d}^2 = {args.m2d**2:,}", poisson_2d(args.m2d), args.repeat, configs)
    lines = [
        f"Command: `PYTHONPATH=python python bench/solve.py --repeat {args.repeat}`  ",
        f"Machine: {cpu_model()}, nproc = {nproc}; Python {platform.python_version()}, "
        f"scipy {scipy.__version__}, numpy {np.__version__}; median of {args.repeat} runs.",
        "",
        "| matrix | solver | factorise (s) | solve (s) | factorise / SuperLU | rel. residual |",
        "|---|---|---:|---:|---:|---:|",
    ]
    base = {}
    for name, label, tf, ts, res, _ in rows:
        if label.startswith("SuperLU"):
            base[name] = tf
        lines.append(f"| {name} | {label} | {tf:.3f} | {ts:.4f} | {tf / base[name]:.2f} | {res:.1e} |")
    table = "\n".join(lines)
    print(table)
    if args.out:
        with open(args.out, "w") as f:
            f.write(table + "\n")


if __name__ == "__main__":
    main()
