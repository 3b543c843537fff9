"""Kernel evaluation on 1e7 distances: sphkit against numpy and PySPH, side by side in one run.

    PYTHONPATH=python python bench/kernels.py [--n 10000000] [--repeat 5]

Peers: a plain numpy implementation of the same formula, numpy's streaming floor (``r * 2.0``,
which reads the array and allocates its result as sphkit does) and PySPH's kernel (evaluated per
point through its Python-visible method, timed on a subset and scaled: it has no array API).
Prints a Markdown table of median seconds and ratios to sphkit.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
from machine import cpu_model

import sphkit


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def numpy_cubic(r, h):
    q = r / h
    return np.where(q < 1, 2 / 3 - q**2 + q**3 / 2, np.where(q < 2, (2 - q) ** 3 / 6, 0.0)) / h


def numpy_gaussian(r, h):
    q = r / h
    return np.where(q <= 3, np.exp(-q * q), 0.0) / (np.sqrt(np.pi) * h)


def numpy_wendland_c2_3d(r, h):
    t = r / (2 * h)
    return np.where(t < 1, (1 - t) ** 4 * (1 + 4 * t), 0.0) * 21 / (16 * np.pi * h**3)


def pysph_per_point(name, dim, r, h):
    """Seconds per point for PySPH's kernel, or None when PySPH is absent."""
    try:
        from pysph.base import kernels as pk
    except ImportError:
        return None
    cls = {"cubic_bspline": pk.CubicSpline, "gaussian": pk.Gaussian, "wendland_c2": pk.WendlandQuintic}[name]
    k = cls(dim=dim)
    xij = [0.0, 0.0, 0.0]
    sub = r[:100_000]
    t0 = time.perf_counter()
    for ri in sub:
        xij[0] = ri
        k.kernel(xij, ri, h)
    return (time.perf_counter() - t0) / sub.size


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    r = rng.uniform(0.0, 2.5, args.n)
    h = 1.0
    floor = median_time(lambda: r * 2.0, args.repeat)
    rows = []
    for name, dim, formula in (
        ("cubic_bspline", 1, numpy_cubic),
        ("gaussian", 1, numpy_gaussian),
        ("wendland_c2", 3, numpy_wendland_c2_3d),
    ):
        k = sphkit.kernel(name, dim)
        np.testing.assert_allclose(k.w(r[:1000], h), formula(r[:1000], h), rtol=1e-12, atol=1e-15)
        t_sph = median_time(lambda: k.w(r, h), args.repeat)
        t_np = median_time(lambda: formula(r, h), args.repeat)
        per_point = pysph_per_point(name, dim, r, h)
        rows.append((name, dim, "sphkit", t_sph, 1.0))
        rows.append((name, dim, "numpy formula", t_np, t_np / t_sph))
        rows.append((name, dim, "numpy r * 2.0 (floor)", floor, floor / t_sph))
        if per_point is not None:
            t_ps = per_point * args.n
            rows.append((name, dim, "PySPH kernel() per point (scaled from 1e5)", t_ps, t_ps / t_sph))
    cpu = cpu_model()
    print(
        f"n = {args.n:.0e} distances, median of {args.repeat}; {os.cpu_count()} cores, {cpu}, {platform.python_version()}"
    )
    print()
    print("| kernel | dim | implementation | seconds | time / sphkit |")
    print("|---|---|---|---|---|")
    for name, dim, impl, t, ratio in rows:
        print(f"| {name} | {dim} | {impl} | {t:.4f} | {ratio:.2f} |")


if __name__ == "__main__":
    main()
