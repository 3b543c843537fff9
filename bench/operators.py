"""Assembly and solve of the corrected Laplacian: sphkit against a numpy + scipy implementation.

    PYTHONPATH=python python bench/operators.py [--n1 1000000] [--n2 512] [--repeat 3] [--superlu-max-2d 65536]

Cases: 1D, n particles on [0, 1], degree 3, Wendland C4, h = 2 dx (support 4 dx); 2D Poisson
on an n2 x n2 lattice of the unit square, degree 3, h = 2 dx (support 4 dx). Stages:
neighbours, assembly, factorisation, solve. The numpy peer is the same operator written the way
a numpy user would: cKDTree neighbours, padded neighbour arrays, batched moment systems solved
with numpy.linalg.solve, then scipy.sparse.linalg.splu (SuperLU). Medians of `repeat` runs.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl
from machine import cpu_model
from scipy.spatial import cKDTree

import sphkit
from sphkit.operators import Assembly


def lattice(dim, n):
    s = np.linspace(0.0, 1.0, n)
    return np.stack([g.ravel() for g in np.meshgrid(*[s] * dim, indexing="ij")], axis=1)


def numpy_corrected(points, vol, k, h, degree=3, chunk_bytes=64 << 20):
    """GMLS Laplacian weights, vectorised over chunks of particles with padded neighbour lists.

    Chunks keep every padded (rows, K, m) array near `chunk_bytes`, so memory stays bounded
    (unchunked, 512^2 particles in 2D needed about 15 GB); padded slots are dropped before
    the sparse matrix is built. Returns (L, neighbour seconds, assembly seconds)."""
    t_nb = t_as = 0.0
    t0 = time.perf_counter()
    tree = cKDTree(points)
    radius = k.support * h
    reach = radius * (1 + 1e-12)
    width = int(tree.query_ball_point(points, reach, return_length=True).max())
    t_nb += time.perf_counter() - t0
    t0 = time.perf_counter()
    n, dim = points.shape
    exps = [e for e in np.ndindex(*([degree + 1] * dim)) if sum(e) <= degree]
    H = radius
    b = np.array([2.0 / H**2 if (sum(e) == 2 and max(e) == 2) else 0.0 for e in exps])
    rows_per_chunk = max(1, chunk_bytes // (8 * width * len(exps)))
    rows, cols, vals = [], [], []
    t_as += time.perf_counter() - t0
    for lo in range(0, n, rows_per_chunk):
        hi = min(n, lo + rows_per_chunk)
        t0 = time.perf_counter()
        dist, idx = tree.query(points[lo:hi], k=width, distance_upper_bound=reach)
        t1 = time.perf_counter()
        t_nb += t1 - t0
        valid = np.isfinite(dist)
        idx = np.where(valid, idx, 0)
        y = (points[idx] - points[lo:hi, None, :]) / H  # (rows, K, d)
        w = np.where(valid, vol[idx] * k.w(np.where(valid, dist, 0.0), h), 0.0)  # (rows, K)
        P = np.stack([np.prod(y ** np.array(e), axis=2) for e in exps], axis=2)  # (rows, K, m)
        M = np.einsum("nk,nki,nkj->nij", w, P, P)
        c = np.linalg.solve(M, np.broadcast_to(b, (hi - lo, len(exps)))[..., None])[..., 0]
        weights = w * np.einsum("nkm,nm->nk", P, c)
        rows.append(np.nonzero(valid)[0] + lo)
        cols.append(idx[valid])
        vals.append(weights[valid])
        t_as += time.perf_counter() - t1
    t0 = time.perf_counter()
    rows, cols, vals = (np.concatenate(a) for a in (rows, cols, vals))
    L = sp.csr_array((vals, (rows, cols)), shape=(n, n))
    return L, t_nb, t_as + time.perf_counter() - t0


def dirichlet(L, points):
    """Replace wall rows by the identity (both implementations get the same treatment)."""
    on_wall = np.any((points <= 1e-12) | (points >= 1 - 1e-12), axis=1)
    keep = sp.diags_array((~on_wall).astype(float))
    return sp.csr_array(keep @ L + sp.diags_array(on_wall.astype(float))), on_wall


def run_case(dim, n_side, h_over_dx, repeat, superlu=True):
    points = lattice(dim, n_side)
    dx = 1.0 / (n_side - 1)
    vol = np.full(len(points), dx**dim)
    k = sphkit.kernel("wendland_c4", dim)
    h = h_over_dx * dx
    rhs = np.ones(len(points))
    out = {"sphkit": [], "numpy+scipy": []}
    for _ in range(repeat):
        t0 = time.perf_counter()
        asm = Assembly(points, vol, k, h)
        if hasattr(asm, "find_neighbours"):  # builds where the search is its own step
            asm.find_neighbours()
        t_nb = time.perf_counter() - t0
        t0 = time.perf_counter()
        L = asm.reproducing(second=(1, 1, 1), degree=3)
        t_as = time.perf_counter() - t0
        A, _ = dirichlet(L, points)
        tn_fa = tn_so = math.nan
        t0 = time.perf_counter()
        # As sphkit.bvp does: in 2D/3D the particles give a nested-dissection ordering
        # (its cost is in the factorise time); in 1D "auto" finds the band.
        order = sphkit.nested_dissection(points, k.support * h) if dim > 1 else "auto"
        f = sphkit.factorise(A, ordering=order)
        t_fa = time.perf_counter() - t0
        t0 = time.perf_counter()
        x = f.solve(rhs)
        t_so = time.perf_counter() - t0
        del f
        assert np.all(np.isfinite(x))
        out["sphkit"].append((t_nb, t_as, t_fa, t_so))
        Ln, tn_nb, tn_as = numpy_corrected(points, vol, k, h)
        if superlu:
            An, _ = dirichlet(Ln, points)
            t0 = time.perf_counter()
            lu = spl.splu(sp.csc_matrix(An))
            tn_fa = time.perf_counter() - t0
            t0 = time.perf_counter()
            xn = lu.solve(rhs)
            tn_so = time.perf_counter() - t0
            del lu
            assert np.all(np.isfinite(xn))
        out["numpy+scipy"].append((tn_nb, tn_as, tn_fa, tn_so))
        diff = abs(L - Ln).max()  # the same operator, entry by entry
        assert diff <= 1e-8 * abs(L).max(), f"the two assemblies disagree by {diff}"
        del Ln
    return (
        {name: [statistics.median(s) for s in zip(*runs, strict=False)] for name, runs in out.items()},
        len(points),
        A.nnz,
    )


def num(v, digits=3):
    return "-" if math.isnan(v) else f"{v:.{digits}f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n1", type=int, default=1_000_000)
    ap.add_argument("--n2", type=int, default=512)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--superlu-max-2d",
        type=int,
        default=65_536,
        help="skip SuperLU's 2D factorise and solve above this many particles (it needed over 5 minutes and "
        "14 GB at 512^2)",
    )
    args = ap.parse_args()
    cpu = cpu_model()
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print(f"{os.cpu_count()} cores, {cpu}; load average {load} at the start; medians of {args.repeat}\n")
    print(
        "| case | N | nnz | implementation | neighbours (s) | assembly (s) | factorise (s) | solve (s) | assembly ratio | factorise ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, dim, n_side, hdx in (
        ("1D corrected, degree 3", 1, args.n1, 2.0),
        (f"2D Poisson {args.n2}^2, degree 3", 2, args.n2, 2.0),
    ):
        superlu = dim == 1 or n_side**dim <= args.superlu_max_2d
        res, N, nnz = run_case(dim, n_side, hdx, args.repeat, superlu)
        s = res["sphkit"]
        for name, t in res.items():
            print(
                f"| {label} | {N} | {nnz} | {name} | {t[0]:.3f} | {t[1]:.3f} | {num(t[2])} | {num(t[3])} | {t[1] / s[1]:.1f} | {num(t[2] / s[2], 2)} |"
            )
        if not superlu:
            print(f"\n(SuperLU skipped for {N} particles: --superlu-max-2d {args.superlu_max_2d})\n")


if __name__ == "__main__":
    main()
