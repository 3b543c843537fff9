"""Table 1 of the paper: f'' = sin x by direct-W'' collocation, as printed, under stated readings.

The paper leaves six things unstated. The *primary reading* (first row of every table) is:

===================  ========================================================  =======================================================================
unstated             primary reading                                           alternatives measured
===================  ========================================================  =======================================================================
volumes m_j/rho_j    dx (uniform)                                              end volumes dx/2: they multiply u = 0 at the ends, so no effect (shown)
node placement       n nodes from 0 to pi inclusive                            n interior nodes j pi/(n+1), no end nodes
boundary conditions  end rows replaced by u = 0                                odd ghost images across each end (cell-centred nodes)
h for W_G, W_B       h = dx                                                    h = 1.3 dx, h = 2 dx
eps = c h^3          h = 1 (eps = c: 0.249 ... 0.008, about 20 dx at every n)  h = dx (eps = c dx^3, far below dx)
error                max over nodes of abs error                               root mean square over nodes
===================  ========================================================  =======================================================================

W_eps is used with the printed constant 4/pi (``normalisation="paper"``) unless a row says unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ... import boundary
from ... import kernel as make_kernel
from ...bvp import Method, solve_bvp
from ...linalg import solve as linear_solve
from ...operators import laplacian
from ..failures import FAILURES, failed_row
from .problems import paper_problem

# The paper's Table 1: n -> (eps coefficient, W_eps error, W_G error, W_B error)
PAPER_TABLE = {
    250: (0.249, 1.249e-08, 0.0100, 0.0100),
    500: (0.124, 8.869e-09, 0.0050, 0.0050),
    1000: (0.062, 6.285e-09, 0.0025, 0.0025),
    2000: (0.031, 4.452e-09, 0.0012, 0.0012),
    4000: (0.016, 3.163e-09, 6.192e-04, 6.192e-04),
    8000: (0.008, 2.284e-09, 3.096e-04, 3.096e-04),
}
KERNELS = (("W_eps", "w_eps"), ("W_G", "gaussian"), ("W_B", "cubic_bspline"))


@dataclass(frozen=True)
class Reading:
    label: str
    nodes: str = "ends"  # ends | interior
    boundary: str = "rows"  # rows | ghost
    end_volumes: str = "dx"  # dx | half
    h_gb: float = 1.0  # h for W_G and W_B, in units of dx
    eps_h: str = "one"  # one: eps = c; dx: eps = c dx^3
    norm: str = "max"  # max | rms
    w_eps_normalisation: str = "paper"


PRIMARY = Reading("primary reading")
ALTERNATIVES = (
    PRIMARY,
    replace(PRIMARY, label="end volumes dx/2", end_volumes="half"),
    replace(PRIMARY, label="interior nodes only", nodes="interior"),
    replace(PRIMARY, label="odd ghosts at the ends", boundary="ghost"),
    replace(PRIMARY, label="h = 1.3 dx for W_G, W_B", h_gb=1.3),
    replace(PRIMARY, label="h = 2 dx for W_G, W_B", h_gb=2.0),
    replace(PRIMARY, label="eps = c dx^3", eps_h="dx"),
    replace(PRIMARY, label="RMS error", norm="rms"),
    replace(PRIMARY, label="W_eps unit mass", w_eps_normalisation="unit"),
)


def _norm(err: np.ndarray, norm: str) -> float:
    return float(np.max(np.abs(err)) if norm == "max" else np.sqrt(np.mean(err**2)))


def smoothing_length(name: str, n: int, reading: Reading) -> float:
    """h (or eps) for kernel `name` at n nodes under `reading`, as a length."""
    dx = math.pi / (n - 1) if reading.nodes == "ends" else math.pi / (n + 1)
    if reading.boundary == "ghost":
        dx = math.pi / n
    if name == "w_eps":
        c = PAPER_TABLE[n][0] if n in PAPER_TABLE else 0.249 * 250 / n
        return c if reading.eps_h == "one" else c * dx**3
    return reading.h_gb * dx


def direct_collocation(name: str, n: int, reading: Reading, eps: float | None = None) -> dict:
    """Solve f'' = sin x with sum_j V_j f_j W''(x_i - x_j) = sin x_i under `reading`.

    Returns nodes, solution, error (in the reading's norm) and any solver failure message."""
    options = {"normalisation": reading.w_eps_normalisation} if name == "w_eps" else {}
    h = smoothing_length(name, n, reading) if eps is None else eps
    prob = paper_problem()
    if reading.boundary == "ghost":
        dx = math.pi / n
        method = Method(n=n, kernel=name, kernel_options=options, hdx=h / dx, form="direct", boundary="ghost")
        return _finish(lambda: _from_bvp(solve_bvp(prob, method)), reading)
    if reading.nodes == "interior":
        x = np.arange(1, n + 1) * math.pi / (n + 1)
        vol = np.full(n, x[1] - x[0])
    else:
        x = np.linspace(0.0, math.pi, n)
        vol = np.full(n, x[1] - x[0])
        if reading.end_volumes == "half":
            vol[[0, -1]] /= 2
    k = make_kernel(name, 1, **options)

    def run():
        A, b = laplacian(x, vol, k, h, form="direct"), np.sin(x)
        if reading.nodes == "ends":
            A, b = boundary.dirichlet_rows(A, b, rows=[0, -1], values=0.0)
        return x, linear_solve(A, b).u

    return _finish(run, reading)


def _from_bvp(result):
    return result.points[:, 0], result.u


def _finish(run, reading: Reading) -> dict:
    try:
        x, u = run()
    except FAILURES as exc:
        failed = failed_row({"x": None, "u": None}, exc, "error")
        return {**failed, "failure": failed["message"]}
    err = u + np.sin(x)
    return {"x": x, "u": u, "error": _norm(err, reading.norm), "failure": ""}


def table1_rows(ns, readings=ALTERNATIVES, progress=None) -> list[dict]:
    """One row per reading and n: our three errors beside the paper's (NaN where the paper has no
    n), and for each kernel the failure message of its solve (``W_eps_failure``; "" when it ran,
    NaN in its error)."""
    rows = []
    for reading in readings:
        for n in ns:
            row = {"reading": reading.label, "n": n}
            failures = {}
            for label, name in KERNELS:
                res = direct_collocation(name, n, reading)
                row[f"{label}_ours"] = res["error"]
                if res["failure"]:
                    row[f"{label}_ours"] = float("nan")
                failures[f"{label}_failure"] = res["failure"]
                paper = PAPER_TABLE.get(n)
                row[f"{label}_paper"] = paper[1 + [k for k, _ in KERNELS].index(label)] if paper else float("nan")
                if progress:
                    progress()
            row["eps"] = smoothing_length("w_eps", n, reading)
            rows.append({**row, **failures})
    return rows


def eps_sweep(n: int, eps_over_dx, reading: Reading = PRIMARY) -> list[dict]:
    """Error of the W_eps direct collocation over a sweep of eps (shown as a sweep, not tuned)."""
    dx = math.pi / (n - 1) if reading.boundary == "rows" else math.pi / n
    out = []
    for r in eps_over_dx:
        res = direct_collocation("w_eps", n, reading, eps=r * dx)
        out.append(
            {"reading": reading.label, "n": n, "eps_over_dx": float(r), "eps": float(r * dx), "error": res["error"]}
        )
    return out
