"""Observed orders of convergence on generated (irregular) particles: manufactured smooth
solutions on a disc, an annulus, a square with a circular hole (Neumann on the hole) and a
ball, for the corrected Laplacian of degree 3 and 5; and the L-shape's singular solution on
uniform and graded spacings.

    PYTHONPATH=python python bench/geometry_orders.py [--out docs/geometry_orders_table.md]

The order between two spacings is log(e1 / e2) / log(dx1 / dx2) of the largest error at the
particles. h is 2.0 dx for degree 3 and 2.6 dx for degree 5 (Wendland C4), the defaults the
README uses; no parameter was chosen on these errors. The solves stop at a relative residual of
1e-12 (``Method(rtol=1e-12)``), so that an iterative solve's own error stays below the
discretisation's: at the default 1e-10 it is about 2e-8 on the 7,784 particles of the plate with
a hole, above its degree-5 error.
"""

from __future__ import annotations

import argparse

import numpy as np
from machine import cpu_model, report

from sphkit import geometry as g
from sphkit.boundary import Condition
from sphkit.bvp import Method, Problem, solve_bvp

#: the solves' relative residual: below what would show in the degree-5 errors
RTOL = 1e-12


def u2(p):
    return np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) + p[:, 0] ** 2


def f2(p):
    return -5 * np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) + 2


def grad2(p):
    return np.stack(
        [2 * np.cos(2 * p[:, 0]) * np.cos(p[:, 1]) + 2 * p[:, 0], -np.sin(2 * p[:, 0]) * np.sin(p[:, 1])], axis=1
    )


def u3(p):
    return np.sin(p[:, 0]) * np.cos(p[:, 1]) * np.exp(p[:, 2] / 2)


def f3(p):
    return -1.75 * u3(p)


def hole_flux(p):
    n = (np.array([0.5, 0.5]) - p) / np.linalg.norm(np.array([0.5, 0.5]) - p, axis=1)[:, None]
    return np.sum(grad2(p) * n, axis=1)


def lshape_u(p):
    theta = np.mod(np.arctan2(p[:, 1], p[:, 0]) - np.pi, 2 * np.pi)
    return np.hypot(p[:, 0], p[:, 1]) ** (2 / 3) * np.sin(2 * theta / 3)


L_SHAPE = g.Polygon([[-1, -1], [1, -1], [1, 1], [0, 1], [0, 0], [-1, 0]])
CASES = [
    ("disc", g.Disc([0, 0], 1), None, (0.08, 0.04, 0.02, 0.01)),
    ("annulus", g.Annulus([0, 0], 0.4, 1), None, (0.08, 0.04, 0.02, 0.01)),
    ("square with a hole (Neumann)", g.Box([0, 0], [1, 1]) - g.Disc([0.5, 0.5], 0.2).rename(outer="hole"),
     "hole", (0.08, 0.04, 0.02, 0.01)),
    ("ball", g.Ball([0, 0, 0], 1), None, (0.2, 0.14, 0.1, 0.07)),
]  # fmt: skip


def problem(dom, neumann, exact=None, rhs=None):
    u, f = (u2, f2) if dom.dim == 2 else (u3, f3)
    u, f = exact or u, f if rhs is None else rhs
    bd = {part: Condition("dirichlet", u) for part in dom.parts}
    if neumann:
        bd[neumann] = Condition("neumann", hole_flux)
    return Problem(dim=dom.dim, domain=dom, rhs=f, boundary=bd, exact=u)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out")
    args = ap.parse_args()
    lines = [
        f"Machine: {cpu_model()}.",
        "",
        "| domain | degree | spacings | particles | max errors | orders |",
        "|---|---:|---|---|---|---|",
    ]
    for name, dom, neumann, spacings in CASES:
        prob = problem(dom, neumann)
        for degree, h in ((3, 2.0), (5, 2.6)):
            res = [solve_bvp(prob, Method(spacing=dx, degree=degree, hdx=h, rtol=RTOL)) for dx in spacings]
            e = np.array([r.errors["max"] for r in res])
            orders = np.log(e[:-1] / e[1:]) / np.log(np.array(spacings[:-1]) / np.array(spacings[1:]))
            lines.append(
                f"| {name} | {degree} | {', '.join(f'{s:g}' for s in spacings)} | {', '.join(str(len(r.u)) for r in res)} "
                f"| {', '.join(f'{v:.2e}' for v in e)} | {', '.join(f'{o:.2f}' for o in orders)} |"
            )
    lines += ["", "L-shape, u = r^(2/3) sin(2 theta / 3), degree 3, h = 2 dx:", ""]
    lines += ["| spacing | dx | particles | max error | l2 error |", "|---|---:|---:|---:|---:|"]
    prob = problem(L_SHAPE, None, exact=lshape_u, rhs=0.0)
    for label, spacing in [
        ("uniform", lambda dx: dx),
        ("graded r^(2/3), floor dx^2", lambda dx: g.Refinement(dx, (0.0, 0.0), dx, 1.0, 2 / 3)),
    ]:
        for dx in (0.08, 0.04, 0.02, 0.01):
            r = solve_bvp(prob, Method(spacing=spacing(dx), hdx=2.0))
            lines.append(f"| {label} | {dx:g} | {len(r.u)} | {r.errors['max']:.2e} | {r.errors['l2']:.2e} |")
    report(lines, args.out)


if __name__ == "__main__":
    main()
