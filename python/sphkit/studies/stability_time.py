"""The time-stability battery: operator spectra, explicit step limits, stiff problems and
Crank-Nicolson's undamped modes (the second half of ``sphkit stability``).

Families, each a list of row dicts:

- :func:`spectra`: the rightmost eigenvalue and the spectral radius of the semi-discrete heat
  operator (Dirichlet walls eliminated) over degree, h/dx and jitter, in 1D (n = 100) and 2D
  (26^2), without and with residual damping (:mod:`sphkit.damping`). Exact rightmost: -pi^2
  (1D), -2 pi^2 (2D).
- :func:`explicit_limits`: the largest stable explicit step measured by bisection on long runs
  from rough initial data, against the spectral prediction, per kernel, form and integrator.
- :func:`stiff`: u_t = u'' - k u + f from u = 0, relaxing within 1/k to a boundary layer of
  width 1/sqrt(k), stiffness ratios (spectral radius x t_end) from 2e4 to 1e10: the implicit
  integrators' errors after 100 steps (the L-stable ones damp the transient, Crank-Nicolson
  carries it undamped) and the explicit limit that would be needed.
- :func:`nonsmooth`: the heat equation from a step (discontinuous initial data) with a large
  step: Crank-Nicolson leaves the highest modes undamped (its amplification tends to -1),
  backward Euler and BDF2 damp them.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..bvp import Condition, Method, Problem
from ..errors import StabilityError
from ..evolution import discretise, evolve
from ..integrators import EXPLICIT, IMPLICIT
from ..spectra import spectrum
from .failures import FAILURES, failed_row


def _heat(dim: int) -> Problem:
    """u_t = lap u on the unit box with u = 0 on the walls (its slowest mode decays at -dim pi^2)."""
    sides = ("left", "right", "bottom", "top")[: 2 * dim]
    return Problem(
        dim,
        [(0.0, 1.0)] * dim,
        rhs=0.0,
        boundary={s: Condition("dirichlet", 0.0) for s in sides},
        initial=0.0,
    )


def spectra(quick: bool = False) -> list[dict]:
    """The spectra family (module docs)."""
    cases = []
    hs = {3: (2.0, 3.0, 3.5, 5.0), 5: (2.51, 3.0, 3.5, 5.0), 7: (3.51, 5.0)}
    jitters = (0.0, 0.3) if quick else (0.0, 0.1, 0.3)
    for dim, n in ((1, 60 if quick else 100), (2, 16 if quick else 26)):
        for degree, h_list in hs.items():
            for h in h_list[:2] if quick else h_list:
                for jitter in jitters:
                    cases.append((dim, n, "wendland_c4", degree, h, jitter))
        if dim == 2:
            for kernel in ("cubic_bspline", "quintic_spline"):
                for h in (2.0, 3.0):
                    cases.append((dim, n, kernel, 3, h, 0.0))
    rows = []
    for dim, n, kernel, degree, h, jitter in cases:
        for damping in ("none", "residual"):
            method = Method(
                n=n,
                kernel=kernel,
                hdx=h,
                degree=degree,
                layout="jittered" if jitter else "lattice",
                jitter=jitter or 0.1,
                seed=1,
                damping=damping,
            )
            row = {
                "family": "spectra",
                "dim": dim,
                "n": n,
                "kernel": kernel,
                "degree": degree,
                "hdx": h,
                "jitter": jitter,
                "damping": damping,
                "exact_rightmost": -dim * math.pi**2,
            }
            try:
                semi, _ = discretise(_heat(dim), method)
                spec = spectrum(semi.S, constraints=semi.boundary)
            except FAILURES as exc:
                rows.append(failed_row(row, exc))
                continue
            rows.append(
                {
                    **row,
                    "status": "ok",
                    "rightmost": spec.rightmost.real,
                    "rightmost_imag": spec.rightmost.imag,
                    "radius": spec.radius,
                    "growing": len(spec.growing),
                    "nnz": semi.S.nnz,
                    "message": "",
                }
            )
    return rows


def _grows(problem: Problem, method: Method, name: str, dt: float, steps: int, size: float) -> bool:
    try:
        res = evolve(problem, method, steps * dt, dt=dt, integrator=name, check=False, estimate=False)
    except StabilityError:  # overflowed: it grew
        return True
    return bool(np.abs(res.u).max() > size)


def explicit_limits(quick: bool = False) -> list[dict]:
    """The explicit limits family (module docs): bisection to 1% on runs of STEPS steps."""
    steps = 1000 if quick else 3000
    n = 41
    rough = np.random.default_rng(7).standard_normal(n)
    rough[[0, -1]] = 0.0
    problem = _heat(1)
    problem.initial = lambda p: rough
    setups = [("wendland_c4", "corrected", 3), ("cubic_bspline", "corrected", 3), ("wendland_c4", "brookshaw", 3)]
    if not quick:
        setups += [("gaussian", "corrected", 3), ("wendland_c4", "corrected", 5), ("quintic_spline", "brookshaw", 3)]
    rows = []
    for kernel, form, degree in setups:
        method = Method(n=n, kernel=kernel, hdx=2.0 if degree == 3 else 3.0, form=form, degree=degree)
        semi, _ = discretise(problem, method)
        spec = spectrum(semi.S, constraints=semi.boundary)
        for name in EXPLICIT:
            predicted = spec.stable_dt(name)
            t0 = time.perf_counter()
            lo, hi = 0.5 * predicted, 2.0 * predicted
            size = float(np.abs(rough).max())
            if _grows(problem, method, name, lo, steps, size) or not _grows(problem, method, name, hi, steps, size):
                measured = math.nan  # the bracket does not hold: reported, not hidden
            else:
                while hi / lo > 1.01:
                    mid = math.sqrt(lo * hi)
                    lo, hi = (lo, mid) if _grows(problem, method, name, mid, steps, size) else (mid, hi)
                measured = math.sqrt(lo * hi)
            rows.append(
                {
                    "family": "explicit_limit",
                    "kernel": kernel,
                    "form": form if form != "corrected" else f"corrected{degree}",
                    "damping": "residual" if form == "corrected" else "none",
                    "integrator": name,
                    "predicted_dt": predicted,
                    "measured_dt": measured,
                    "ratio": measured / predicted,
                    "steps": steps,
                    "time": time.perf_counter() - t0,
                }
            )
    return rows


def _layer_problem(k: float) -> Problem:
    """u_t = u'' - k u + f from u = 0, whose solution relaxes within about 1/k to
    (1 + t / 2) (1 - cosh((x - 1/2) sqrt k) / cosh(sqrt k / 2)), a boundary layer of width
    1/sqrt(k) at each wall (the exact solution at t = 1 to within exp(-k), k >= 100): the
    initial transient is the stiff part."""
    root = math.sqrt(k)

    def layer(x):
        # cosh((x - 1/2) r) / cosh(r / 2) without overflow: exponentials of non-positive arguments
        a = np.abs(x - 0.5) * root - root / 2
        return 1 - (np.exp(a) + np.exp(-2 * np.abs(x - 0.5) * root + a)) / (1 + math.exp(-root))

    def exact(p, t):
        return (1 + t / 2) * layer(p[:, 0])

    def f(p, t):
        return 0.5 * layer(p[:, 0]) + (1 + t / 2) * k

    return Problem(
        1,
        [(0.0, 1.0)],
        rhs=f,
        c=-k,
        boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)},
        exact=exact,
        initial=0.0,
    )


def stiff(quick: bool = False) -> list[dict]:
    """The stiff family (module docs): t_end = 1, 100 steps, n resolving the layer with about
    8 spacings (at most 4000 particles: beyond, the layer warning says so)."""
    ks = (1e2, 1e4) if quick else (1e2, 1e4, 1e6, 1e8, 1e10)
    rows = []
    for k in ks:
        n = int(min(4000, max(101, 8 * math.sqrt(k) + 1)))
        problem = _layer_problem(k)
        for name in IMPLICIT:
            t0 = time.perf_counter()
            row = {"family": "stiff", "k": k, "n": n, "integrator": name}
            try:
                # check=True: the stiffness column is the spectrum's radius, which "auto" may skip
                res = evolve(problem, Method(n=n, hdx=2.0), 1.0, dt=0.01, integrator=name, check=True)
            except FAILURES as exc:
                rows.append(failed_row(row, exc))
                continue
            spec = res.spectrum
            rows.append(
                {
                    **row,
                    "status": "warning" if res.warnings else "ok",
                    "stiffness": spec.radius * 1.0,
                    "explicit_dt_rk4": spec.stable_dt("rk4"),
                    "error_max": res.errors["max"],
                    "bounded": bool(np.abs(res.u).max() < 10),
                    "time": time.perf_counter() - t0,
                    "message": " | ".join(res.warnings),
                }
            )
    return rows


def nonsmooth(quick: bool = False) -> list[dict]:
    """The nonsmooth family (module docs): u0 = 1 on (1/4, 3/4), else 0, on n = 101 particles;
    the exact solution from its Fourier series; dt = 0.01 is about 1000 explicit limits."""
    n = 101

    def exact(p, t):
        x = p[:, 0]
        m = np.arange(1, 2001)
        coef = 2 / (m * np.pi) * (np.cos(m * np.pi / 4) - np.cos(3 * m * np.pi / 4))
        return (coef * np.exp(-((m * np.pi) ** 2) * t)) @ np.sin(np.outer(m, x) * np.pi)

    problem = _heat(1)
    problem.initial = lambda p: ((p[:, 0] > 0.25) & (p[:, 0] < 0.75)).astype(float)
    problem.exact = exact
    rows = []
    for t_end in (0.01, 0.05) if quick else (0.01, 0.05, 0.2):
        for name in IMPLICIT:
            res = evolve(problem, Method(n=n, hdx=2.0), t_end, dt=0.01, integrator=name, check=False)
            alternating = np.abs(np.diff(res.u - res.exact))  # a sawtooth: neighbours differ by its amplitude
            rows.append(
                {
                    "family": "nonsmooth",
                    "integrator": name,
                    "t_end": t_end,
                    "steps": res.steps,
                    "error_max": res.errors["max"],
                    "sawtooth": float(alternating.max()),
                }
            )
    return rows


def time_battery(quick: bool = False) -> dict[str, list[dict]]:
    """Every family, by name."""
    return {
        "spectra": spectra(quick),
        "explicit_limit": explicit_limits(quick),
        "stiff": stiff(quick),
        "nonsmooth": nonsmooth(quick),
    }


def _table(rows: list[dict]) -> list[dict]:
    """`rows` with one set of keys (missing values empty), for Markdown and CSV."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    return [{k: r.get(k, "") for k in keys} for r in rows]


def plot_spectra(rows: list[dict], path: Path) -> Path:
    """The rightmost eigenvalue against h / dx (a numeric axis) per degree, without (dashed)
    and with (solid) residual damping, lattice (circles) and 30% jitter (triangles), 1D and 2D."""
    from ..figures._plot import figure, save

    rows = [r for r in rows if r["family"] == "spectra" and r["status"] == "ok" and r["kernel"] == "wendland_c4"]
    fig, axes = figure(1, 2, figsize=(11, 4.2))
    colours = {3: "tab:blue", 5: "tab:orange", 7: "tab:green"}
    for ax, dim in zip(axes, (1, 2), strict=True):
        for degree, colour in colours.items():
            for damping, style in (("none", "--"), ("residual", "-")):
                for jitter, marker in ((0.0, "o"), (0.3, "^")):
                    sel = sorted(
                        (r["hdx"], r["rightmost"])
                        for r in rows
                        if r["dim"] == dim
                        and r["degree"] == degree
                        and r["damping"] == damping
                        and r["jitter"] == jitter
                    )
                    if sel:
                        h, lam = zip(*sel, strict=True)
                        label = f"degree {degree}, {'damped' if damping == 'residual' else 'undamped'}" + (
                            ", 30% jitter" if jitter else ""
                        )
                        ax.plot(h, lam, style, marker=marker, color=colour, label=label, ms=4, lw=1)
        ax.axhline(-dim * math.pi**2, color="k", lw=0.8, label=f"exact: -{dim} pi^2")
        ax.axhline(0.0, color="0.5", lw=0.5)
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_ylim(bottom=-2 * dim * math.pi**2)
        n = rows[0]["n"] if dim == 1 else next((r["n"] for r in rows if r["dim"] == 2), 0)
        size = f"n = {n}" if dim == 1 else f"{n}^2 particles"
        ax.set(
            xlabel="h / dx",
            ylabel="rightmost real part of the eigenvalues",
            title=f"{dim}D: u_t = lap u, u = 0 on the walls, Wendland C4, {size}",
        )
        ax.title.set_fontsize(9)
    axes[1].legend(fontsize=6, ncol=2, loc="lower left")
    return save(fig, path)


def write_time_report(out: Path, quick: bool = False) -> tuple[str, list[Path]]:
    """Run :func:`time_battery`; write one CSV per family and the spectra figure into `out`;
    return the Markdown section and the paths."""
    from ..figures.tables import markdown, write_csv

    families = time_battery(quick)
    paths = [write_csv(_table(rows), out / f"time_{name}.csv") for name, rows in families.items()]
    paths.append(plot_spectra(families["spectra"], out / "time_spectra.png"))
    spec = [r for r in families["spectra"] if r["status"] == "ok"]
    text = "# Time-dependent problems\n\n## Spectra: rightmost eigenvalue without and with residual damping\n\n"
    for damping in ("none", "residual"):
        rs = [r for r in spec if r["damping"] == damping]
        growing = sum(r["growing"] > 0 for r in rs)
        worst = max(rs, key=lambda r: r["rightmost"])
        text += (
            f"- damping {damping}: {growing} of {len(rs)} operators have a growing mode; the largest rightmost "
            f"real part is {worst['rightmost']:.4g} ({worst['dim']}D, {worst['kernel']}, degree {worst['degree']}, "
            f"hdx = {worst['hdx']:g}, jitter {worst['jitter']:g})\n"
        )
    keys = ("dim", "kernel", "degree", "hdx", "jitter", "damping", "rightmost", "radius", "growing", "nnz")
    text += "\n" + markdown([{k: r[k] for k in keys} for r in spec]) + "\n"
    failed = [r for r in families["spectra"] if r["status"] != "ok"]
    if failed:
        text += "Not assembled:\n\n" + markdown(_table([{k: r[k] for k in (*keys[:6], "message")} for r in failed]))
    text += "\n## Explicit step limits: measured (bisection) against the spectral prediction\n\n"
    text += markdown(families["explicit_limit"]) + "\n"
    text += "## Stiff: u_t = u'' - k u + f, boundary layers of width 1/sqrt(k), t_end = 1, 100 steps\n\n"
    text += markdown(_table(families["stiff"])) + "\n"
    text += "## Non-smooth initial data (a step), dt = 0.01\n\n" + markdown(families["nonsmooth"])
    return text, paths
