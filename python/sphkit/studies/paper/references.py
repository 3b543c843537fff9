"""Reference methods on the same problems: 3-point finite differences and Chebyshev collocation."""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from ...bvp import Problem


def _bc(problem: Problem, side: str):
    return problem.boundary[side]


def finite_differences(problem: Problem, n: int) -> dict:
    """Second-order finite differences on n nodes including the ends (Neumann: ghost-point closure)."""
    t0 = time.perf_counter()
    lo, hi = problem.domain[0]
    x = np.linspace(lo, hi, n)
    dx = x[1] - x[0]
    main = np.full(n, -2.0 / dx**2)
    off = np.full(n - 1, 1.0 / dx**2)
    A = sp.diags_array([off, main, off], offsets=[-1, 0, 1], format="lil")
    b = problem.rhs(x[:, None]) * np.ones(n)
    A = A * problem.a
    for i, side, nb in ((0, "left", 1), (n - 1, "right", n - 2)):
        cond = _bc(problem, side)
        g = cond.at(x[[i], None])[0]
        if cond.kind == "dirichlet":
            A[i, :] = 0
            A[i, i] = 1.0
            b[i] = g
        else:  # u_ghost = u_nb + 2 dx g folded into the end row
            A[i, nb] = 2.0 * problem.a / dx**2
            b[i] -= 2.0 * problem.a * g / dx
    u = spl.spsolve(sp.csc_array(A), b)
    t = time.perf_counter() - t0
    e = u - problem.exact(x[:, None])
    return {"x": x, "u": u, "time": t, "error_max": float(np.abs(e).max()), "error_l2": float(np.sqrt(np.mean(e**2)))}


def chebyshev(problem: Problem, N: int) -> dict:
    """Chebyshev collocation on N + 1 Gauss-Lobatto points (Trefethen, Spectral Methods in MATLAB, cheb.m)."""
    t0 = time.perf_counter()
    lo, hi = problem.domain[0]
    k = np.arange(N + 1)
    s = np.cos(np.pi * k / N)
    c = np.where((k == 0) | (k == N), 2.0, 1.0) * (-1.0) ** k
    S = np.tile(s, (N + 1, 1)).T
    D = np.outer(c, 1 / c) / (S - S.T + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    scale = 2.0 / (hi - lo)
    x = lo + (s + 1) / scale
    D1 = D * scale
    A = problem.a * D1 @ D1
    b = problem.rhs(x[:, None]) * np.ones(N + 1)
    for i, side in ((N, "left"), (0, "right")):  # s = -1 is x = lo
        cond = _bc(problem, side)
        g = cond.at(x[[i], None])[0]
        A[i] = np.eye(N + 1)[i] if cond.kind == "dirichlet" else D1[i] * (1 if side == "right" else -1)
        b[i] = g
    u = np.linalg.solve(A, b)
    t = time.perf_counter() - t0
    e = u - problem.exact(x[:, None])
    return {"x": x, "u": u, "time": t, "error_max": float(np.abs(e).max()), "error_l2": float(np.sqrt(np.mean(e**2)))}
