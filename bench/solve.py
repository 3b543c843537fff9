"""faer sparse LU (through sphkit) against scipy's SuperLU, per column ordering, side by side.

    PYTHONPATH=python python bench/solve.py [--repeat 3] [--out docs/solve_table.md]

(a) a 1D width-11 band matrix, n = 1e6, non-symmetric and diagonally dominant (like a
    corrected particle Laplacian with 5 neighbours each side): faer with COLAMD, natural and
    auto (which picks natural on a band);
(b) the 2D 5-point Poisson matrix on a 512 x 512 grid (262,144 unknowns): faer with COLAMD and
    with the nested dissection of the grid points (radius 1 spacing);
(c) the 2D corrected Laplacian exactly as ``sphkit.bvp`` assembles it (Poisson on the unit
    square, Dirichlet rows, cubic spline, h = 1.3 dx, degree 3, row equilibration) on 500 x 500
    particles: faer with COLAMD and with nested dissection (radius = the kernel's reach).

faer timings: ``sphkit.factorise`` (CSR to CSC conversion, ordering, symbolic analysis, numeric
LU; for nested dissection the ``sphkit.nested_dissection`` call is included) and
``Factorisation.solve``. SuperLU: ``scipy.sparse.linalg.splu`` on a CSC matrix (conversion not
timed, COLAMD, its defaults), and for (b) and (c) also ``splu`` of the column-permuted matrix
with ``permc_spec="NATURAL"``, i.e. SuperLU given the same nested dissection. Median of the runs.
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
from sphkit import _native


def band_1d(n: int, half_width: int = 5, seed: int = 0) -> sp.csr_array:
    rng = np.random.default_rng(seed)
    offsets = list(range(-half_width, half_width + 1))
    diags = [rng.uniform(-1.0, 1.0, n - abs(k)) if k else np.zeros(n) for k in offsets]
    A = sp.diags_array(diags, offsets=offsets, format="csr")
    return sp.csr_array(A + sp.diags_array(np.full(n, 2.0 * half_width + 1.0)))


def poisson_2d(m: int) -> tuple[sp.csr_array, np.ndarray]:
    """The 5-point matrix and its grid points (row k is point (k // m, k % m))."""
    T = sp.diags_array([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], offsets=[-1, 0, 1])
    eye = sp.eye_array(m)
    pts = np.stack(np.meshgrid(np.arange(m), np.arange(m), indexing="ij"), axis=-1).reshape(-1, 2)
    return sp.csr_array(sp.kron(T, eye) + sp.kron(eye, T)), pts.astype(float)


def corrected_2d(m: int) -> tuple[sp.csr_array, np.ndarray, float]:
    """The system ``solve_bvp`` builds for 2D Poisson with the corrected Laplacian (cubic spline,
    h = 1.3 dx, boundary rows), captured at its linear solve; plus the points and kernel reach."""
    import sphkit.bvp as bvp
    from sphkit.pipeline.compose import assemble_system
    from sphkit.studies.stability import _poisson_2d

    system = assemble_system(_poisson_2d(), bvp.Method(n=m, kernel="cubic_bspline", hdx=1.3))
    ps = system.placed.particles
    # the solve stage equilibrates the rows inside the solve: do the same here
    A = sp.csr_array(system.A)
    A = sp.csr_array(sp.diags_array(1.0 / abs(A).max(axis=1).toarray().ravel()) @ A)
    return A, ps.points, sphkit.kernel("cubic_bspline", 2).support * 1.3 * ps.spacing


def median_time(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        out = None  # free the previous factorisation before the next one
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def superlu_rows(name, A, b, repeat, perm=None):
    rows = []
    A_csc = sp.csc_array(A)
    variants = [("SuperLU (splu, COLAMD)", A_csc, "COLAMD")]
    if perm is not None:
        variants.append(("SuperLU, nested dissection (natural on A[:, perm])", sp.csc_array(A_csc[:, perm]), "NATURAL"))
    for label, M, spec in variants:
        t_fact, lu = median_time(lambda M=M, spec=spec: spla.splu(M, permc_spec=spec), repeat)
        t_solve, y = median_time(lambda lu=lu: lu.solve(b), repeat)
        x = y if spec == "COLAMD" else np.empty_like(y)
        if spec != "COLAMD":
            x[perm] = y  # A[:, perm] y = b  =>  x[perm] = y
        res = np.linalg.norm(A @ x - b) / np.linalg.norm(b)
        rows.append((name, label, t_fact, t_solve, res, lu.L.nnz + lu.U.nnz))
        del lu
    return rows


def faer_rows(name, A, b, repeat, configs):
    rows = []
    for label, threads, kernel, ordering in configs:
        _native.set_faer_threads(threads)

        def run(kernel=kernel, ordering=ordering):
            order = ordering() if callable(ordering) else ordering
            return sphkit.factorise(A, solver="sparse_lu", lu_kernel=kernel, ordering=order)

        t_fact, f = median_time(run, repeat)
        t_solve, x = median_time(lambda f=f: f.solve(b), repeat)
        res = np.linalg.norm(A @ x - b) / np.linalg.norm(b)
        rows.append((name, f"{label} [{f.lu_kernel}]", t_fact, t_solve, res, None))
        del f
    _native.set_faer_threads(0)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--n1d", type=int, default=1_000_000)
    parser.add_argument("--m2d", type=int, default=512)
    parser.add_argument("--m-corrected", type=int, default=500)
    parser.add_argument("--only", choices=["band", "poisson", "corrected"], default=None)
    parser.add_argument("--out", default=None, help="write the Markdown table here")
    args = parser.parse_args()
    nproc = os.cpu_count()
    load_start = os.getloadavg()
    rows = []
    rng = np.random.default_rng(1)
    if args.only in (None, "band"):
        A = band_1d(args.n1d)
        b = rng.normal(size=A.shape[0])
        name = f"1D band width 11, n = {args.n1d:,}"
        rows += superlu_rows(name, A, b, args.repeat)
        rows += faer_rows(
            name,
            A,
            b,
            args.repeat,
            [
                (f"faer, COLAMD, {nproc} threads", 0, "auto", "colamd"),
                (f"faer, natural, {nproc} threads", 0, "auto", "natural"),
                (f"faer, auto ordering, {nproc} threads", 0, "auto", "auto"),
                ("faer, natural, 1 thread", 1, "auto", "natural"),
            ],
        )
    if args.only in (None, "poisson"):
        A, pts = poisson_2d(args.m2d)
        b = rng.normal(size=A.shape[0])
        name = f"2D 5-point Poisson, {args.m2d}^2 = {args.m2d**2:,}"
        rows += superlu_rows(name, A, b, args.repeat, perm=sphkit.nested_dissection(pts, 1.0))
        nd = lambda: sphkit.nested_dissection(pts, 1.0)  # noqa: E731
        rows += faer_rows(
            name,
            A,
            b,
            args.repeat,
            [
                (f"faer, COLAMD, {nproc} threads", 0, "auto", "colamd"),
                (f"faer, nested dissection, {nproc} threads", 0, "auto", nd),
                ("faer, nested dissection, 1 thread", 1, "auto", nd),
            ],
        )
    if args.only in (None, "corrected"):
        m = args.m_corrected
        A, pts, reach = corrected_2d(m)
        b = rng.normal(size=A.shape[0])
        name = f"2D corrected Laplacian (bvp), {m}^2 = {m * m:,}"
        rows += superlu_rows(name, A, b, args.repeat, perm=sphkit.nested_dissection(pts, reach))
        nd = lambda: sphkit.nested_dissection(pts, reach)  # noqa: E731
        rows += faer_rows(
            name,
            A,
            b,
            args.repeat,
            [
                (f"faer, COLAMD, {nproc} threads", 0, "auto", "colamd"),
                (f"faer, nested dissection, {nproc} threads", 0, "auto", nd),
            ],
        )
    load_end = os.getloadavg()
    lines = [
        f"Command: `PYTHONPATH=python python bench/solve.py --repeat {args.repeat}`  ",
        f"Machine: {cpu_model()}, nproc = {nproc}; Python {platform.python_version()}, "
        f"scipy {scipy.__version__}, numpy {np.__version__}; median of {args.repeat} runs; "
        f"load average {load_start[0]:.1f} at the start, {load_end[0]:.1f} at the end.",
        "",
        "| matrix | solver [faer kernel] | factorise (s) | solve (s) | factorise / SuperLU | rel. residual | nnz(L+U) |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    base = {}
    for name, label, tf, ts, res, fill in rows:
        if label.startswith("SuperLU (splu"):
            base[name] = tf
        nnz = f"{fill:,}" if fill is not None else ""
        lines.append(f"| {name} | {label} | {tf:.3f} | {ts:.4f} | {tf / base[name]:.2f} | {res:.1e} | {nnz} |")
    report(lines, args.out)


if __name__ == "__main__":
    main()
