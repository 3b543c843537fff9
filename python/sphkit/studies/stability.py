"""A battery of stiff and extreme boundary value problems, and a stability map.

:func:`run_battery` solves every case and records, per case: its family and parameters, a
status (``ok``, ``warning`` or ``error``), the max error against the exact solution, the
backward error, the condition estimate (direct solves; NaN for an iterative one, which does not
estimate it), the solve method and its iterations, the time and a message (the warnings, or the error,
which say what to change). sphkit's own errors (``ValueError`` subclasses such as
:class:`sphkit.InsufficientNeighboursError`, :class:`sphkit.SphkitError` subclasses such as
:class:`sphkit.SingularSystemError`) and ``MemoryError`` are recorded per case; anything else
propagates (it is a bug). A finite answer is never reported with a NaN error.

Families: ``stiff_reaction`` (eps u'' - u = -1), ``convection`` (eps u'' + u' = 0),
``reaction_k`` (u'' - k^2 u = 0), ``resonance`` (u'' + k^2 u = (k^2 - 1) sin x near k = 1, 2),
``map`` (u'' = sin x over h/dx x n, per kernel and Laplacian form), ``scale_1d``, ``scale_2d`` and
``scale_3d`` (1e6 particles in 1D, 1000^2 in 2D, 100^3 in 3D), ``irregular`` (jittered and clustered), ``domain_length`` (1e-8 and 1e8),
``duplicates`` and ``singular``. The report adds the time-dependent families of
:mod:`sphkit.studies.stability_time` (spectra with and without damping, explicit limits, stiff
problems, non-smooth data).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..bvp import Condition, Method, Problem, solve_bvp
from ..particles import make_particles
from .failures import FAILURES, failed_row
from .stability_time import write_time_report

#: the size cap of the full battery's 2D and 3D scale families (particles). Above a few hundred
#: unknowns ``auto`` solves with GMRES and smoothed-aggregation multigrid: 1000^2 in 2D and
#: 100^3 in 3D take seconds and a few GB (docs/benchmarks.md, "Iterative solves"), where the sparse LU took
#: 72-95 s and 14 GB at 1000^2 and could not reach 100^3
MAX_SCALE_PARTICLES = 1_000_000
#: hdx of the scale families: the narrowest stable kernel (docs/stability.md), the fewest entries
#: per row (21 neighbours in 2D, about 80 in 3D)
SCALE_H = 1.3

COLUMNS = (
    "case",
    "family",
    "dim",
    "kernel",
    "form",
    "boundary",
    "layout",
    "n",
    "hdx",
    "param",
    "status",
    "error_max",
    "error_rel",
    "backward_error",
    "condition",
    "solver",
    "iterations",
    "time",
    "message",
)


def _dirichlet(dim, value=0.0, **override):
    sides = [s for axis in (("left", "right"), ("bottom", "top"), ("back", "front"))[:dim] for s in axis]
    out = {s: Condition("dirichlet", value) for s in sides}
    out.update(override)
    return out


def _sine_1d(L=math.pi):
    """u'' = (pi/L)^2 ... scaled so u = -sin(pi x / L) (L^2/pi^2) on (0, L)."""
    k = math.pi / L
    return Problem(
        1,
        [[0.0, L]],
        lambda p: np.sin(k * p[:, 0]),
        _dirichlet(1),
        exact=lambda p: -np.sin(k * p[:, 0]) / k**2,
        name=f"sine L={L:g}",
    )


def _stiff_reaction(eps):
    s = math.sqrt(eps)
    denom = 1.0 + math.exp(-1.0 / s)

    def exact(p):
        x = p[:, 0]
        return 1.0 - (np.exp(-x / s) + np.exp((x - 1.0) / s)) / denom

    return Problem(1, [[0.0, 1.0]], -1.0, _dirichlet(1), a=eps, c=-1.0, exact=exact, name=f"eps u''-u, eps={eps:g}")


def _convection(eps):
    denom = -math.expm1(-1.0 / eps)

    def exact(p):
        return -np.expm1(-p[:, 0] / eps) / denom

    bd = {"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 1.0)}
    return Problem(1, [[0.0, 1.0]], 0.0, bd, a=eps, b=1.0, exact=exact, name=f"eps u''+u', eps={eps:g}")


def _reaction_k(k):
    bd = {"left": Condition("dirichlet", 1.0), "right": Condition("dirichlet", math.exp(-k))}
    return Problem(1, [[0.0, 1.0]], 0.0, bd, c=-(k**2), exact=lambda p: np.exp(-k * p[:, 0]), name=f"u''-k^2u, k={k:g}")


def _resonance(k):
    return Problem(
        1,
        [[0.0, math.pi]],
        lambda p: (k**2 - 1.0) * np.sin(p[:, 0]),
        _dirichlet(1),
        c=k**2,
        exact=lambda p: np.sin(p[:, 0]),
        name=f"u''+k^2u, k={k:g}",
    )


def _poisson_2d():
    return Problem(
        2,
        [[0.0, 1.0], [0.0, 1.0]],
        lambda p: -2 * np.pi**2 * np.sin(np.pi * p[:, 0]) * np.sin(np.pi * p[:, 1]),
        _dirichlet(2),
        exact=lambda p: np.sin(np.pi * p[:, 0]) * np.sin(np.pi * p[:, 1]),
        name="poisson 2D",
    )


def _poisson_3d():
    return Problem(
        3,
        [[0.0, 1.0]] * 3,
        lambda p: -3 * np.pi**2 * np.prod(np.sin(np.pi * p), axis=1),
        _dirichlet(3),
        exact=lambda p: np.prod(np.sin(np.pi * p), axis=1),
        name="poisson 3D",
    )


def _cases(quick: bool):
    """(family, param, problem factory, method kwargs, particles factory or None) per case."""
    out = []
    eps_list = [1e-2, 1e-4, 1e-6, 1e-8]
    for eps in eps_list:
        for n, layout in (
            [(200, "lattice"), (200, "clustered")]
            if quick
            else [(200, "lattice"), (2000, "lattice"), (2000, "clustered"), (20000, "lattice")]
        ):
            out.append(
                (
                    "stiff_reaction",
                    f"eps={eps:g}",
                    lambda e=eps: _stiff_reaction(e),
                    dict(n=n, layout=layout, hdx=2.0),
                    None,
                )
            )
    for eps in [1e-2, 1e-4, 1e-8] if quick else [1e-1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8]:
        for n in [200] if quick else [200, 2000, 20000]:
            out.append(("convection", f"eps={eps:g}", lambda e=eps: _convection(e), dict(n=n, hdx=2.0), None))
    for k in [1.0, 1e2, 1e4] if quick else [1.0, 1e1, 1e2, 1e3, 1e4]:
        for n in [200] if quick else [200, 2000, 20000]:
            out.append(("reaction_k", f"k={k:g}", lambda kk=k: _reaction_k(kk), dict(n=n, hdx=2.0), None))
    for k in [1.1, 1.001, 2.0 + 1e-6] if quick else [1.1, 1.01, 1.001, 1.0 + 1e-6, 1.0, 2.0 + 1e-3, 2.0 + 1e-6, 2.0]:
        out.append(("resonance", f"k={k:.7g}", lambda kk=k: _resonance(kk), dict(n=200, hdx=2.0), None))
    # the stability map: h/dx x n per kernel and form
    hs = [0.5, 1.0, 1.3, 4.0, 50.0] if quick else [0.5, 0.8, 1.0, 1.3, 2.0, 4.0, 8.0, 16.0, 50.0]
    ns = [10, 100] if quick else [10, 30, 100, 300, 1000]
    kernels = ["cubic_bspline", "wendland_c4"] if quick else ["cubic_bspline", "wendland_c4", "gaussian"]
    for kern in kernels:
        for form in ("direct", "brookshaw", "corrected"):
            for h in hs:
                for n in ns:
                    out.append(("map", "", _sine_1d, dict(n=n, hdx=h, kernel=kern, form=form), None))
    for n in [10, 1000, 10_000] if quick else [10, 100, 1000, 10_000, 100_000, 1_000_000]:
        out.append(("scale_1d", "", _sine_1d, dict(n=n, hdx=2.0), None))
    n2 = [10, 30] if quick else [n for n in (10, 30, 100, 300, 1000) if n * n <= MAX_SCALE_PARTICLES]
    for n in n2:
        out.append(("scale_2d", f"{n * n} particles", _poisson_2d, dict(n=n, hdx=SCALE_H), None))
    n3 = [6, 10] if quick else [n for n in (10, 20, 50, 100) if n**3 <= MAX_SCALE_PARTICLES]
    for n in n3:
        out.append(("scale_3d", f"{n**3} particles", _poisson_3d, dict(n=n, hdx=SCALE_H), None))
    for layout, jitter in [("jittered", 0.3), ("clustered", 0.0)] + (
        [] if quick else [("jittered", 0.1), ("jittered", 0.6)]
    ):
        for form in ("brookshaw", "corrected"):
            out.append(
                (
                    "irregular",
                    f"jitter={jitter:g}",
                    _sine_1d,
                    dict(n=100, hdx=2.0, layout=layout, jitter=jitter, form=form),
                    None,
                )
            )
            out.append(
                (
                    "irregular",
                    f"jitter={jitter:g}",
                    _poisson_2d,
                    dict(n=30 if quick else 60, hdx=2.0, layout=layout, jitter=jitter, form=form),
                    None,
                )
            )
    for L in [1e-8, 1.0, 1e8]:
        for form in ("brookshaw", "corrected"):
            out.append(("domain_length", f"L={L:g}", lambda LL=L: _sine_1d(LL), dict(n=100, hdx=2.0, form=form), None))

    def duplicated():
        ps = make_particles([[0.0, math.pi]], 50)
        ps.points = np.vstack([ps.points, ps.points[[10, 20]]])
        ps.volumes = np.concatenate([ps.volumes, ps.volumes[[10, 20]]])
        ps.on_wall = np.vstack([ps.on_wall, ps.on_wall[[10, 20]]])
        return ps

    out.append(("duplicates", "2 duplicated", _sine_1d, dict(n=50, hdx=2.0), duplicated))
    neumann = {"left": Condition("neumann", 0.0), "right": Condition("neumann", 0.0)}
    out.append(
        (
            "singular",
            "neumann on both sides",
            lambda: Problem(1, [[0.0, 1.0]], 0.0, neumann, exact=lambda p: 0 * p[:, 0]),
            dict(n=50, hdx=2.0),
            None,
        )
    )
    return out


def _run_case(k, family, param, problem_factory, kwargs, particles_factory) -> dict:
    method = Method(**{"kernel": "wendland_c4", "form": "corrected", "boundary": "rows", **kwargs})
    problem = problem_factory()
    row = {
        "case": k,
        "family": family,
        "dim": problem.dim,
        "kernel": method.kernel,
        "form": method.form,
        "boundary": method.boundary,
        "layout": method.layout,
        "n": method.n,
        "hdx": method.hdx,
        "param": param,
        "status": "ok",
        "error_max": math.nan,
        "error_rel": math.nan,
        "backward_error": math.nan,
        "condition": math.nan,
        "solver": "",
        "iterations": 0,
        "time": math.nan,
        "message": "",
    }
    t0 = time.perf_counter()
    try:
        ps = particles_factory() if particles_factory else None
        res = solve_bvp(problem, method, particles=ps)
    except FAILURES as exc:
        return {**failed_row(row, exc), "time": time.perf_counter() - t0}
    row.update(
        error_max=res.errors["max"],
        error_rel=res.errors["max"] / max(float(np.max(np.abs(res.exact))), 1e-300),
        backward_error=res.backward_error,
        condition=res.condition,
        solver=res.solver,
        iterations=res.iterations,
        time=time.perf_counter() - t0,
    )
    if res.warnings:
        row.update(status="warning", message=" | ".join(res.warnings))
    if not (math.isfinite(row["error_max"]) and math.isfinite(row["backward_error"])):  # pragma: no cover - a bug
        raise AssertionError(f"case {k} ({family} {param}) returned non-finite numbers without an error")
    return row


def run_battery(quick: bool = False, progress=None) -> list[dict]:
    """Every case of the battery (see the module docs) as a list of row dicts (:data:`COLUMNS`);
    `progress`, if given, is called with each finished row."""
    rows = []
    for k, case in enumerate(_cases(quick)):
        rows.append(_run_case(k, *case))
        if progress is not None:
            progress(rows[-1])
    return rows


def plot_map(rows: list[dict], what: str, path: Path) -> Path:
    """The stability map of the ``map`` family (u'' = sin x on (0, pi), Dirichlet): `what`
    ("error_max" or "condition") against h/dx on a log axis at the measured h, one line per n,
    one panel per kernel x Laplacian form; filled markers are clean runs, open ones returned
    warnings, crosses at the foot of a panel failed."""
    import matplotlib
    from matplotlib.lines import Line2D

    from ..figures._plot import caption, figure, save

    rows = [r for r in rows if r["family"] == "map"]
    kernels = sorted({r["kernel"] for r in rows})
    forms = ["direct", "brookshaw", "corrected"]
    hs = sorted({r["hdx"] for r in rows})
    ns = sorted({r["n"] for r in rows})
    label = "absolute max error  max_i |u_i - u(x_i)|" if what == "error_max" else "1-norm condition estimate"
    values = [r[what] for r in rows if r["status"] != "error" and np.isfinite(r[what]) and r[what] > 0]
    lo = 10.0 ** (math.floor(math.log10(min(values))) - 2) if values else 1e-16
    hi = 10.0 ** math.ceil(math.log10(max(values))) if values else 1.0
    cmap = matplotlib.colormaps["viridis"]
    colour = {n: cmap(0.85 * k / max(len(ns) - 1, 1)) for k, n in enumerate(ns)}
    fig, axes = figure(
        len(kernels),
        len(forms),
        figsize=(3.6 * len(forms), 2.7 * len(kernels) + 0.6),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    for i, kern in enumerate(kernels):
        for j, form in enumerate(forms):
            ax = axes[i][j]
            for n in ns:
                sel = sorted(
                    (r for r in rows if r["kernel"] == kern and r["form"] == form and r["n"] == n),
                    key=lambda r: r["hdx"],
                )
                good = [r for r in sel if r["status"] != "error" and np.isfinite(r[what]) and r[what] > 0]
                if good:
                    x = [r["hdx"] for r in good]
                    y = [r[what] for r in good]
                    ax.plot(x, y, "-", color=colour[n], lw=1.0)
                    for r, yy in zip(good, y, strict=True):
                        ax.plot(
                            r["hdx"],
                            yy,
                            "o",
                            ms=4,
                            color=colour[n],
                            mfc=colour[n] if r["status"] == "ok" else "white",
                        )
                bad = [r["hdx"] for r in sel if r not in good]
                if bad:
                    foot = lo * 2 * 3.0 ** ns.index(n)  # one row of crosses per n
                    ax.plot(bad, [foot] * len(bad), "x", color=colour[n], ms=5, mew=1.3)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_ylim(lo, hi)
            ax.set_xticks(hs, [f"{h:g}" for h in hs], fontsize=6.5)
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.tick_params(axis="y", labelsize=7)
            ax.grid(alpha=0.3, which="major")
            form_text = "corrected, degree 3" if form == "corrected" else form
            ax.set_title(f"{kern}, {form_text}", fontsize=8)
            if i == len(kernels) - 1:
                ax.set_xlabel("h / dx (log scale, measured values)", fontsize=8)
            if j == 0:
                ax.set_ylabel(label, fontsize=7)
    handles = [Line2D([], [], color=colour[n], marker="o", lw=1.0, label=f"n = {n}") for n in ns]
    handles += [
        Line2D([], [], ls="", color="0.3", marker="o", label="solved"),
        Line2D([], [], ls="", color="0.3", marker="o", mfc="white", label="solved with a warning"),
        Line2D([], [], ls="", color="0.3", marker="x", mew=1.5, label="solve failed (drawn at the foot)"),
    ]
    height = fig.get_figheight()
    fig.legend(
        handles=handles, loc="upper center", ncol=len(handles), fontsize=7, bbox_to_anchor=(0.5, 1 - 0.3 / height)
    )
    fig.suptitle(
        "Stability map, "
        + ("absolute max error" if what == "error_max" else "condition estimate of the assembled system")
        + ": u'' = sin x on (0, pi), u(0) = u(pi) = 0 (exact u = -sin x)",
        fontsize=10,
        y=1 - 0.05 / height,
    )
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.45 / height))
    caption(
        fig,
        "n particles on a uniform lattice including both walls (dx = pi/(n - 1)), boundary rows, h in units of dx; "
        "one line per n (colour), one panel per kernel and Laplacian form. "
        + (
            "Error: max over the particles of |u_i - u(x_i)| (absolute; max |u| = 1, so also relative)."
            if what == "error_max"
            else "Condition: 1-norm estimate of the direct factorisation (absent for iterative solves)."
        ),
        width=150,
    )
    return save(fig, path)


def write_stability_report(out, quick: bool = False, progress=None) -> list[Path]:
    """Run the battery; write ``stability.csv``, ``stability.md`` (summary per family and the
    failures) and the two stability-map PNGs into `out`. Returns the paths."""
    from ..figures.tables import markdown, write_csv

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = run_battery(quick, progress)
    paths = [write_csv(rows, out / "stability.csv")]
    summary = []
    for fam in dict.fromkeys(r["family"] for r in rows):
        rs = [r for r in rows if r["family"] == fam]
        errs = [r["error_max"] for r in rs if r["status"] != "error"]
        summary.append(
            {
                "family": fam,
                "cases": len(rs),
                "ok": sum(r["status"] == "ok" for r in rs),
                "warning": sum(r["status"] == "warning" for r in rs),
                "error": sum(r["status"] == "error" for r in rs),
                "best error": min(errs) if errs else math.nan,
                "worst error": max(errs) if errs else math.nan,
            }
        )
    text = "# Stability battery" + (" (quick)" if quick else "") + "\n\n"
    text += f"2D and 3D sizes capped at {MAX_SCALE_PARTICLES} particles.\n\n" + markdown(summary) + "\n"
    scale = [
        {k: r[k] for k in ("family", "param", "n", "error_rel", "solver", "iterations", "time")}
        for r in rows
        if r["family"].startswith("scale") and r["status"] != "error"
    ]
    if scale:
        text += "## Scale: error, solver and time\n\n" + markdown(scale) + "\n"
    notable = [
        {k: r[k] for k in ("case", "family", "param", "form", "n", "hdx", "status", "error_max", "message")}
        for r in rows
        if r["status"] != "ok" and r["family"] != "map"
    ]
    if notable:
        text += "## Warnings and errors outside the map\n\n" + markdown(notable)
    time_text, time_paths = write_time_report(out, quick)
    paths += time_paths
    md = out / "stability.md"
    md.write_text(text + "\n" + time_text)
    paths.append(md)
    paths.append(plot_map(rows, "error_max", out / "stability_map_error.png"))
    paths.append(plot_map(rows, "condition", out / "stability_map_condition.png"))
    return paths
