"""Benchmark: sphkit.neighbours against scipy's cKDTree and PySPH's LinkedListNNPS.

Run from the repository root after `make dev`:

    PYTHONPATH=python python bench/neighbours.py [--quick] [--runs 3]

Every peer produces the full neighbour lists of a jittered lattice (spacing dx, jitter
+-0.1 dx, radius 2.6 dx in 3D; 1D and 2D use radii giving a comparable workload per particle)
and is timed in the same run; the table gives the median of `--runs` runs and the ratio
peer / sphkit, in wall-clock seconds and in CPU seconds summed over threads (the latter is
less sensitive to other load on a shared machine). "sphkit" is a search repeated as in a
time-stepping loop (the previous result alive while the next is computed, so the buffers of
the one before are reused: see sphkit.neighbours' notes on memory reuse); "sphkit, fresh
memory" frees those buffers first, as a single search sees it. cKDTree: build + sparse_distance_matrix(output_type="coo_matrix") (indices and
distances). PySPH: LinkedListNNPS construction + NeighborCache.find_all_neighbors (indices
only, no distances), skipped when pysph is not importable.
"""

from __future__ import annotations

import argparse
import gc
import os
import resource
import statistics
import time

import numpy as np
from machine import cpu_model
from scipy.spatial import cKDTree

import sphkit


def lattice(n_per_axis: int, dim: int, seed: int = 0) -> np.ndarray:
    """A jittered unit lattice of n_per_axis**dim points, shape (N, dim)."""
    axes = [np.arange(n_per_axis, dtype=float)] * dim
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
    return g + np.random.default_rng(seed).uniform(-0.1, 0.1, g.shape)


def run_sphkit(x, radius):
    nb = sphkit.neighbours(x, radius)
    return nb.nnz


def run_sphkit_fresh(x, radius):
    # Without the buffers kept from the previous result: fresh memory, zeroed by the kernel
    # on first touch (what a single search, or the first of a loop, costs).
    sphkit.free_cached_memory()
    nb = sphkit.neighbours(x, radius)
    return nb.nnz


def run_ckdtree(x, radius):
    tree = cKDTree(x)
    m = tree.sparse_distance_matrix(tree, radius, output_type="coo_matrix")
    return m.nnz  # the coo output keeps the zero (self) distances


def run_pysph(x, radius):
    from pysph.base.nnps import LinkedListNNPS
    from pysph.base.utils import get_particle_array

    dim = x.shape[1]
    cols = {k: x[:, a] for a, k in enumerate("xyz"[:dim])}
    pa = get_particle_array(name="fluid", h=np.full(len(x), 1.0), **cols)
    nnps = LinkedListNNPS(dim=dim, particles=[pa], radius_scale=radius, cache=True)
    nnps.set_context(0, 0)
    nnps.current_cache.find_all_neighbors()
    return None  # the cache's lists are not reachable from Python; the pair count is sphkit's


def pysph_available() -> bool:
    try:
        import pysph.base.nnps  # noqa: F401
    except Exception:
        return False
    return True


def cpu_seconds() -> float:
    """CPU time of this process, all threads (user + system)."""
    u = resource.getrusage(resource.RUSAGE_SELF)
    return u.ru_utime + u.ru_stime


def time_it(f, x, radius, runs):
    """Median wall seconds, median CPU seconds (all threads) and the last result.

    One untimed warm-up run first: on this VM the first touch of memory the guest has not used
    recently costs up to 10x more system time (np.ones of 1.2 GB: 1.3 s of sys time the first
    time, 0.14 s after), which would otherwise land on whichever peer runs first.
    """
    walls, cpus = [], []
    result = f(x, radius)
    for _ in range(runs):
        gc.collect()
        c, t = cpu_seconds(), time.perf_counter()
        result = f(x, radius)
        walls.append(time.perf_counter() - t)
        cpus.append(cpu_seconds() - c)
    return statistics.median(walls), statistics.median(cpus), result


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="only the 64^3 case")
    ap.add_argument("--no-ckdtree-1e6", action="store_true", help="skip cKDTree at 1e6 points (slow)")
    args = ap.parse_args()

    # (dim, points per axis, radius in dx)
    cases = [(3, 64, 2.6)]
    if not args.quick:
        cases += [(3, 100, 2.6), (1, 1_000_000, 38.5), (2, 1000, 4.95)]
    peers = [("sphkit", run_sphkit), ("sphkit, fresh memory", run_sphkit_fresh), ("cKDTree", run_ckdtree)]
    if pysph_available():
        peers.append(("PySPH LinkedListNNPS", run_pysph))

    print(f"machine: {os.cpu_count()} CPUs (nproc), {cpu_model()}; numpy {np.__version__}")
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    print(f"median of {args.runs} runs; ratio = peer seconds / sphkit seconds; CPU = all threads\n")
    print("| peer | N | dim | neighbours per particle | seconds | ratio | CPU seconds | CPU ratio |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for dim, n_axis, radius in cases:
        x = lattice(n_axis, dim)
        base = None
        for name, f in peers:
            if name == "cKDTree" and args.no_ckdtree_1e6 and len(x) >= 1_000_000:
                continue
            t, c, pairs = time_it(f, x, radius, args.runs)
            if name == "sphkit":
                base, base_cpu, sph_pairs = t, c, pairs
            per = (pairs if pairs is not None else sph_pairs) / len(x)
            print(
                f"| {name} | {len(x):,} | {dim} | {per:.1f} | {t:.3f} | {t / base:.1f} | {c:.3f} | {c / base_cpu:.1f} |",
                flush=True,
            )
            gc.collect()


if __name__ == "__main__":
    main()
