"""Meshless solves of linear boundary value problems on intervals and boxes.

A :class:`Problem` states the equation, ``a u'' + b u' + c u = rhs`` in 1D or
``a lap u + b . grad u + c u = rhs`` in 2D/3D, and a condition on every side; a
:class:`Method` states how to discretise it. :func:`solve_bvp` builds only what that pair needs
and reports errors, timings per stage, solver diagnostics and the list of what it built.

Boundary treatments:

- ``"rows"``: particles on the walls; a Dirichlet wall's rows are u_i = g(x_i), a Neumann wall's
  rows the polynomial-reproducing one-sided normal derivative (degree ``max(degree, 2)``).
- ``"ghost"``: cell-centred particles and their mirror images across each wall within the
  kernel's reach (corners by reflecting twice); odd reflection u_ghost = 2 g - u for Dirichlet,
  even u_ghost = u + 2 s g for Neumann (s the distance to the wall). A mirror image of a smooth u
  has a kink in u'' at the wall unless u'' vanishes there, which caps ghosts at second order.
"""

from __future__ import annotations

import time
import warnings as _warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from . import _native
from . import kernels as _kernels
from .linalg import solve as linear_solve
from .operators import LAPLACIAN_FORMS, Assembly
from .ordering import nested_dissection
from .particles import LAYOUTS, ParticleSet, make_particles

SIDES = (("left", "right"), ("bottom", "top"), ("back", "front"))
#: condition estimates above this add a warning
CONDITION_WARNING = 1e12
#: condition estimates above this are treated as a singular system (u is not determined)
CONDITION_SINGULAR = 1e15
#: a boundary or interior layer narrower than this many particle spacings is under-resolved
LAYER_SPACINGS = 2.0
#: an oscillatory solution with fewer particles than this per wavelength is under-resolved
WAVELENGTH_SPACINGS = 8.0
BOUNDARY_TREATMENTS = ("rows", "ghost")

Field = Callable[[np.ndarray], np.ndarray]


@dataclass
class Condition:
    """A boundary condition on one side: ``kind`` "dirichlet" (u = g) or "neumann" (du/dn = g,
    n the outward normal); ``value`` is g, a function of the (N, d) points or a number."""

    kind: str
    value: Field | float = 0.0

    def __post_init__(self):
        if self.kind not in ("dirichlet", "neumann"):
            raise ValueError(f"boundary kind must be 'dirichlet' or 'neumann', got {self.kind!r}")

    def at(self, points: np.ndarray) -> np.ndarray:
        return _evaluate(self.value, points, f"boundary value ({self.kind})")


def _evaluate(f, points, what) -> np.ndarray:
    if callable(f):
        v = np.asarray(f(points), dtype=float)
        v = np.broadcast_to(v, (points.shape[0],)).astype(float)
    else:
        v = np.full(points.shape[0], float(f))
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{what} is not finite at some points")
    return v


@dataclass
class Problem:
    """The equation, its domain and boundary conditions, and the exact solution if known."""

    dim: int
    domain: list
    rhs: Field | float
    boundary: dict
    a: float = 1.0
    b: float | tuple = 0.0
    c: float = 0.0
    exact: Field | None = None
    name: str = "problem"

    def __post_init__(self):
        if self.dim not in (1, 2, 3):
            raise ValueError(f"dim must be 1, 2 or 3, got {self.dim!r}")
        if len(self.domain) != self.dim:
            raise ValueError(f"domain needs one [lo, hi] per axis ({self.dim}), got {len(self.domain)}")
        for lo, hi in self.domain:
            if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                raise ValueError(f"domain axis [{lo}, {hi}] must be finite with hi > lo")
        allowed = {s for axis in SIDES[: self.dim] for s in axis}
        for side in self.boundary:
            if side not in allowed:
                raise ValueError(f"boundary side {side!r} does not exist in {self.dim}D; sides: {sorted(allowed)}")
        missing = allowed - set(self.boundary)
        if missing:
            raise ValueError(f"boundary conditions missing for sides {sorted(missing)}")
        if self.a == 0:
            raise ValueError("a must be non-zero: the equation must be second order")


@dataclass
class Method:
    """How to discretise: particles, kernel, operator and solver."""

    n: int = 100
    layout: str = "lattice"
    jitter: float = 0.1
    seed: int = 0
    kernel: str = "wendland_c4"
    kernel_options: dict = field(default_factory=dict)
    h: float = 1.3  # in units of the particle spacing
    form: str = "corrected"
    degree: int = 3
    boundary: str = "rows"
    solver: str = "auto"

    def __post_init__(self):
        if self.layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {LAYOUTS}, got {self.layout!r}")
        if self.form not in LAPLACIAN_FORMS:
            raise ValueError(f"form must be one of {LAPLACIAN_FORMS}, got {self.form!r}")
        if self.boundary not in BOUNDARY_TREATMENTS:
            raise ValueError(f"boundary must be one of {BOUNDARY_TREATMENTS}, got {self.boundary!r}")
        if not (np.isfinite(self.h) and self.h > 0):
            raise ValueError(f"h must be finite and > 0 (in units of the spacing), got {self.h}")


@dataclass
class BvpResult:
    points: np.ndarray
    u: np.ndarray
    exact: np.ndarray | None
    errors: dict
    times: dict
    residual: float
    condition: float
    warnings: list
    built: list
    n_unknowns: int


def _sides(dim):
    """(axis, is_hi, side name) for every wall."""
    return [(a, hi, SIDES[a][hi]) for a in range(dim) for hi in (0, 1)]


def _ghosts(points, domain, boundary, reach):
    """Mirror images within `reach` of each wall, reflected axis by axis (corners twice).

    Returns positions (G, d), source index (G,), sign (G,) and offset (G,) so that
    u_ghost = sign * u_source + offset."""
    dim = points.shape[1]
    pos = np.empty((0, dim))
    src = np.empty(0, dtype=np.int64)
    sign = np.empty(0)
    offset = np.empty(0)
    for axis in range(dim):
        # reflect the real particles and every ghost made so far across this axis's walls
        base_pos = np.vstack([points, pos])
        base_src = np.concatenate([np.arange(len(points)), src])
        base_sign = np.concatenate([np.ones(len(points)), sign])
        base_off = np.concatenate([np.zeros(len(points)), offset])
        new = []
        for hi in (0, 1):
            wall = domain[axis][hi]
            dist = (wall - base_pos[:, axis]) if hi else (base_pos[:, axis] - wall)
            near = (dist >= 0) & (dist < reach)
            if not np.any(near):
                continue
            cond = boundary[SIDES[axis][hi]]
            p = base_pos[near].copy()
            p[:, axis] = 2 * wall - p[:, axis]
            foot = base_pos[near].copy()
            foot[:, axis] = wall
            g = cond.at(foot)
            if cond.kind == "dirichlet":
                s, o = -1.0, 2.0 * g
            else:
                s, o = 1.0, 2.0 * dist[near] * g
            new.append((p, base_src[near], s * base_sign[near], s * base_off[near] + o))
        for p, sr, sg, of in new:
            pos, src = np.vstack([pos, p]), np.concatenate([src, sr])
            sign, offset = np.concatenate([sign, sg]), np.concatenate([offset, of])
    return pos, src, sign, offset


def _duplicates(points: np.ndarray, spacing: float) -> np.ndarray:
    """Indices of particles closer than 1e-9 spacings to an earlier one (sorted-order check)."""
    order = np.lexsort(points.T[::-1])
    p = points[order]
    close = np.all(np.abs(np.diff(p, axis=0)) <= 1e-9 * spacing, axis=1)
    return np.sort(order[1:][close])


def _scale_warnings(problem: Problem, spacing: float) -> list[str]:
    """Warnings for layers or waves the particle spacing cannot resolve.

    In a u'' + b u' + c u the length scales are sqrt(|a/c|) (a boundary layer when a c < 0, a
    wave of length 2 pi sqrt(|a/c|) when a c > 0) and |a/b| (a convective layer)."""
    out = []
    a, c = float(problem.a), float(problem.c)
    bmax = float(np.max(np.abs(np.asarray(problem.b, dtype=float))))
    if c != 0 and a * c < 0:
        width = np.sqrt(-a / c)
        if width < LAYER_SPACINGS * spacing:
            out.append(
                f"boundary layer under-resolved: width sqrt(|a/c|) = {width:.3g} is {width / spacing:.3g} particle spacings "
                f"(< {LAYER_SPACINGS:g}); use n >= {int(np.ceil(LAYER_SPACINGS * spacing / width * _n_of(problem, spacing)))} per axis or a clustered layout"
            )
    elif c != 0:
        wavelength = 2 * np.pi * np.sqrt(a / c)
        if wavelength < WAVELENGTH_SPACINGS * spacing:
            out.append(
                f"oscillation under-resolved: wavelength 2 pi sqrt(|a/c|) = {wavelength:.3g} is {wavelength / spacing:.3g} "
                f"particle spacings (< {WAVELENGTH_SPACINGS:g}); use n >= {int(np.ceil(WAVELENGTH_SPACINGS * spacing / wavelength * _n_of(problem, spacing)))} per axis"
            )
    if bmax != 0:
        width = abs(a) / bmax
        if width < LAYER_SPACINGS * spacing:
            out.append(
                f"convective layer under-resolved: width |a/b| = {width:.3g} is {width / spacing:.3g} particle spacings "
                f"(< {LAYER_SPACINGS:g}); use n >= {int(np.ceil(LAYER_SPACINGS * spacing / width * _n_of(problem, spacing)))} per axis or a clustered layout"
            )
    return out


def _resonance_warning(problem: Problem) -> list[str]:
    """In 1D, a warning when c/a = k^2 > 0 lies within 1% of an eigenvalue of -d2/dx2 with the
    problem's boundary kinds (m pi/L for equal kinds, (m + 1/2) pi/L for mixed)."""
    if problem.dim != 1 or problem.c == 0 or problem.a * problem.c < 0 or np.any(np.asarray(problem.b) != 0):
        return []
    k = np.sqrt(problem.c / problem.a)
    length = problem.domain[0][1] - problem.domain[0][0]
    mixed = problem.boundary["left"].kind != problem.boundary["right"].kind
    shift = 0.5 if mixed else 0.0
    m = max(round(k * length / np.pi - shift), 0 if (mixed or problem.boundary["left"].kind == "neumann") else 1)
    eig = (m + shift) * np.pi / length
    if abs(k - eig) <= 1e-2 * eig:
        return [
            (
                f"near resonance: sqrt(c/a) = {k:.8g} is within {abs(k - eig) / eig:.1e} of the eigenvalue "
                f"{m + shift:g} pi/L = {eig:.8g}; the solution is amplified by about 1/|k^2 - lambda| and the discrete "
                "eigenvalue is off by the discretisation error: move k away from it, or refine (n) and use a higher degree"
            )
        ]
    return []


def _n_of(problem: Problem, spacing: float) -> float:
    """Particles per axis that give `spacing` on the longest axis (for advice in warnings)."""
    return max(hi - lo for lo, hi in problem.domain) / spacing


def _column_ordering(points: np.ndarray, radius: float, spacing: float, solver: str):
    """The sparse LU's column ordering from the particles, and how to describe it.

    Row and column i of the system belong to particle i, coupled to particles within `radius`.
    1D: sorted particles make a band matrix, whose natural order is already the best (else the
    sorting permutation). 2D/3D: nested dissection with separators `radius` either side of each
    cut (the reach of A^T A, which bounds the fill under partial pivoting); measured against
    COLAMD in docs/solve.md."""
    if solver not in ("auto", "sparse_lu"):
        return "auto", ""
    if points.shape[1] == 1:
        x = points[:, 0]
        if np.all(np.diff(x) >= 0):
            return "natural", "natural ordering (sorted particles)"
        return np.argsort(x, kind="stable"), "ordering by position"
    perm = nested_dissection(points, radius)
    return perm, f"nested dissection ordering (separators {radius / spacing:.3g} dx either side of each cut)"


def _solve_checked(A, b, solver, ordering="auto"):
    """The linear solve, with singular systems and non-finite answers turned into
    :class:`sphkit.SingularSystemError` (never a silent NaN)."""
    advice = (
        "check that h >= 1 particle spacing, that no two particles coincide, that a Neumann-only "
        "problem has a Dirichlet side, and that c is not an eigenvalue (resonance)"
    )
    try:
        with _warnings.catch_warnings():
            _warnings.simplefilter("error")
            sol = linear_solve(A, b, method=solver, ordering=ordering)
    except _native.SingularSystemError:
        raise
    except (RuntimeError, Warning, np.linalg.LinAlgError) as exc:
        raise _native.SingularSystemError(f"singular system ({exc}): {advice}") from None
    if not np.all(np.isfinite(sol.x)):
        raise _native.SingularSystemError(f"the solve produced non-finite values: {advice}")
    return sol


def solve_bvp(problem: Problem, method: Method, *, particles: ParticleSet | None = None) -> BvpResult:
    """Discretise and solve `problem` with `method`; see the module docs.

    `particles` replaces the layout of `method` with a prepared :class:`ParticleSet` (its nodes
    must match the boundary treatment: wall nodes for "rows", cell centres for "ghost").
    Raises ``ValueError`` for coinciding particles and :class:`sphkit.SingularSystemError` when
    the system cannot be solved; warnings (under-resolved layers, h below the spacing,
    ill-conditioning) are returned in ``warnings`` and say what to change."""
    t_start = time.perf_counter()
    times: dict[str, float] = {}
    built: list[str] = []
    warnings: list[str] = []
    dim = problem.dim
    nodes = "boundary" if method.boundary == "rows" else "cell"
    t0 = time.perf_counter()
    if particles is None:
        ps = make_particles(
            problem.domain, method.n, nodes=nodes, layout=method.layout, jitter=method.jitter, seed=method.seed
        )
    else:
        ps = particles
        if ps.points.ndim != 2 or ps.points.shape[1] != dim:
            raise ValueError(f"particles must be {dim}D points of shape (N, {dim}), got {ps.points.shape}")
    times["particles"] = time.perf_counter() - t0
    built.append(
        f"particles: {len(ps.points)} ({method.layout if particles is None else 'given'}, {nodes} nodes, {dim}D)"
    )
    dup = _duplicates(ps.points, ps.spacing)
    if dup.size:
        raise ValueError(
            f"particles: {dup.size} particle(s) coincide with another (first index {int(dup[0])}): "
            "remove duplicated particles; coinciding particles give identical rows and a singular system"
        )
    kernel = _kernels.kernel(method.kernel, dim, **method.kernel_options)
    h = method.h * ps.spacing
    if kernel.support * method.h < 2.0:
        warnings.append(
            f"the kernel reaches {kernel.support * method.h:.3g} particle spacings (h = {method.h} dx): fewer than 2 "
            "neighbours a side; expect an inaccurate or singular operator: increase h"
        )
    warnings.extend(_scale_warnings(problem, ps.spacing))
    warnings.extend(_resonance_warning(problem))
    if method.h > 8.0:
        warnings.append(
            f"h = {method.h} dx is a wide kernel: the smoothing error grows like h^2 (Brookshaw reaches O(1) errors by "
            "16 dx) and the corrected moment matrices lose conditioning; use h of 1.2-4 dx"
        )
    shortest = min(hi - lo for lo, hi in problem.domain)
    if kernel.support * h > 0.5 * shortest:
        warnings.append(
            f"the kernel reaches {kernel.support * h / shortest:.2g} of the domain's shortest side (h = {method.h} dx, "
            f"support {kernel.support:g} h): the operator smooths over the whole problem; use h of 1.2-4 dx or more particles"
        )
    n = len(ps.points)
    rhs = _evaluate(problem.rhs, ps.points, "rhs")

    # which rows are equations and which carry boundary conditions
    dirichlet_rows: dict[int, np.ndarray] = {}
    neumann_rows: list[tuple[int, np.ndarray, np.ndarray]] = []  # (row, normal, g)
    if method.boundary == "rows":
        claimed = np.zeros(n, dtype=bool)
        # Dirichlet walls first: a corner shared with a Neumann wall takes the Dirichlet value
        for want in ("dirichlet", "neumann"):
            for k, (axis, hi, side) in enumerate(_sides(dim)):
                cond = problem.boundary[side]
                if cond.kind != want:
                    continue
                rows = np.flatnonzero(ps.on_wall[:, k] & ~claimed)
                claimed[rows] = True
                g = cond.at(ps.points[rows])
                if want == "dirichlet":
                    for r, v in zip(rows, g, strict=False):
                        dirichlet_rows[int(r)] = v
                else:
                    normal = np.zeros(3)
                    normal[axis] = 1.0 if hi else -1.0
                    neumann_rows.append((rows, normal, g))
    # assembly on real particles, plus ghosts as extra sources
    t0 = time.perf_counter()
    if method.boundary == "ghost":
        reach = kernel.support * h
        gpos, gsrc, gsign, goff = _ghosts(ps.points, problem.domain, problem.boundary, reach)
        built.append(f"ghosts: {len(gpos)}")
        sources = np.vstack([ps.points, gpos])
        asm = Assembly(
            ps.points, None, kernel, h, sources=sources, source_volumes=np.concatenate([ps.volumes, ps.volumes[gsrc]])
        )
    else:
        asm = Assembly(ps.points, ps.volumes, kernel, h)
    times["neighbours"] = time.perf_counter() - t0
    built.append(f"neighbours: cell list, {dim}D, radius {kernel.support:g} h")

    t0 = time.perf_counter()
    bvec = np.broadcast_to(np.asarray(problem.b, dtype=float), (dim,))
    equation_rows = None
    if dirichlet_rows or neumann_rows:
        is_eq = np.ones(n, dtype=bool)
        is_eq[np.fromiter(dirichlet_rows.keys(), dtype=np.int64, count=len(dirichlet_rows))] = False
        for r, _, _ in neumann_rows:
            is_eq[r] = False
        equation_rows = np.flatnonzero(is_eq)
    L = _equation_operator(asm, problem.a, bvec, problem.c, method, built, equation_rows)
    times["assembly"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    n_src = asm.shape[1]
    if method.boundary == "ghost":
        fold = sp.csr_array((gsign, (np.arange(len(gsrc)), gsrc)), shape=(len(gsrc), n))
        ghost_cols = L[:, n:n_src]
        rhs_eq = rhs - ghost_cols @ goff
        A = sp.csr_array(L[:, :n] + ghost_cols @ fold)
        b_vec = rhs_eq
    else:
        A, b_vec = _with_boundary_rows(L, asm, n, rhs, equation_rows, dirichlet_rows, neumann_rows, method, built)
    times["boundary"] = time.perf_counter() - t0

    # equilibrate rows (each row's largest entry 1): boundary rows ~1 and equation rows ~a/dx^2
    # otherwise make the condition grow with 1/dx^2 relative to the walls, e.g. 1e22 on a 1e-8 domain
    A = sp.csr_array(A)
    row_max = np.zeros(n)
    np.maximum.at(row_max, np.repeat(np.arange(n), np.diff(A.indptr)), np.abs(A.data))
    if np.any(row_max == 0):
        raise _native.SingularSystemError(
            f"row {int(np.argmin(row_max))} of the system is zero (the particle has no neighbours in the "
            "kernel's reach, or every coefficient of its row cancels): increase h to 1.2 dx or more"
        )
    scale = 1.0 / row_max
    A = sp.csr_array(sp.diags_array(scale) @ A)
    b_vec = b_vec * scale
    built.append("row equilibration")
    t0 = time.perf_counter()
    ordering, ordering_text = _column_ordering(ps.points, kernel.support * h, ps.spacing, method.solver)
    t_order = time.perf_counter() - t0
    sol = _solve_checked(A, b_vec, method.solver, ordering)
    times["factorisation"] = t_order + sol.timings.get("factorise", 0.0)
    times["solve"] = sol.timings.get("solve", 0.0)
    built.append(f"factorisation: {sol.method}" + (f", {ordering_text}" if sol.ordering and ordering_text else ""))
    condition = float(sol.condition)
    exact = _evaluate(problem.exact, ps.points, "exact") if problem.exact is not None else None
    errors = {}
    if exact is not None:
        err = sol.x - exact
        errors = {
            "max": float(np.max(np.abs(err))),
            "l2": float(np.sqrt(np.sum(ps.volumes * err**2) / np.sum(ps.volumes))),
        }
    if condition > CONDITION_SINGULAR:
        raise _native.SingularSystemError(
            f"numerically singular system (1-norm condition estimate {condition:.2e} > {CONDITION_SINGULAR:.0e}): "
            "u is not determined; a Neumann-only problem needs a Dirichlet side, c must not be an eigenvalue "
            "(resonance), and h should be 1.2-4 dx"
        )
    if method.form == "direct":
        warnings.append(
            "the direct Laplacian (sum of V_j W''_ij) is not consistent near walls or on irregular particles and does "
            "not converge; use laplacian = 'corrected' (or 'brookshaw')"
        )
    if condition > CONDITION_WARNING:
        warnings.append(
            f"ill-conditioned system (1-norm condition estimate {condition:.2e} > {CONDITION_WARNING:.0e}): results may carry "
            "rounding error of about condition x 1e-16; use fewer particles, h of 1.2-2 dx, the corrected form, or a "
            "domain scaled to order 1"
        )
    times["total"] = time.perf_counter() - t_start
    return BvpResult(ps.points, sol.x, exact, errors, times, sol.residual, condition, warnings, built, n)


def _equation_operator(asm, a, bvec, c, method, built, rows):
    """The interior operator a lap u + b . grad u + c u, assembling only non-zero terms."""
    n_rows = asm.shape[0]
    if method.form == "corrected":
        first = np.zeros(3)
        first[: asm.dim] = bvec
        L = asm.reproducing(second=(a, a, a), first=first, value=c, degree=method.degree, rows=rows)
        terms = [t for t, on in (("lap", True), ("grad", np.any(bvec != 0)), ("identity", c != 0)) if on]
        built.append(f"operator: corrected (degree {method.degree}) for {' + '.join(terms)}; kernel orders [0]")
        return _scatter_rows(L, rows, n_rows)
    orders = {"direct": [1, 2] if asm.dim > 1 else [2], "brookshaw": [1]}[method.form]
    L = a * asm.pairwise(method.form)[0]
    parts = [f"laplacian: {method.form}"]
    if np.any(bvec != 0):
        for axis, g in enumerate(asm.pairwise("gradient")):
            if bvec[axis] != 0:
                L = L + bvec[axis] * g
        parts.append("gradient: plain")
        orders = sorted(set(orders) | {1})
    if c != 0:
        L = L + c * sp.eye_array(*asm.shape, format="csr")
        parts.append("identity")
    built.append(f"operator: {' + '.join(parts)}; kernel orders {orders}")
    return sp.csr_array(L)


def _scatter_rows(M, rows, n_rows):
    """Place the rows of M (computed for `rows`) into an n_rows-row matrix."""
    if rows is None:
        return M
    P = sp.csr_array((np.ones(len(rows)), (rows, np.arange(len(rows)))), shape=(n_rows, len(rows)))
    return sp.csr_array(P @ M)


def _with_boundary_rows(L, asm, n, rhs, equation_rows, dirichlet_rows, neumann_rows, method, built):
    """Replace boundary particles' rows by their conditions."""
    keep = np.zeros(n)
    if equation_rows is not None:
        keep[equation_rows] = 1.0
    else:
        keep[:] = 1.0
    A = sp.diags_array(keep) @ L
    b = rhs * keep
    if dirichlet_rows:
        idx = np.fromiter(dirichlet_rows.keys(), dtype=np.int64)
        A = A + sp.csr_array((np.ones(len(idx)), (idx, idx)), shape=A.shape)
        b[idx] = np.fromiter(dirichlet_rows.values(), dtype=float)
        built.append(f"boundary rows: {len(idx)} dirichlet")
    if neumann_rows:
        # one-sided normal derivative: the operator's own degree, or second order for the pairwise forms
        degree = method.degree if method.form == "corrected" else 2
        for rows, normal, g in neumann_rows:
            N = asm.reproducing(first=normal, degree=degree, rows=rows)
            A = A + _scatter_rows(N, rows, n)
            b[rows] = g
        built.append(f"boundary rows: {sum(len(r) for r, _, _ in neumann_rows)} neumann (reproducing degree {degree})")
    return sp.csr_array(A), b
