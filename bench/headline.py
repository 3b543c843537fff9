"""One headline benchmark case, measured in this process: the worker of bench/gate.py.

    PYTHONPATH=python python bench/headline.py --case NAME [--tiny] [--repeats K]
    PYTHONPATH=python python bench/headline.py --list

Builds the case's input, runs it once untimed (the warm-up: first-touch page faults, lazy
imports, the allocator's pools), then times it ``K`` times and prints one JSON line,
``{"case", "seconds" (the median), "repeats", "times", "sphkit" (the package file)}``.
The gate runs this file from the working tree against every tree it compares, so each case
calls only public API that the oldest compared tree has, through the adapters below where a
name may change.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# Spellings of Method fields, newest first: the first that Method accepts is used.
METHOD_RENAMES = {"h": ("hdx", "h")}


def bvp_api():
    """``(Method, Problem, Condition, solve_bvp)`` from the top level where exported, else ``sphkit.bvp``."""
    import sphkit

    names = ("Method", "Problem", "Condition", "solve_bvp")
    if all(hasattr(sphkit, n) for n in names):
        return tuple(getattr(sphkit, n) for n in names)
    from sphkit import bvp

    return tuple(getattr(bvp, n) for n in names)


def make_method(**fields):
    """A ``Method`` from fields in their current spelling, trying newer spellings first."""
    Method = bvp_api()[0]
    spellings = [{}]
    for name, value in fields.items():
        options = METHOD_RENAMES.get(name, (name,))
        spellings = [{**s, alias: value} for s in spellings for alias in options]
    error = None
    for kwargs in spellings:
        try:
            return Method(**kwargs)
        except TypeError as exc:  # an unknown field name: try the next spelling
            error = exc
    raise error


def lattice(m: int, dim: int) -> tuple[np.ndarray, float]:
    """The m^dim lattice of the unit box, walls included, and its spacing."""
    s = np.linspace(0.0, 1.0, m)
    points = np.stack([g.ravel() for g in np.meshgrid(*[s] * dim, indexing="ij")], axis=1)
    return points, 1.0 / (m - 1)


def jittered(m: int, dim: int, seed: int = 0) -> tuple[np.ndarray, float]:
    """The lattice moved by up to 0.05 spacings along each axis (seeded), as bench/brookshaw.py does."""
    points, dx = lattice(m, dim)
    points += 0.1 * dx * np.random.default_rng(seed).uniform(-0.5, 0.5, points.shape)
    return points, dx


# --- the cases: each builds its input and returns the function timed --------------------


def case_kernels(tiny: bool) -> Callable:
    """The cubic B-spline (1D) at 1e7 uniform distances in [0, 2.5) h."""
    import sphkit

    r = np.random.default_rng(0).uniform(0.0, 2.5, 100_000 if tiny else 10_000_000)
    k = sphkit.kernel("cubic_bspline", 1)
    return lambda: k.w(r, 1.0)


def case_neighbours(tiny: bool) -> Callable:
    """Full neighbour lists of a jittered 64^3 unit lattice (+-0.1), radius 2.6 (bench/neighbours.py's 3D case)."""
    import sphkit

    m = 16 if tiny else 64
    g = np.stack(np.meshgrid(*[np.arange(m, dtype=float)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = g + np.random.default_rng(0).uniform(-0.1, 0.1, g.shape)
    return lambda: sphkit.neighbours(x, 2.6)


def case_brookshaw(tiny: bool) -> Callable:
    """Brookshaw's Laplacian, cubic B-spline, h = 1.3 dx, on 512^2 jittered particles (search and assembly)."""
    import sphkit

    points, dx = jittered(32 if tiny else 512, 2)
    k = sphkit.kernel("cubic_bspline", 2)
    return lambda: sphkit.laplacian(points, dx * dx, k, 1.3 * dx, form="brookshaw")


def walls(points: np.ndarray) -> np.ndarray:
    """Whether each point of a unit-box lattice lies on a wall."""
    return np.any((points <= 1e-12) | (points >= 1 - 1e-12), axis=1)


def corrected_rows(points, vol, k, h, rows, degree=3):
    """The corrected Laplacian of ``degree`` at the targets ``rows`` (all particles as sources),
    as sphkit.bvp assembles its equation rows: at h = 1.3 dx a wall particle has too few
    neighbours for a centred fit, and its row is a boundary condition anyway."""
    from sphkit.operators import Assembly

    return Assembly(points, vol, k, h).reproducing(second=(1.0, 1.0, 1.0), degree=degree, rows=rows)


def case_corrected(tiny: bool) -> Callable:
    """The corrected Laplacian of degree 3, Wendland C4, h = 1.3 dx, at the interior rows of a 256^2 lattice (search and assembly)."""
    import sphkit

    points, dx = lattice(32 if tiny else 256, 2)
    vol = np.full(len(points), dx * dx)
    k = sphkit.kernel("wendland_c4", 2)
    rows = np.flatnonzero(~walls(points))
    return lambda: corrected_rows(points, vol, k, 1.3 * dx, rows)


def case_corrected_high(tiny: bool) -> Callable:
    """The corrected Laplacian of degree 5, Wendland C4, h = 2.5 dx, at the rows of a 24^3 lattice a support from the walls (search and assembly)."""
    import sphkit

    m = 14 if tiny else 24
    points, dx = lattice(m, 3)
    vol = np.full(len(points), dx**3)
    k = sphkit.kernel("wendland_c4", 3)
    reach = k.support * 2.5 * dx
    rows = np.flatnonzero(np.all((points >= reach - 1e-12) & (points <= 1 - reach + 1e-12), axis=1))
    return lambda: corrected_rows(points, vol, k, 2.5 * dx, rows, degree=5)


def exp_problem():
    """u'' = e^x on (0, pi), u = 0 at both ends (bench/small_solves.py's problem)."""
    _, Problem, Condition, _ = bvp_api()
    return Problem(
        1,
        [(0.0, np.pi)],
        rhs=lambda p: np.exp(p[:, 0]),
        boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)},
        exact=lambda p: np.exp(p[:, 0]) - 1 - (np.exp(np.pi) - 1) * p[:, 0] / np.pi,
    )


def small_solve(n: int) -> Callable[[bool], Callable]:
    """The whole solve_bvp pipeline at n particles, Wendland C4, corrected degree 7, h = 5 dx."""

    def case(tiny: bool) -> Callable:
        solve_bvp = bvp_api()[3]
        problem = exp_problem()
        method = make_method(n=n, kernel="wendland_c4", h=5.0, form="corrected", degree=7)
        return lambda: solve_bvp(problem, method)

    case.__doc__ = f"solve_bvp on u'' = e^x at n = {n}, Wendland C4, corrected degree 7, h = 5 dx."
    return case


def poisson_system(dim: int, m: int):
    """Poisson with Dirichlet walls on the m^dim lattice of the unit box, as sphkit.bvp builds it:
    the corrected Laplacian of degree 3, Wendland C4, h = 1.3 dx at the interior rows, wall rows
    u = 0, rows equilibrated (each scaled by its largest entry), u = prod sin(pi x_k)."""
    import scipy.sparse as sp

    import sphkit

    points, dx = lattice(m, dim)
    # the lattice's volumes in sphkit.bvp: half a spacing wide in the end cells
    widths = np.full(m, dx)
    widths[[0, -1]] = dx / 2
    vol = np.prod(np.stack([g.ravel() for g in np.meshgrid(*[widths] * dim, indexing="ij")], axis=1), axis=1)
    on_wall = walls(points)
    interior = np.flatnonzero(~on_wall)
    L = corrected_rows(points, vol, sphkit.kernel("wendland_c4", dim), 1.3 * dx, interior).tocoo()
    n = len(points)
    A = sp.csr_array((L.data, (interior[L.row], L.col)), shape=(n, n))
    rhs = -dim * np.pi**2 * np.prod(np.sin(np.pi * points), axis=1)
    A, b = sphkit.boundary.dirichlet_rows(A, rhs, rows=np.flatnonzero(on_wall), values=0.0)
    scale = 1.0 / abs(A).max(axis=1).toarray().ravel()
    return sp.csr_array(sp.diags_array(scale) @ A), b * scale


def iterative(dim: int, m: int, m_tiny: int) -> Callable[[bool], Callable]:
    """sphkit.solve with GMRES + smoothed-aggregation multigrid, rtol 1e-10, on the Poisson system."""

    def case(tiny: bool) -> Callable:
        import sphkit

        A, b = poisson_system(dim, m_tiny if tiny else m)
        spelling = "solver" if "solver" in inspect.signature(sphkit.solve).parameters else "method"
        return lambda: sphkit.solve(A, b, preconditioner="amg", rtol=1e-10, **{spelling: "gmres"})

    case.__doc__ = (
        f"sphkit.solve, GMRES + AMG, rtol 1e-10, on {dim}D Poisson at {m}^{dim} (bench/iterative.py's system)."
    )
    return case


def case_evolve_disc(tiny: bool) -> Callable:
    """sphkit.evolve of the heat equation on the unit disc, spacing 0.03, bdf2, 10 steps."""
    import sphkit
    from sphkit import geometry

    _, Problem, Condition, _ = bvp_api()

    # u = e^-t (x^2 + y^2): u_t = lap u + f with f = -u - 4 e^-t, u = e^-t on the circle
    exact = lambda p, t: np.exp(-t) * np.sum(p**2, axis=1)  # noqa: E731
    problem = Problem(
        2,
        geometry.Disc([0.0, 0.0], 1.0),
        rhs=lambda p, t: -exact(p, t) - 4 * np.exp(-t),
        boundary={"outer": Condition("dirichlet", exact)},
        exact=exact,
        initial=lambda p: np.sum(p**2, axis=1),
    )
    # tiny: 0.07, not coarser: under 400 equation rows the spectrum is a dense eigenvalue
    # solve, whose time with the BLAS's threads on a busy machine varies 10x from run to run
    method = make_method(spacing=0.07 if tiny else 0.03)
    dt = 0.01
    return lambda: sphkit.evolve(problem, method, 10 * dt, dt=dt, integrator="bdf2")


def case_paper(tiny: bool) -> Callable:
    """`sphkit paper --quick` in a child process writing to a temporary folder (tiny: Table 1 at n = 250, in process)."""
    import sphkit

    if tiny:
        try:
            from sphkit.studies.paper import table1
        except ImportError:  # a tree from before the studies had a package of their own
            from sphkit.paper import table1

        return lambda: table1.table1_rows([250], table1.ALTERNATIVES[:1])
    # the child imports the same sphkit as this process
    here = os.path.dirname(os.path.dirname(sphkit.__file__))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH")) if p)}

    def run():
        with tempfile.TemporaryDirectory(prefix="sphkit-gate-paper-") as out:
            cmd = [sys.executable, "-m", "sphkit.cli", "paper", "--quick", "--out", out]
            subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    return run


@dataclass(frozen=True)
class Case:
    """A case: its input builder, and how many timed runs a process makes (full size, tiny)."""

    build: Callable[[bool], Callable]
    repeats: int
    tiny_repeats: int
    #: whether the full size runs once untimed first (tiny sizes always do)
    warm_up: bool = True


CASES: dict[str, Case] = {
    "kernels": Case(case_kernels, 7, 5),
    "neighbours": Case(case_neighbours, 5, 5),
    "brookshaw": Case(case_brookshaw, 5, 3),
    "corrected": Case(case_corrected, 5, 3),
    "corrected_high": Case(case_corrected_high, 5, 3),
    "small_solve_60": Case(small_solve(60), 51, 11),
    "small_solve_250": Case(small_solve(250), 31, 7),
    "small_solve_1000": Case(small_solve(1000), 11, 3),
    "iterative_2d": Case(iterative(2, 300, 40), 3, 2),
    "iterative_3d": Case(iterative(3, 30, 10), 3, 2),
    "evolve_disc": Case(case_evolve_disc, 3, 2),
    # a 25 s child process: one timed run, and no warm-up run (the child imports afresh anyway)
    "paper": Case(case_paper, 1, 3, warm_up=False),
}


def describe(name: str) -> str:
    """The first line of the case's docstring: what it times."""
    return (CASES[name].build.__doc__ or "").strip().splitlines()[0]


def measure(name: str, tiny: bool, repeats: int | None = None) -> dict:
    """Build the case, warm it up, time it ``repeats`` times (the case's default when None)."""
    import sphkit

    case = CASES[name]
    fn = case.build(tiny)
    k = repeats or (case.tiny_repeats if tiny else case.repeats)
    result = fn() if case.warm_up or tiny else None
    times = []
    for _ in range(k):
        t = time.perf_counter()
        # the previous result stays alive while the next is computed, as in a loop of calls
        result = fn()
        times.append(time.perf_counter() - t)
    del result
    return {
        "case": name,
        "seconds": statistics.median(times),
        "repeats": k,
        "times": times,
        "tiny": tiny,
        "sphkit": sphkit.__file__,
    }


def main() -> None:
    """Run one case and print its JSON line (or list the cases)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=sorted(CASES))
    ap.add_argument("--tiny", action="store_true", help="the small size of the case (seconds, not minutes)")
    ap.add_argument("--repeats", type=int, default=None, help="timed runs (default: the case's own)")
    ap.add_argument("--list", action="store_true", help="print the cases and what each times")
    args = ap.parse_args()
    if args.list:
        for name in CASES:
            print(f"{name}: {describe(name)}")
        return
    if not args.case:
        ap.error("--case is required")
    print(json.dumps(measure(args.case, args.tiny, args.repeats)))


if __name__ == "__main__":
    main()
