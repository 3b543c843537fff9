"""Particle generation: sphkit's advancing front against scikit-fem's mesh refinement, at about
the same number of points, side by side in one run.

    PYTHONPATH=python python bench/generation.py [--runs 3] [--out docs/generation_table.md]

sphkit: ``geometry.generate_particles`` on the unit disc, the L-shape and the unit ball (boundary
particles with normals, then the interior), and its quality (the smallest distance between two
particles and the fill distance, both over the spacing). scikit-fem: ``MeshTri.init_circle``
refined (a mesh of about as many vertices; its own refinement is uniform bisection, no quality
control beyond the initial mesh) and ``MeshTet.init_ball`` refined. Medians of ``--runs``
after a warm-up.
"""

from __future__ import annotations

import argparse
import statistics
import time

import skfem
from machine import cpu_model, report

from sphkit import geometry

CASES = [
    ("disc", geometry.Disc([0, 0], 1.0), 0.00228, lambda: skfem.MeshTri.init_circle(9)),
    ("L-shape", geometry.Polygon([[-1, -1], [1, -1], [1, 0], [0, 0], [0, 1], [-1, 1]]), 0.00182,
     lambda: skfem.MeshTri.init_lshaped().refined(9)),
    ("ball", geometry.Ball([0, 0, 0], 1.0), 0.0427, lambda: skfem.MeshTet.init_ball(5)),
]  # fmt: skip


def timed(f, runs):
    f()
    times, out = [], None
    for _ in range(runs):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--out")
    args = ap.parse_args()
    lines = [
        f"Machine: {cpu_model()}; medians of {args.runs} runs.",
        "",
        "| domain | sphkit particles | sphkit (s) | min separation / dx | fill distance / dx | scikit-fem vertices | scikit-fem (s) | ratio |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, dom, dx, mesh in CASES:
        t_sph, ps = timed(lambda d=dom, dx=dx: geometry.generate_particles(d, dx), args.runs)
        t_fem, m = timed(mesh, args.runs)
        q = geometry.quality(ps, dom, dx)
        lines.append(
            f"| {name} | {len(ps.points)} | {t_sph:.3g} | {q.min_separation:.3f} | {q.fill_distance:.3f} | "
            f"{m.p.shape[1]} | {t_fem:.3g} | {t_sph / t_fem:.2f} |"
        )
    report(lines, args.out)


if __name__ == "__main__":
    main()
