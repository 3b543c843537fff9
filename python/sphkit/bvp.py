"""Meshless solves of linear boundary value problems on intervals, boxes and any
:mod:`sphkit.geometry` domain.

A :class:`Problem` states the equation, ``a u'' + b u' + c u = rhs`` in 1D or
``a lap u + b . grad u + c u = rhs`` in 2D/3D, its domain (a box as ``[lo, hi]`` per axis, or a
geometry domain: a disc, a polygon with holes, ...) and a condition on every boundary part; a
:class:`Method` states how to discretise it. :func:`solve_bvp` is a composition of the stages
of :mod:`sphkit.pipeline`, each a function below:

====================  ======================================================================
stage                 what it does
====================  ======================================================================
``plan``              :func:`plan`: what this problem and method need, decided before anything
                      is built (kernel, h as a length, operator terms, boundary rows or ghosts,
                      solver), and the warnings that follows from it alone
``particles``         :func:`place_particles`: the particles and volumes (and ghosts)
``neighbours``        :func:`find_neighbours`: the neighbour pattern the operators share
``operators``         :func:`assemble_operators`: the equation at the rows that carry it, the
                      Neumann rows' normal derivatives
``boundary``          :func:`apply_boundary`: the system, with :mod:`sphkit.boundary`
``solve``             :func:`solve_system`: row equilibration and the linear solve
====================  ======================================================================

The result reports errors against ``exact`` when given, the time of each stage, the solve's
backward error and condition estimate, warnings that say what to change, and ``built``: the
:class:`~sphkit.pipeline.Record` of everything constructed.

``Method.h`` is in units of the particle spacing dx (the lattice spacing: L/(n-1) with boundary
nodes, L/n with cell nodes; the mean spacing on clustered layouts; ``Method.spacing``, or the
longest side of the domain's bounding box over n - 1, on a geometry domain; where the spacing
varies, each particle's own, so that h varies with it); ``Method.n`` counts the particles per axis, walls included with
boundary rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from . import boundary as bc
from . import estimate as _estimate
from . import geometry
from . import kernels as _kernels
from .boundary import SIDES, TREATMENTS, Condition, evaluate
from .damping import DAMPING, damping_strength, residual_damping
from .errors import InsufficientNeighboursError, SingularSystemError
from .linalg import CONDITION_WARNING, KRYLOV_METHODS, METHODS, PRECONDITIONERS
from .linalg import solve as linear_solve
from .operators import LAPLACIAN_FORMS, Assembly, Coefficients, check_degree, equation_operator
from .ordering import nested_dissection
from .particles import LAYOUTS, ParticleSet, make_particles
from .pipeline import Record, Run
from .symbol import lattice_symbol

__all__ = ["BvpResult", "Condition", "Method", "Plan", "Problem", "solve_bvp"]

#: a boundary or interior layer narrower than this many particle spacings is under-resolved
LAYER_SPACINGS = 2.0
#: an oscillatory solution with fewer particles than this per wavelength is under-resolved
WAVELENGTH_SPACINGS = 8.0


@dataclass
class Problem:
    """The equation, its domain (one ``[lo, hi]`` per axis, or a :mod:`sphkit.geometry`
    domain), a boundary condition for every part of its boundary (a box's sides,
    :data:`sphkit.boundary.SIDES`, or the geometry's ``parts``) and the exact solution if
    known."""

    dim: int
    domain: list
    rhs: bc.Field | float
    boundary: dict
    a: float = 1.0
    b: float | tuple = 0.0
    c: float = 0.0
    exact: bc.Field | None = None
    name: str = "problem"
    #: the initial condition u(x, 0) of a time-dependent problem (:func:`sphkit.evolve`)
    initial: bc.Field | float | None = None

    def __post_init__(self):
        if isinstance(self.dim, bool) or self.dim not in (1, 2, 3):
            raise ValueError(f"dim must be 1, 2 or 3, got {self.dim!r}")
        if isinstance(self.domain, geometry.Domain):
            if self.domain.dim != self.dim:
                raise ValueError(f"domain is {self.domain.dim}D but dim is {self.dim}")
            self.parts = self.domain.parts
            lo, hi = self.domain.bounds()
            self.bounds = [[float(a), float(b)] for a, b in zip(lo, hi, strict=True)]
            what = "part"
        else:
            if len(self.domain) != self.dim:
                raise ValueError(f"domain needs one [lo, hi] per axis ({self.dim}), got {len(self.domain)}")
            for lo, hi in self.domain:
                if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                    raise ValueError(f"domain axis [{lo}, {hi}] must be finite with hi > lo")
            self.parts = tuple(s for axis in SIDES[: self.dim] for s in axis)
            self.bounds = [[float(lo), float(hi)] for lo, hi in self.domain]
            what = "side"
        for side, cond in self.boundary.items():
            if side not in self.parts:
                where = "the domain" if what == "part" else f"{self.dim}D"
                raise ValueError(f"boundary {what} {side!r} does not exist in {where}; {what}s: {list(self.parts)}")
            if not isinstance(cond, Condition):
                raise TypeError(f"boundary[{side!r}] must be a Condition, got {type(cond).__name__}")
        missing = [s for s in self.parts if s not in self.boundary]
        if missing:
            raise ValueError(f"boundary conditions missing for {what}s {missing}")
        self.coefficients = Coefficients.of(self.a, self.b, self.c, self.dim)
        if self.coefficients.a == 0:
            raise ValueError("a must be non-zero: the equation must be second order")

    @property
    def geometry(self) -> geometry.Domain | None:
        """The geometry domain, or None for a box given as [lo, hi] per axis."""
        return self.domain if isinstance(self.domain, geometry.Domain) else None


@dataclass
class Method:
    """How to discretise: particles (``n`` per axis, or ``spacing`` on a geometry domain: a
    length or a function of the points such as :class:`sphkit.geometry.Refinement`) and their
    ``layout`` ("auto": a lattice on a box, the advancing front on a geometry domain; the box
    layouts :data:`sphkit.particles.LAYOUTS`, the generated ones
    :data:`sphkit.geometry.LAYOUTS`), kernel, ``h`` in particle spacings, the
    Laplacian form and degree, the boundary treatment and the solver: ``solver`` is one of
    :data:`sphkit.linalg.METHODS` (``"auto"`` picks a factorisation or GMRES with multigrid from
    the system, see :func:`sphkit.choose_method`); ``preconditioner`` and ``rtol`` (the relative
    residual to reach) apply to the iterative methods. ``damping`` (one of
    :data:`sphkit.damping.DAMPING`) adds residual damping to the corrected Laplacian
    (:mod:`sphkit.damping`): ``"auto"`` damps time-dependent problems always and boundary value
    problems where the lattice symbol of the kernel, degree and h is positive somewhere and
    damping changes the answer or the solve needs it (2D and 3D, Neumann conditions, particles
    off a lattice, ghosts: see ``docs/damping_study.md``)."""

    n: int = 100
    layout: str = "auto"
    jitter: float = 0.1
    seed: int = 0
    kernel: str = "wendland_c4"
    kernel_options: dict = field(default_factory=dict)
    h: float = 1.3
    form: str = "corrected"
    degree: int = 3
    boundary: str = "rows"
    solver: str = "auto"
    preconditioner: str = "amg"
    rtol: float = 1e-10
    spacing: float | geometry.domain.SpacingField | None = None
    damping: str = "auto"

    def __post_init__(self):
        for name, value, choices in (
            ("damping", self.damping, DAMPING),
            ("layout", self.layout, ("auto", *LAYOUTS, *geometry.LAYOUTS)),
            ("form", self.form, LAPLACIAN_FORMS),
            ("boundary", self.boundary, TREATMENTS),
            ("solver", self.solver, METHODS),
            ("preconditioner", self.preconditioner, PRECONDITIONERS),
        ):
            if value not in choices:
                raise ValueError(f"{name} must be one of {choices}, got {value!r}")
        if not (isinstance(self.rtol, float | int) and 0 < self.rtol < 1):
            raise ValueError(f"rtol must be a number in (0, 1), got {self.rtol!r}")
        if not (np.isfinite(self.h) and self.h > 0):
            raise ValueError(f"h must be finite and > 0 (in units of the spacing), got {self.h}")
        if self.form == "corrected":
            check_degree(self.degree)
        elif self.damping == "residual":
            raise ValueError(
                f"damping 'residual' is for form 'corrected' (its fits match the degree), not {self.form!r}"
            )


@dataclass
class BvpResult:
    """The solution ``u`` at ``points`` (and ``exact`` there when known), ``errors`` (absolute
    ``max`` and volume-weighted ``l2``, with ``exact`` only), ``times`` per stage (seconds),
    the solve's ``backward_error`` and ``condition`` estimate (NaN after an iterative solve,
    which does not estimate it), the solve ``method`` used and its ``iterations`` (0 for a
    factorisation), ``warnings``, ``built`` and the ``particles`` (a
    :class:`~sphkit.particles.ParticleSet`, boundary parts and normals included)."""

    points: np.ndarray
    u: np.ndarray
    exact: np.ndarray | None
    errors: dict
    times: dict
    backward_error: float
    condition: float
    warnings: list
    built: list[Record]
    n_unknowns: int
    method: str = ""
    iterations: int = 0
    #: the particles solved on (with their boundary parts and normals)
    particles: ParticleSet | None = None
    #: the estimate's reference solve: two degrees higher on the same particles, or with
    #: ``tolerance`` the coarser solve its Richardson estimate compares with (None without an
    #: estimate)
    reference: BvpResult | None = None
    #: with ``tolerance``: every configuration tried (n, degree, h, particles, estimate (inf
    #: for the first: nothing to compare with), the Richardson difference, spacing ratio and
    #: observed order, time, and the true error when ``exact`` is given); ``answer`` is True on
    #: the one returned
    attempts: list = field(default_factory=list)


@dataclass(frozen=True)
class Plan:
    """What a problem and method need, decided before anything is built."""

    problem: Problem
    method: Method
    kernel: _kernels.Kernel
    #: the particle spacing dx and the smoothing length h = method.h dx (lengths)
    spacing: float
    h: float
    #: "boundary" (particles on the walls: boundary rows) or "cell" (cell centres: ghosts)
    nodes: str
    #: the degree of the Neumann rows' normal derivative (None without Neumann rows)
    neumann_degree: int | None
    warnings: tuple[str, ...]
    #: the layout, "auto" resolved; and the domain particles are generated on (None for the
    #: box layouts and given particles)
    layout: str = "lattice"
    region: geometry.Domain | None = None
    #: the Neumann rows' h in spacings (None without them): at least the method's, and wide
    #: enough for their one-sided fit (:func:`one_sided_h`)
    neumann_h: float | None = None
    #: "residual" or "none": the damping the equation rows get, "auto" resolved
    damping: str = "none"

    @property
    def reach(self) -> float:
        """The kernel's reach, kernel.support * h."""
        return self.kernel.support * self.h


def plan(
    problem: Problem, method: Method, given: ParticleSet | None = None, *, steady: bool = True
) -> tuple[Plan, list[Record]]:
    """The plan stage: the kernel, the spacing and h, what the boundary needs, and the
    warnings the problem and method give before anything is built (``steady=False`` for a
    time-dependent problem: no resonance warning, which concerns steady solves)."""
    dim = problem.dim
    nodes = "boundary" if method.boundary == "rows" else "cell"
    lengths = [hi - lo for lo, hi in problem.bounds]
    layout, region = _layout(problem, method, given)
    if given is not None:
        if given.points.ndim != 2 or given.points.shape[1] != dim:
            raise ValueError(f"particles must be {dim}D points of shape (N, {dim}), got {given.points.shape}")
        spacing = given.spacing
    elif region is not None and method.spacing is not None:
        field, _ = geometry.spacing_field(method.spacing, dim)
        smallest, spacing = geometry.spacing_range(region, field)
        if spacing > smallest * (1 + 1e-9) and method.form != "corrected":
            raise ValueError(
                f"spacing varies ({smallest:.3g} to {spacing:.3g}): h then varies with it, which needs "
                f"form 'corrected' (the {method.form} form takes one h for all particles)"
            )
    else:
        if isinstance(method.n, bool) or not isinstance(method.n, int | np.integer) or method.n < 3:
            raise ValueError(f"n must be an integer >= 3, got {method.n!r}")
        if region is not None:
            spacing = max(lengths) / (method.n - 1)
        else:
            spacing = float(np.mean([L / (method.n - 1 if nodes == "boundary" else method.n) for L in lengths]))
    kernel = _kernels.kernel(method.kernel, dim, **method.kernel_options)
    has_neumann = any(c.kind == "neumann" for c in problem.boundary.values())
    # one-sided normal derivatives: the operator's own degree, or second order for the pairwise forms
    neumann_degree = (
        (method.degree if method.form == "corrected" else 2) if has_neumann and nodes == "boundary" else None
    )
    neumann_h = None if neumann_degree is None else max(method.h, one_sided_h(kernel.support, neumann_degree, dim))
    damping = _damping(method, kernel, problem, steady, layout)
    p = Plan(
        problem,
        method,
        kernel,
        spacing,
        method.h * spacing,
        nodes,
        neumann_degree,
        (),
        layout,
        region,
        neumann_h,
        damping,
    )
    warnings = tuple(_plan_warnings(p, lengths, steady))
    p = Plan(problem, method, kernel, spacing, p.h, nodes, neumann_degree, warnings, layout, region, neumann_h, damping)
    m = method
    details = {
        "dim": dim,
        "domain": problem.geometry.describe()
        if problem.geometry is not None
        else {"shape": "box", "axes": problem.bounds},
        "layout": layout,
        "nodes": nodes,
        "kernel": m.kernel,
        "h_over_dx": m.h,
        "h": p.h,
        "form": m.form,
        "degree": m.degree if m.form == "corrected" else None,
        "terms": problem.coefficients.terms(),
        "boundary": m.boundary,
        "neumann_degree": neumann_degree,
        "neumann_h_over_dx": neumann_h,
        "damping": damping,
        "solver": m.solver,
    }
    form = m.form if m.form != "corrected" else f"corrected (degree {m.degree})"
    text = f"plan: {dim}D, {m.kernel} at h = {m.h:g} dx, {form}, boundary {m.boundary}, solver {m.solver}"
    return p, [Record("plan", details, text)]


def _damping(method: Method, kernel: _kernels.Kernel, problem: Problem, steady: bool, layout: str) -> str:
    """The damping the method's "auto" means here: residual damping of the corrected Laplacian
    for every time-dependent problem (jittered particles have growing modes the lattice symbol
    does not show); for a steady one where it changes the answer or the solve needs it
    (``docs/damping_study.md``): with ghosts, and where the lattice symbol is positive somewhere
    and the problem is 2D or 3D (GMRES does not converge on such an operator undamped: its
    near-zero eigenvalues are many), has a Neumann condition, or its particles are not a
    lattice. A 1D lattice with Dirichlet rows only is solved undamped (errors unchanged, half
    the time)."""
    if method.damping != "auto":
        return method.damping
    if method.form != "corrected" or problem.coefficients.a == 0:
        return "none"
    if not steady or method.boundary == "ghost":
        return "residual"
    if lattice_symbol(kernel, method.degree, method.h).stable:
        return "none"
    neumann = any(c.kind == "neumann" for c in problem.boundary.values())
    return "residual" if problem.dim > 1 or neumann or layout != "lattice" else "none"


def _layout(problem: Problem, method: Method, given: ParticleSet | None) -> tuple[str, geometry.Domain | None]:
    """The layout ("auto" resolved) and the domain to generate particles on, if any."""
    geo = problem.geometry
    if method.boundary == "ghost" and (geo is not None or method.layout == "front"):
        raise ValueError(
            "boundary 'ghost' mirrors particles across straight walls, so it needs a box given as [lo, hi] per axis "
            "and a box layout; on a geometry domain or generated particles use boundary 'rows'"
        )
    if given is not None:
        return "given", None
    layout = method.layout if method.layout != "auto" else ("front" if geo is not None else "lattice")
    if geo is None and layout == "front":
        if problem.dim == 1:
            raise ValueError(
                "layout 'front' generates particles in 2D and 3D; in 1D use 'lattice', 'jittered' or 'clustered'"
            )
        lo, hi = np.array(problem.bounds).T
        geo = geometry.Box(lo, hi)
    if geo is None:
        if method.spacing is not None:
            raise ValueError(
                f"spacing is for generated particles (layout 'front', or a geometry domain); on the {layout} give n"
            )
        return layout, None
    if layout not in geometry.LAYOUTS:
        raise ValueError(
            f"layout {layout!r} is for boxes given as [lo, hi] per axis; on a geometry domain use one of {geometry.LAYOUTS}"
        )
    return layout, geo


#: a one-sided row's half-ball holds about this many times its monomials (2D/3D)
ONE_SIDED_OVERSAMPLING = 2.0


def one_sided_h(support: float, degree: int, dim: int) -> float:
    """The h (in spacings) whose kernel reach ``support * h`` gives a boundary particle's
    one-sided fit of `degree` enough neighbours on a lattice: ONE_SIDED_OVERSAMPLING times the
    monomials in the half disc (2D) or half ball (3D), and one more than the monomials on one
    side in 1D (no geometry there to make the fit degenerate); and never fewer than degree + 1
    layers of particles inward."""
    m = math.comb(degree + dim, dim)
    count = m + 1 if dim == 1 else ONE_SIDED_OVERSAMPLING * m
    radius = {1: count, 2: math.sqrt(2 * count / math.pi), 3: (3 * count / (2 * math.pi)) ** (1 / 3)}[dim]
    # and degree + 1 layers of particles along the normal, which a lattice needs for the normal's powers
    return max(radius, degree + 0.5) / support


def _plan_warnings(p: Plan, lengths: list[float], steady: bool = True) -> list[str]:
    m, prob, k = p.method, p.problem, p.kernel
    out = []
    if k.support * m.h < 2.0:
        out.append(
            f"the kernel reaches {k.support * m.h:.3g} particle spacings (h = {m.h} dx): fewer than 2 "
            "neighbours a side; expect an inaccurate or singular operator: increase h"
        )
    out += _scale_warnings(prob, p.spacing, p.nodes)
    if steady:
        out += _resonance_warning(prob)
    if m.h > 8.0:
        out.append(
            f"h = {m.h} dx is a wide kernel: the smoothing error grows like h^2 (Brookshaw reaches O(1) errors by "
            "16 dx) and the corrected moment matrices lose conditioning; use h of 1.2-4 dx"
        )
    shortest = min(lengths)
    if p.reach > 0.5 * shortest:
        out.append(
            f"the kernel reaches {p.reach / shortest:.2g} of the domain's shortest side (h = {m.h} dx, "
            f"support {k.support:g} h): the operator smooths over the whole problem; use h of 1.2-4 dx or more particles"
        )
    if m.form == "corrected" and p.damping == "none" and prob.coefficients.a != 0:
        sym = lattice_symbol(k, m.degree, m.h)
        if not sym.stable:
            where = ", ".join(f"{t / np.pi:.2g} pi" for t in sym.at)
            out.append(
                f"the {m.kernel} Laplacian of degree {m.degree} at h = {m.h:g} dx amplifies a mode: its lattice symbol is "
                f"+{sym.largest:.2g} at theta = ({where}) where it must be <= 0, so the operator has growing or near-null "
                "modes (a poorly determined solve, a time integration that blows up); use damping 'residual' (or 'auto')"
            )
    if m.form == "direct":
        out.append(
            "the direct Laplacian (sum of V_j W''_ij) is not consistent: its rows do not sum to zero near walls, on "
            "irregular particles, or anywhere for kernels with an edge jump, and it does not converge; use "
            "laplacian = 'corrected' (or 'brookshaw')"
        )
    return out


def _needed_n(problem: Problem, width: float, per_width: float, nodes: str) -> int:
    """Particles per axis whose spacing puts `per_width` spacings across `width` on every axis."""
    longest = max(hi - lo for lo, hi in problem.bounds)
    cells = int(np.ceil(per_width * longest / width))
    return cells + 1 if nodes == "boundary" else cells


def _scale_warnings(problem: Problem, spacing: float, nodes: str) -> list[str]:
    """Warnings for layers or waves the particle spacing cannot resolve.

    In a u'' + b u' + c u the length scales are sqrt(|a/c|) (a boundary layer when a c < 0, a
    wave of length 2 pi sqrt(|a/c|) when a c > 0) and |a/b| (a convective layer)."""
    out = []
    coef = problem.coefficients
    a, c = coef.a, coef.c
    bmax = float(np.max(np.abs(coef.b)))
    if c != 0 and a * c < 0:
        width = np.sqrt(-a / c)
        if width < LAYER_SPACINGS * spacing:
            out.append(
                f"boundary layer under-resolved: width sqrt(|a/c|) = {width:.3g} is {width / spacing:.3g} particle spacings "
                f"(< {LAYER_SPACINGS:g}); use n >= {_needed_n(problem, width, LAYER_SPACINGS, nodes)} per axis"
            )
    elif c != 0:
        wavelength = 2 * np.pi * np.sqrt(a / c)
        if wavelength < WAVELENGTH_SPACINGS * spacing:
            out.append(
                f"oscillation under-resolved: wavelength 2 pi sqrt(|a/c|) = {wavelength:.3g} is {wavelength / spacing:.3g} "
                f"particle spacings (< {WAVELENGTH_SPACINGS:g}); use n >= "
                f"{_needed_n(problem, wavelength, WAVELENGTH_SPACINGS, nodes)} per axis"
            )
    if bmax != 0:
        width = abs(a) / bmax
        if width < LAYER_SPACINGS * spacing:
            out.append(
                f"convective layer under-resolved: width |a/b| = {width:.3g} is {width / spacing:.3g} particle spacings "
                f"(< {LAYER_SPACINGS:g}); use n >= {_needed_n(problem, width, LAYER_SPACINGS, nodes)} per axis"
            )
    return out


def _resonance_warning(problem: Problem) -> list[str]:
    """In 1D, a warning when c/a = k^2 > 0 lies within 1% of an eigenvalue of -d2/dx2 with the
    problem's boundary kinds (m pi/L for equal kinds, (m + 1/2) pi/L for mixed)."""
    coef = problem.coefficients
    if problem.dim != 1 or coef.c == 0 or coef.a * coef.c < 0 or np.any(coef.b != 0):
        return []
    k = np.sqrt(coef.c / coef.a)
    length = problem.bounds[0][1] - problem.bounds[0][0]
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


@dataclass(frozen=True)
class Placed:
    """The particles stage's product: the particle set and, with ghosts, their mirror images."""

    particles: ParticleSet
    ghosts: bc.Ghosts | None


def place_particles(p: Plan, given: ParticleSet | None = None) -> tuple[Placed, list[Record]]:
    """The particles stage: the layout of the method (or the `given` set), checked for
    coinciding particles, and the ghosts when the boundary treatment wants them."""
    m, dim = p.method, p.problem.dim
    if given is not None:
        ps = given
    elif p.region is not None:
        spacing = m.spacing if m.spacing is not None else p.spacing
        ps = geometry.generate_particles(p.region, spacing, layout=p.layout, seed=m.seed)
    else:
        ps = make_particles(p.problem.domain, m.n, nodes=p.nodes, layout=p.layout, jitter=m.jitter, seed=m.seed)
    dup = _duplicates(ps.points, ps.spacing)
    if dup.size:
        raise ValueError(
            f"particles: {dup.size} particle(s) coincide with another (first index {int(dup[0])}): "
            "remove duplicated particles; coinciding particles give identical rows and a singular system"
        )
    n = len(ps.points)
    details = {"count": n, "layout": p.layout, "nodes": p.nodes, "dim": dim, "spacing": ps.spacing}
    text = f"particles: {n} ({p.layout}, {p.nodes} nodes, {dim}D)"
    if ps.report:
        details.update({k: v for k, v in ps.report.items() if k != "layout"})
        text = f"particles: {n} ({ps.report['generator']}: {ps.report['boundary']} on the boundary, {dim}D)"
    records = [Record("particles", details, text)]
    ghosts = None
    if m.boundary == "ghost":
        ghosts = bc.mirror_ghosts(ps.points, p.problem.domain, p.problem.boundary, p.reach)
        records.append(Record("particles", {"ghosts": len(ghosts)}, f"ghosts: {len(ghosts)}"))
    return Placed(ps, ghosts), records


def _duplicates(points: np.ndarray, spacing: float) -> np.ndarray:
    """Indices of particles closer than 1e-9 spacings to an earlier one (sorted-order check)."""
    order = np.lexsort(points.T[::-1])
    p = points[order]
    close = np.all(np.abs(np.diff(p, axis=0)) <= 1e-9 * spacing, axis=1)
    return np.sort(order[1:][close])


def find_neighbours(p: Plan, placed: Placed) -> tuple[Assembly, list[Record]]:
    """The neighbours stage: the particles (and ghosts, as extra sources) checked once, and the
    pattern of every source within the kernel's reach of each particle."""
    ps, ghosts = placed.particles, placed.ghosts
    if ghosts is None:
        h = p.h if ps.spacings is None else p.method.h * ps.spacings
        asm = Assembly(ps.points, ps.volumes, p.kernel, h)
    else:
        sources = np.vstack([ps.points, ghosts.points])
        volumes = np.concatenate([ps.volumes, ps.volumes[ghosts.source]])
        asm = Assembly(ps.points, None, p.kernel, p.h, sources=sources, source_volumes=volumes)
    asm.find_neighbours()
    details = {
        "method": "cell list",
        "dim": asm.dim,
        "radius": asm.radius,
        "radius_over_h": p.kernel.support,
        "pairs": asm.pairs,
    }
    return asm, [Record("neighbours", details, f"neighbours: cell list, {asm.dim}D, radius {p.kernel.support:g} h")]


@dataclass(frozen=True)
class Operators:
    """The operators stage's product: the equation operator at the rows that carry it
    (``equations``; all rows with ghosts) and the Neumann rows' normal derivatives."""

    rows: bc.BoundaryRows | None
    equations: np.ndarray
    equation: object
    neumann: object | None


def assemble_operators(
    p: Plan, placed: Placed, asm: Assembly, t: float | None = None
) -> tuple[Operators, list[Record]]:
    """The operators stage: a lap u + b . grad u + c u at the equation rows, assembling only the
    non-zero terms, and the one-sided normal derivative at the Neumann rows (the boundary
    values at time `t`, for a time-dependent problem)."""
    ps, n = placed.particles, len(placed.particles.points)
    m = p.method
    rows = None
    equations = np.arange(n)
    if placed.ghosts is None:
        rows = bc.boundary_rows(ps.points, ps.boundary_nodes(p.problem.parts), p.problem.boundary, t)
        equations = rows.equations(n)
    subset = None if len(equations) == n else equations
    L, details = equation_operator(asm, p.problem.coefficients, m.form, m.degree, 0.1, rows=subset)
    if p.damping == "residual":
        spacing = p.spacing if ps.spacings is None else ps.spacings
        gamma = damping_strength(p.kernel, m.degree, m.h)
        S = residual_damping(ps.points, ps.volumes, p.kernel, m.h, m.degree, spacing, gamma=gamma)
        S = S[equations]
        if L.shape[1] > n:  # ghost columns: the damping acts on the particles alone
            S = sp.csr_array((S.data, S.indices, S.indptr), shape=(len(equations), L.shape[1]))
        L = sp.csr_array(L + p.problem.coefficients.a * S)
        details["damping"] = {"kind": "residual", "gamma": gamma}
    form = (
        f"corrected (degree {m.degree}) for {' + '.join(details['terms'])}"
        if m.form == "corrected"
        else _pairwise_text(details)
    )
    damped = f", residual damping (gamma {details['damping']['gamma']:.3g})" if "damping" in details else ""
    records = [
        Record(
            "operators",
            {**details, "rows": len(equations)},
            f"operator: {form}{damped}; kernel orders {details['kernel_orders']}",
        )
    ]
    N = None
    if rows is not None and len(rows.neumann):
        # the rows' own, wider support: a one-sided fit needs more neighbours than a centred one
        spacing = p.spacing if ps.spacings is None else ps.spacings[rows.neumann]
        rows_asm = Assembly(
            ps.points[rows.neumann], None, p.kernel, p.neumann_h * spacing, sources=ps.points, source_volumes=ps.volumes
        )
        try:
            N = bc.normal_derivative(rows_asm, np.arange(len(rows.neumann)), rows.normals, p.neumann_degree)
        except InsufficientNeighboursError as exc:  # name the particle, not the row among the Neumann rows
            particle = int(rows.neumann[exc.particle]) if exc.particle is not None else None
            raise InsufficientNeighboursError(
                f"Neumann row at particle {particle} ({ps.points[particle].tolist()}): {exc}; the rows use h = "
                f"{p.neumann_h:.3g} dx: raise h or lower the degree",
                particle,
            ) from None
        records.append(
            Record(
                "operators",
                {
                    "form": "normal derivative",
                    "degree": p.neumann_degree,
                    "h_over_dx": p.neumann_h,
                    "rows": len(rows.neumann),
                    "kernel_orders": [0],
                },
                f"operator: normal derivative (reproducing degree {p.neumann_degree}, h = {p.neumann_h:.3g} dx) at "
                f"{len(rows.neumann)} rows",
            )
        )
    return Operators(rows, equations, L, N), records


def _pairwise_text(details: dict) -> str:
    parts = [f"laplacian: {details['form']}"]
    if "grad" in details["terms"]:
        parts.append("gradient: plain")
    if "identity" in details["terms"]:
        parts.append("identity")
    return " + ".join(parts)


def apply_boundary(p: Plan, placed: Placed, ops: Operators) -> tuple[tuple[object, np.ndarray], list[Record]]:
    """The boundary stage: the system A u = b, from boundary rows or folded ghosts."""
    ps = placed.particles
    n = len(ps.points)
    rhs = evaluate(p.problem.rhs, ps.points, "rhs")
    if placed.ghosts is not None:
        A, shift = bc.fold_ghosts(ops.equation, placed.ghosts, n)
        details = {"treatment": "ghost", "ghosts": len(placed.ghosts)}
        return (A, rhs - shift), [Record("boundary", details, f"ghosts folded into the operator: {len(placed.ghosts)}")]
    rows = ops.rows
    A, b = bc.system(n, ops.equations, ops.equation, rows, ops.neumann, rhs)
    records = []
    if len(rows.dirichlet):
        records.append(
            Record(
                "boundary",
                {"kind": "dirichlet", "rows": len(rows.dirichlet)},
                f"boundary rows: {len(rows.dirichlet)} dirichlet",
            )
        )
    if len(rows.neumann):
        k = len(rows.neumann)
        details = {"kind": "neumann", "rows": k, "degree": p.neumann_degree}
        records.append(
            Record("boundary", details, f"boundary rows: {k} neumann (reproducing degree {p.neumann_degree})")
        )
    return (A, b), records


def _column_ordering(points: np.ndarray, radius: float, spacing: float) -> tuple[object, str]:
    """The sparse LU's column ordering from the particles (a function computing it when the
    sparse LU runs, for :func:`sphkit.solve`), and how to describe it.

    Row and column i of the system belong to particle i, coupled to particles within `radius`.
    1D: sorted particles make a band matrix (the band LU's, or the natural order's), else the
    sorting permutation. 2D/3D: nested dissection with separators `radius` either side of each
    cut (the reach of A^T A, which bounds the fill under partial pivoting); measured against
    COLAMD in docs/solve.md."""
    if points.shape[1] == 1:
        x = points[:, 0]
        if np.all(np.diff(x) >= 0):
            return "natural", "natural ordering (sorted particles)"
        return (lambda: np.argsort(x, kind="stable")), "ordering by position"
    text = f"nested dissection ordering (separators {radius / spacing:.3g} dx either side of each cut)"
    return (lambda: nested_dissection(points, radius)), text


SINGULAR_ADVICE = (
    "check that h >= 1 particle spacing, that no two particles coincide, that a Neumann-only problem has a "
    "Dirichlet side, and that c is not an eigenvalue (resonance)"
)


def solve_system(p: Plan, placed: Placed, system) -> tuple[tuple[object, list[str]], list[Record]]:
    """The solve stage: the rows equilibrated (each row's largest entry 1: boundary rows ~1 and
    equation rows ~a/dx^2 otherwise make the condition grow with 1/dx^2, e.g. 1e22 on a 1e-8
    domain) and the linear solve, by the method ``auto`` chooses unless the method names one;
    singular systems raise :class:`sphkit.SingularSystemError` and unconverged iterative solves
    :class:`sphkit.ConvergenceError`, saying what to change; ill-conditioned ones add a warning."""
    A, b = system
    m, ps = p.method, placed.particles
    ordering, ordering_text = _column_ordering(ps.points, p.reach, ps.spacing)
    try:
        sol = linear_solve(
            A, b, method=m.solver, ordering=ordering, equilibrate=True, preconditioner=m.preconditioner, rtol=m.rtol
        )
    except SingularSystemError as exc:
        raise SingularSystemError(f"{exc}; {SINGULAR_ADVICE}") from None
    details = {
        "method": sol.method,
        "chosen_by": "auto" if m.solver == "auto" else "method.solver",
        "equilibrated": True,
        "backward_error": sol.backward_error,
        "times": sol.times,
    }
    warnings = [sol.fallback] if sol.fallback_kind == "failed" else []
    if sol.method in KRYLOV_METHODS:
        details.update(
            preconditioner=sol.preconditioner,
            levels=sol.levels,
            smoother=sol.smoother,
            escalated_after=sol.escalated_after,
            iterations=sol.iterations,
            rtol=m.rtol,
            relative_residual=sol.relative_residual,
        )
        smoothing = ""
        if sol.levels:
            smoothing = f" ({sol.levels} levels, {sol.smoother.replace('_', '-')} smoothing"
            if sol.escalated_after is not None:
                smoothing += f" from iteration {sol.escalated_after}, Gauss-Seidel before"
            smoothing += ")"
        text = (
            f"iterative: {sol.method}, preconditioner {sol.preconditioner}{smoothing}"
            + f", {sol.iterations} iterations to relative residual {sol.relative_residual:.1e}"
        )
        return (sol, warnings), [Record("solve", details, text)]
    if sol.fallback:
        details.update(fallback=sol.fallback, fallback_kind=sol.fallback_kind)
    details.update(ordering=sol.ordering, condition=sol.condition)
    if sol.condition > CONDITION_WARNING:
        warnings.append(
            f"ill-conditioned system (1-norm condition estimate {sol.condition:.2e} > {CONDITION_WARNING:.0e}): results may "
            "carry rounding error of about condition x 1e-16; use fewer particles, h of 1.2-2 dx, the corrected form, or a "
            "domain scaled to order 1"
        )
    text = f"factorisation: {sol.method}" + (f", {ordering_text}" if sol.ordering else "")
    return (sol, warnings), [Record("solve", details, text)]


def norms(values: np.ndarray, volumes: np.ndarray) -> tuple[float, float]:
    """The max and the volume-weighted l2 norm of `values`, without overflow in the squares."""
    size = np.abs(values)
    largest = float(size.max())
    if not (largest > 0 and np.isfinite(largest)):
        return largest, largest
    return largest, largest * float(np.sqrt(np.sum(volumes * (size / largest) ** 2) / np.sum(volumes)))


def errors_against(u: np.ndarray, exact: np.ndarray | None, volumes: np.ndarray) -> dict:
    """The absolute ``max`` error and the volume-weighted ``l2`` error of `u` (empty without
    an exact solution)."""
    if exact is None:
        return {}
    largest, l2 = norms(u - exact, volumes)
    return {"max": largest, "l2": l2}


def solve_bvp(
    problem: Problem, method: Method, *, particles: ParticleSet | None = None, estimate="auto", tolerance=None
) -> BvpResult:
    """Discretise and solve `problem` with `method`: the stages of the module docs, in order.

    `particles` replaces the layout of `method` with a prepared :class:`ParticleSet` (its nodes
    must match the boundary treatment: wall nodes for "rows", cell centres for "ghost").
    ``estimate`` adds the a posteriori error estimate (:mod:`sphkit.estimate`: ``errors``
    gains ``estimate`` and ``estimate_l2``, and ``effectivity`` with an exact solution): True,
    False, or "auto", on when the problem has no exact solution. ``tolerance`` (a max error)
    lets sphkit choose n, h and degree instead (:func:`sphkit.adapt.solve_to_tolerance`;
    `method` then gives the kernel, layout and the rest).
    Raises ``ValueError`` for bad input or coinciding particles,
    :class:`sphkit.InsufficientNeighboursError` when a particle's neighbours cannot carry the
    operator and :class:`sphkit.SingularSystemError` when the system cannot be solved; warnings
    (under-resolved layers, h below the spacing, ill-conditioning) are returned in ``warnings``
    and say what to change."""
    if tolerance is not None:
        from .adapt import solve_to_tolerance

        if particles is not None:
            raise ValueError("tolerance chooses the particles: give tolerance or particles, not both")
        return solve_to_tolerance(problem, tolerance, method)
    if estimate not in (True, False, "auto"):
        raise ValueError(f"estimate must be True, False or 'auto', got {estimate!r}")
    run = Run()
    p = run.stage("plan", plan, problem, method, particles)
    placed = run.stage("particles", place_particles, p, particles)
    asm = run.stage("neighbours", find_neighbours, p, placed)
    ops = run.stage("operators", assemble_operators, p, placed, asm)
    system = run.stage("boundary", apply_boundary, p, placed, ops)
    sol, solve_warnings = run.stage("solve", solve_system, p, placed, system)
    ps = placed.particles
    exact = evaluate(problem.exact, ps.points, "exact") if problem.exact is not None else None
    errors = errors_against(sol.u, exact, ps.volumes)
    warnings = [*p.warnings, *solve_warnings]
    reference = None
    if estimate is True or (estimate == "auto" and exact is None):

        def again(prob, m, given):
            return solve_bvp(prob, m, particles=given, estimate=False)

        entries, estimate_warnings, reference = run.stage(
            "estimate", _estimate.estimate_stage, problem, method, p.kernel, ps, sol.u, again
        )
        errors.update(entries)
        if exact is not None:
            errors["effectivity"] = entries["estimate"] / errors["max"] if errors["max"] > 0 else math.inf
        warnings += estimate_warnings
    times = run.finish()
    return BvpResult(
        points=ps.points,
        u=sol.u,
        exact=exact,
        errors=errors,
        times=times,
        backward_error=sol.backward_error,
        condition=sol.condition,
        warnings=warnings,
        built=run.built,
        n_unknowns=len(ps.points),
        method=sol.method,
        iterations=sol.iterations,
        particles=ps,
        reference=reference,
    )
