"""Brookshaw's Laplacian on jittered 2D particles: sphkit against a vectorised cKDTree + numpy
assembly, side by side in one run.

    PYTHONPATH=python python bench/brookshaw.py [--side 512] [--runs 7] [--out FILE]

Particles: a side x side lattice of the unit square, each moved by up to 0.1 spacings (seeded),
volumes dx^2, the cubic B-spline at h = 1.3 dx (support 2.6 dx, about 21 neighbours). sphkit:
``sphkit.laplacian(..., form="brookshaw")`` (neighbour search and assembly in Rust, one call).
The peer is the same operator written the way a numpy user would: ``cKDTree.query_pairs`` for
the pairs within the support, the entries 2 V_j r W'(r) / (r^2 + eta^2) for both orders of each
pair, the diagonal minus the row sums, ``scipy.sparse.csr_array``. Both matrices are compared
entry by entry. Each implementation runs ``--runs`` times after an untimed warm-up (sphkit's
runs first, then the peer's, as in bench/neighbours.py: alternating them makes each run pay for
the other's freed memory and evicted caches); medians. Goal: sphkit at least 10x
the numpy assembly.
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
from machine import cpu_model, report
from scipy.spatial import cKDTree

import sphkit


def cubic_dw(r: np.ndarray, h: float) -> np.ndarray:
    """dW/dr of the 2D cubic B-spline (sigma = 15 / (7 pi)), as numpy would write it."""
    q = r / h
    sigma = 15.0 / (7.0 * np.pi) / h**2
    inner = -2.0 * q + 1.5 * q**2
    outer = -0.5 * (2.0 - q) ** 2
    return sigma / h * np.where(q < 1.0, inner, np.where(q < 2.0, outer, 0.0))


def numpy_brookshaw(points: np.ndarray, vol: float, h: float, eta: float = 0.1) -> tuple[sp.csr_array, float]:
    """The Brookshaw Laplacian by cKDTree pairs and numpy; returns it and the search seconds."""
    t0 = time.perf_counter()
    tree = cKDTree(points)
    pairs = tree.query_pairs(2.0 * h, output_type="ndarray")
    t_search = time.perf_counter() - t0
    i, j = pairs[:, 0], pairs[:, 1]
    r = np.linalg.norm(points[i] - points[j], axis=1)
    w = -2.0 * vol * r * cubic_dw(r, h) / (r**2 + (eta * h) ** 2)
    n = len(points)
    rows = np.concatenate([i, j])
    cols = np.concatenate([j, i])
    vals = np.concatenate([w, w])
    diag = -np.bincount(rows, weights=vals, minlength=n)
    A = sp.csr_array(
        (np.concatenate([vals, diag]), (np.concatenate([rows, np.arange(n)]), np.concatenate([cols, np.arange(n)]))),
        shape=(n, n),
    )
    A.sum_duplicates()
    return A, t_search


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=512)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--out", default=None, help="also write the table (Markdown) here")
    args = parser.parse_args()
    m = args.side
    dx = 1.0 / (m - 1)
    s = np.linspace(0.0, 1.0, m)
    points = np.stack([g.ravel() for g in np.meshgrid(s, s, indexing="ij")], axis=1)
    points += 0.1 * dx * np.random.default_rng(0).uniform(-0.5, 0.5, points.shape)
    vol, h = dx * dx, 1.3 * dx
    kernel = sphkit.kernel("cubic_bspline", 2)

    def ours():
        return sphkit.laplacian(points, vol, kernel, h, form="brookshaw")

    L, (P, _) = ours(), numpy_brookshaw(points, vol, h)
    diff = abs(L - P).max() / abs(P).max()
    del P
    t_ours, t_peer, t_search = [], [], []
    for _ in range(args.runs):
        t = time.perf_counter()
        ours()
        t_ours.append(time.perf_counter() - t)
    for _ in range(args.runs):
        t = time.perf_counter()
        _, ts = numpy_brookshaw(points, vol, h)
        t_peer.append(time.perf_counter() - t)
        t_search.append(ts)
    a, b = statistics.median(t_ours), statistics.median(t_peer)
    lines = [
        f"Machine: {cpu_model()}, {os.cpu_count()} cores; Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}; {m}^2 = {m * m} jittered particles, {L.nnz} entries; medians of {args.runs} "
        f"runs each; load average {os.getloadavg()[0]:.2f} at the end; largest difference "
        f"{diff:.1e} of the largest entry.",
        "",
        "| implementation | seconds | of which neighbour search | time / sphkit |",
        "|---|---:|---:|---:|",
        f'| sphkit `laplacian(form="brookshaw")` | {a:.4f} | (in the call) | 1.00 |',
        f"| cKDTree + numpy | {b:.4f} | {statistics.median(t_search):.4f} | {b / a:.1f} |",
    ]
    report(lines, args.out)


if __name__ == "__main__":
    main()
