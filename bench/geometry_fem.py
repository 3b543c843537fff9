"""sphkit on generated particles against scikit-fem (P1 and P2 triangles on its own meshes):
error against run time on a disc (smooth solution) and the L-shape (corner singularity).

    PYTHONPATH=python python bench/geometry_fem.py [--runs 3] [--out docs/geometry_fem_table.md]
                                                   [--plot docs/figures/geometry_fem.png]

Disc: lap u = -3 u on the unit disc, u = exp(x) cos(2y), Dirichlet. L-shape: lap u = 0 on
[-1, 1]^2 without its upper-right quadrant (scikit-fem's ``init_lshaped``), u = r^(2/3)
sin(2 theta / 3) from the positive y axis, Dirichlet. Both codes are timed from nothing to the
solution: sphkit's ``solve_bvp`` (particle generation, neighbours, operators, solve) and
scikit-fem's mesh (``init_circle`` / ``init_lshaped``, uniformly refined), basis, assembly,
condensation and ``solve`` (scipy's sparse direct solver). On the L-shape sphkit also runs with
its spacing graded toward the corner as r^(1 - (2/3)/q) (q = degree - 1), floored at dx^2; a
graded finite-element mesh would gain too, and scikit-fem has none built in. The error is the largest at the unknowns (sphkit's
particles, scikit-fem's degrees of freedom). Each configuration runs ``--runs`` times after a
warm-up, alternating codes; medians.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import skfem
from machine import cpu_model, report
from skfem.helpers import dot, grad

from sphkit import geometry
from sphkit.boundary import Condition
from sphkit.bvp import Method, Problem, solve_bvp


def disc_exact(p):
    return np.exp(p[:, 0]) * np.cos(2 * p[:, 1])


def lshape_exact(p):
    # theta' = theta - pi/2 in [0, 3 pi/2]; measured from the cut's bisector, no branch inside
    phi = np.arctan2(p[:, 0] - p[:, 1], -(p[:, 0] + p[:, 1]))
    return np.hypot(p[:, 0], p[:, 1]) ** (2 / 3) * np.sin(2 / 3 * (phi + 3 * np.pi / 4))


PROBLEMS = {
    "disc": dict(
        domain=geometry.Disc([0.0, 0.0], 1.0), exact=disc_exact, c=3.0, mesh=lambda k: skfem.MeshTri.init_circle(k)
    ),
    "lshape": dict(
        domain=geometry.Polygon([[-1, -1], [1, -1], [1, 0], [0, 0], [0, 1], [-1, 1]]),
        exact=lshape_exact,
        c=0.0,
        mesh=lambda k: skfem.MeshTri.init_lshaped().refined(k),
    ),
}

TITLES = {
    "disc": "unit disc: lap u = -3u, u = exp(x) cos(2y), Dirichlet",
    "lshape": "L-shape: lap u = 0, u = r^(2/3) sin(2 theta/3), Dirichlet",
}
#: (label, degree, h / dx)
SPHKIT = [("sphkit deg 3", 3, 2.0), ("sphkit deg 5", 5, 2.6), ("sphkit deg 7", 7, 3.5)]
SPACINGS = {"disc": (0.08, 0.04, 0.02, 0.01), "lshape": (0.08, 0.04, 0.02, 0.01)}
REFS = {"disc": (2, 3, 4, 5, 6, 7), "lshape": (2, 3, 4, 5, 6, 7, 8)}


def run_sphkit(name: str, degree: int, h: float, spacing) -> tuple[float, int, float]:
    cfg = PROBLEMS[name]
    dom, u = cfg["domain"], cfg["exact"]
    prob = Problem(
        dim=2,
        domain=dom,
        rhs=0.0 if cfg["c"] == 0 else (lambda p: -cfg["c"] * u(p)),
        c=cfg["c"],
        boundary={part: Condition("dirichlet", u) for part in dom.parts},
        exact=u,
    )
    # the rhs of lap u + c u = f with lap u = -3u on the disc: f = (c - 3) u = 0 there too
    if name == "disc":
        prob = Problem(dim=2, domain=dom, rhs=lambda p: -3 * u(p), boundary=prob.boundary, exact=u)
    t = time.perf_counter()
    res = solve_bvp(prob, Method(spacing=spacing, degree=degree, hdx=h))
    return time.perf_counter() - t, len(res.u), res.errors["max"]


def run_skfem(name: str, order: int, refs: int) -> tuple[float, int, float]:
    cfg = PROBLEMS[name]
    u = cfg["exact"]
    t = time.perf_counter()
    mesh = cfg["mesh"](refs)
    basis = skfem.Basis(mesh, skfem.ElementTriP1() if order == 1 else skfem.ElementTriP2())

    @skfem.BilinearForm
    def laplace(a, b, _):
        return dot(grad(a), grad(b))

    @skfem.LinearForm
    def load(v, w):
        x = np.stack([w.x[0].ravel(), w.x[1].ravel()], axis=1)
        return (3 * u(x) if name == "disc" else 0 * x[:, 0]).reshape(w.x[0].shape) * v

    A, b = laplace.assemble(basis), load.assemble(basis)
    locs = basis.doflocs.T
    x = np.zeros(basis.N)
    boundary = basis.get_dofs().all()
    x[boundary] = u(locs[boundary])
    sol = skfem.solve(*skfem.condense(A, b, x=x, D=boundary))
    elapsed = time.perf_counter() - t
    return elapsed, basis.N, float(np.max(np.abs(sol - u(locs))))


def median(f, runs):
    out = [f() for _ in range(runs + 1)][1:]
    return statistics.median(o[0] for o in out), out[0][1], out[0][2]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--out")
    ap.add_argument("--plot")
    args = ap.parse_args()
    rows = []
    for name in PROBLEMS:
        for order in (1, 2):
            for k in REFS[name]:
                if order == 2 and k == REFS[name][-1]:
                    continue  # P2 at the finest mesh: minutes, past every sphkit point
                t, n, e = median(lambda o=order, k=k: run_skfem(name, o, k), args.runs)
                rows.append((name, f"scikit-fem P{order}", n, e, t))
        for label, degree, h in SPHKIT:
            for dx in SPACINGS[name]:
                t, n, e = median(lambda d=degree, h=h, dx=dx: run_sphkit(name, d, h, dx), args.runs)
                rows.append((name, label, n, e, t))
        if name == "lshape":
            for label, degree, h in SPHKIT[:2]:
                # spacing ~ r^(1 - lambda/q) toward the corner (lambda = 2/3, q = degree - 1, the
                # operator's order): the grading that equidistributes the error of r^lambda
                power = 1 - (2 / 3) / (degree - 1)
                for dx in SPACINGS[name]:
                    grading = geometry.Refinement(dx, (0.0, 0.0), dx, 1.0, power)
                    t, n, e = median(lambda g=grading, d=degree, h=h: run_sphkit(name, d, h, g), args.runs)
                    rows.append((name, f"{label}, graded", n, e, t))
    lines = [
        f"Machine: {cpu_model()}; medians of {args.runs} runs; error: the largest at the unknowns.",
        "",
        "| problem | method | unknowns | max error | time (s) |",
        "|---|---|---:|---:|---:|",
    ]
    lines += [f"| {p} | {m} | {n} | {e:.2e} | {t:.3g} |" for p, m, n, e, t in rows]
    lines += ["", "Fastest time to reach each accuracy (s; - where not reached):", ""]
    targets = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
    lines += ["| problem | method | " + " | ".join(f"{t:.0e}" for t in targets) + " |"]
    lines += ["|---|---|" + "---:|" * len(targets)]
    for name in PROBLEMS:
        for method in dict.fromkeys(m for p, m, *_ in rows if p == name):
            pts = [(e, t) for p, m, _, e, t in rows if p == name and m == method]
            best = [min((t for e, t in pts if e <= target), default=None) for target in targets]
            lines.append(f"| {name} | {method} | " + " | ".join("-" if b is None else f"{b:.3g}" for b in best) + " |")
    report(lines, args.out)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        for ax, name in zip(axes, PROBLEMS, strict=True):
            for method in dict.fromkeys(m for p, m, *_ in rows if p == name):
                pts = sorted((t, e) for p, m, _, e, t in rows if p == name and m == method)
                style = "--" if method.startswith("scikit") else "-"
                ax.loglog(*zip(*pts, strict=True), style, marker="o", label=method)
            ax.set(title=TITLES[name], xlabel="time (s), from nothing to the solution (median)",
                   ylabel="largest absolute error at the unknowns")  # fmt: skip
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(
            "sphkit (generated particles, corrected Laplacian, h = 2 / 2.6 / 3.5 dx for degree 3 / 5 / 7) against\n"
            f"scikit-fem P1/P2 on its own uniformly refined meshes; {cpu_model()}, 2 cores",
            fontsize=9,
        )
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)


if __name__ == "__main__":
    main()
