"""Single-thread CPU seconds of the neighbour search, optionally against another build.

    PYTHONPATH=python python bench/neighbours_cpu.py [--other DIR] [--rounds 3] [--side 64] [--fresh]

Times `_native.NeighbourSearch(x, 2.6).neighbours()` on a jittered 3D lattice of side**3 points
(radius 2.6 dx) with RAYON_NUM_THREADS=1, as process CPU time (a busy machine disturbs it less
than wall time): the median of 7 calls, in a fresh process per build, builds alternated for
`rounds` rounds. `--other` is a PYTHONPATH holding another sphkit (e.g. a copy of python/sphkit
with an older _native.abi3.so). Each call's result is dropped before the next, so a build that
reuses output buffers reuses them; `--fresh` frees them before each call, as
builds without the cache always ran. Used for the optimisation log in docs/neighbours.md.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys

CHILD = r"""
import sys, time
import numpy as np
from sphkit import _native
side = int(sys.argv[1])
g = np.stack(np.meshgrid(*[np.arange(side, dtype=float)] * 3, indexing="ij"), -1).reshape(-1, 3)
x = np.ascontiguousarray(g + np.random.default_rng(0).uniform(-0.1, 0.1, g.shape))
fresh = sys.argv[2] == "fresh" and hasattr(_native, "free_cached_memory")
if hasattr(_native, "Particles"):  # builds with checked particles
    x = _native.Particles(x)
_native.NeighbourSearch(x, 2.6).neighbours()  # warm-up: first touch of fresh memory
times = []
for _ in range(7):
    if fresh:
        _native.free_cached_memory()
    c0 = time.process_time()
    lists = _native.NeighbourSearch(x, 2.6).neighbours()
    times.append(time.process_time() - c0)
    del lists
print(sorted(times)[3])
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", help="PYTHONPATH of another sphkit build to compare against")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--side", type=int, default=64)
    ap.add_argument(
        "--fresh", action="store_true", help="free sphkit's cached output buffers before each call (fresh memory)"
    )
    args = ap.parse_args()
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python")
    builds = {"this": here} | ({"other": args.other} if args.other else {})
    env = dict(os.environ, RAYON_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    print("load average at the start: " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    seconds = {name: [] for name in builds}
    for _ in range(args.rounds):
        for name, path in builds.items():
            out = subprocess.run(
                [sys.executable, "-c", CHILD, str(args.side), "fresh" if args.fresh else "reuse"],
                env=env | {"PYTHONPATH": path},
                capture_output=True,
                text=True,
                check=True,
            )
            seconds[name].append(float(out.stdout))
    for name, s in seconds.items():
        print(
            f"{name}: median {statistics.median(s):.3f} CPU s over {args.rounds} rounds ({', '.join(f'{v:.3f}' for v in s)})"
        )


if __name__ == "__main__":
    main()
