"""CPU seconds of the corrected-operator core on one thread, optionally against another build.

    PYTHONPATH=python python bench/operators_core.py [--other DIR] [--runs 3] [--repeat 5]

Times the native corrected assembly alone (`_native.Assembly.reproducing`, or the function of
an older build: the Rust core and its binding, no neighbour search) with RAYON_NUM_THREADS=1, as process CPU time, which a busy machine disturbs less than
wall time. Each case runs in a fresh process per build, builds interleaved; `--other` is a
PYTHONPATH holding another sphkit (e.g. a copy of python/sphkit with an older _native.abi3.so).
Prints the median over `runs` processes of the median over `repeat` calls.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CASES = (  # label, particles per axis, degree, dim, h / dx, periodic
    ("1D n = 1e6, degree 3", 1_000_000, 3, 1, 2.0, False),
    ("2D 256^2, degree 3", 256, 3, 2, 2.0, False),
    ("3D 40^3, degree 3", 40, 3, 3, 2.0, False),
    ("1D n = 2e5, degree 7 (Chebyshev)", 200_000, 7, 1, 5.0, False),
    # periodic: a box's corner rows see too few neighbours for these degrees at these h
    ("2D 100^2 periodic, degree 7, h 3.5 dx", 100, 7, 2, 3.5, True),
    ("3D 20^3 periodic, degree 5, h 2.5 dx", 20, 5, 3, 2.5, True),
)

CHILD = r"""
import json, sys, time
import numpy as np
import sphkit
from sphkit.operators import Assembly
n, degree, dim, hdx, repeat = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
periodic = sys.argv[6] == "True"
s = np.arange(n) / n if periodic else np.linspace(0, 1, n)
pts = np.stack([g.ravel() for g in np.meshgrid(*[s] * dim, indexing="ij")], axis=1)
dx = s[1] - s[0]
extra = {"periodic": 1.0} if periodic else {}
asm = Assembly(pts, np.full(len(pts), dx**dim), sphkit.kernel("wendland_c4", dim), hdx * dx, **extra)
if hasattr(sphkit._native, "Assembly"):  # the forms are methods of a native assembly context
    asm.find_neighbours()
    native = sphkit._native.Assembly(asm.targets, asm.sources, asm.kernel._native, asm.h, pattern=asm.pattern)
    def assemble():
        return native.reproducing(degree, ([1.0] * 3, [0.0] * 3, 0.0))
elif hasattr(sphkit._native, "Particles"):  # builds with checked particles and a pattern
    asm.find_neighbours()
    def assemble():
        return sphkit._native.assemble_reproducing(
            asm.targets, asm.sources, asm.kernel._native, asm.h, degree, pattern=asm.pattern, second=[1.0] * 3
        )
else:
    args = asm._args()
    def assemble():
        return sphkit._native.assemble_reproducing(*args, [1.0] * 3, [0.0] * 3, 0.0, degree)
times = []
for _ in range(repeat):
    c0 = time.process_time()
    data = assemble()
    times.append(time.process_time() - c0)
    del data
print(json.dumps([sorted(times)[len(times) // 2], len(pts)]))
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--other", help="PYTHONPATH of another sphkit build to compare against")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python")
    builds = {"this": here} | ({"other": args.other} if args.other else {})
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    print("load average at the start: " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    head = (
        "| case | "
        + " | ".join(f"{b} CPU s | {b} us/row" for b in builds)
        + (" | other / this |" if args.other else "")
    )
    print(head)
    print("|---" * (1 + 2 * len(builds) + bool(args.other)) + "|")
    for label, n, degree, dim, hdx, periodic in CASES:
        res = {b: [] for b in builds}
        rows = 0
        for _ in range(args.runs):
            for b, path in builds.items():
                out = subprocess.run(
                    [sys.executable, "-c", CHILD, *map(str, (n, degree, dim, hdx, args.repeat, periodic))],
                    env=dict(env, PYTHONPATH=path),
                    capture_output=True,
                    text=True,
                    check=True,
                )
                t, rows = json.loads(out.stdout)
                res[b].append(t)
        med = {b: statistics.median(v) for b, v in res.items()}
        cells = " | ".join(f"{med[b]:.4f} | {med[b] / rows * 1e6:.3f}" for b in builds)
        ratio = f" | {med['other'] / med['this']:.2f} |" if args.other else ""
        print(f"| {label} | {cells}{ratio}")
    print("load average at the end: " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))


if __name__ == "__main__":
    main()
