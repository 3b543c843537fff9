"""The plan stage: everything a solve decides before it builds anything.

The plan resolves the method against the problem: the kernel, the spacing and h (``hdx`` times
each particle's spacing), the layout, the boundary treatment, the Neumann rows' degree and h,
the damping, and the warnings that follow from these alone. It also lists every neighbour
search the solve will make (:class:`NeighbourRequest`): the equation rows', the Neumann rows'
and the damping fits'. The neighbours stage runs exactly these, and nothing after it searches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .. import geometry
from .. import kernels as _kernels
from ..damping import WIDEN, WIDENINGS, fit_radius
from ..errors import InsufficientNeighboursError
from ..particles import ParticleSet
from ..symbol import lattice_symbol
from .advice import plan_warnings
from .method import Method, default_hdx
from .problem import Problem
from .run import Record
from .surrogate import SURROGATE_HDX, planned_reason

#: particles per axis on a box when the method gives neither n nor spacing
DEFAULT_N = 100
#: a one-sided row's half-ball holds about this many times its monomials (2D/3D)
ONE_SIDED_OVERSAMPLING = 2.0
#: a fit whose reach holds fewer lattice neighbours than this many times its monomials is narrow:
#: on irregular particles some of its rows find too few neighbours in some direction
NARROW_FIT_OVERSAMPLING = 3.0
#: an equation row of a narrow fit whose diagonal holds less than this fraction of the median
#: row's share of its l1 norm is weak; it is refitted at WEAK_ROW_WIDEN times its h, at most
#: WEAK_ROW_WIDENINGS times (:func:`sphkit.pipeline.operators.assemble_operators`)
WEAK_ROW_SHARE = 0.5
WEAK_ROW_WIDEN = 1.15
WEAK_ROW_WIDENINGS = 2


@dataclass(frozen=True)
class NeighbourRequest:
    """One neighbour search a solve makes: for ``rows`` ("all" particles or the "neumann" rows)
    every source within ``reach_dx`` of each row's own spacing (with ``ghosts`` among the
    sources where the treatment has them). ``needed`` (damping fits) is the number of
    neighbours a row must hold: a row with fewer widens its reach by ``widen``, up to
    ``widenings`` times; the search then keeps a further ``widen`` of slack, for a fit whose
    neighbours are too few in one direction. Without ``needed``, ``widenings`` are those of the
    equation rows the operators stage finds weak (a narrow fit's: :func:`narrow_fit`)."""

    purpose: str
    rows: str
    reach_dx: float
    ghosts: bool = False
    needed: int = 0
    widen: float = 1.0
    widenings: int = 0

    def describe(self) -> str:
        """A short phrase: what the search is for, and its reach."""
        where = "every particle" if self.rows == "all" else f"the {self.rows} rows"
        if self.needed:
            grow = f", widened by {self.widen:g} where fewer than {self.needed} are found"
        elif self.widenings:
            grow = f", widened by {self.widen:g} (at most {self.widenings} times) at weak rows"
        else:
            grow = ""
        return f"{self.purpose}: {where} within {self.reach_dx:.3g} spacings{grow}"


@dataclass(frozen=True)
class Plan:
    """What a problem and method need, decided before anything is built."""

    problem: Problem
    method: Method
    kernel: _kernels.Kernel
    #: the particle spacing dx (a length: the largest where it varies)
    spacing: float
    #: h in spacings, resolved (the method's, or its default for the degree)
    hdx: float
    #: "boundary" (particles on the walls: boundary rows) or "cell" (cell centres: ghosts)
    nodes: str
    #: the degree of the Neumann rows' normal derivative (None without Neumann rows)
    neumann_degree: int | None
    #: the Neumann rows' h in spacings (None without them): at least the method's, and wide
    #: enough for their one-sided fit (:func:`one_sided_hdx`)
    neumann_hdx: float | None
    #: "residual" or "none": the damping the equation rows get, "auto" resolved
    damping: str
    #: the layout, "auto" resolved; and the domain particles are generated on (None for the
    #: box layouts and given particles)
    layout: str = "lattice"
    region: geometry.Domain | None = None
    #: every neighbour search of the solve, in the order the neighbours stage runs them
    requests: tuple[NeighbourRequest, ...] = ()
    warnings: tuple[str, ...] = field(default=())
    #: whether the Neumann rows carry the equation closed by the condition through a ghost
    #: point (steady solves with the corrected form: :func:`sphkit.boundary.closed_neumann_rows`)
    #: or the one-sided normal derivative alone
    neumann_closed: bool = False

    @property
    def h(self) -> float:
        """The smoothing length at the spacing ``spacing`` (a length: hdx times it)."""
        return self.hdx * self.spacing

    @property
    def reach(self) -> float:
        """The kernel's reach at ``spacing``: kernel.support times h (a length)."""
        return self.kernel.support * self.h

    def request(self, purpose: str) -> NeighbourRequest | None:
        """The request for `purpose` ("equations", "neumann", "damping"), if the plan makes it."""
        return next((r for r in self.requests if r.purpose == purpose), None)


def plan(
    problem: Problem, method: Method, given: ParticleSet | None = None, *, steady: bool = True
) -> tuple[Plan, list[Record]]:
    """The plan stage: the kernel, the spacing and h, what the boundary needs, the neighbour
    searches, and the warnings the problem and method give before anything is built
    (``steady=False`` for a time-dependent problem: no resonance warning, which concerns steady
    solves, and damping wherever the form allows it)."""
    dim = problem.dim
    nodes = "boundary" if method.boundary == "rows" else "cell"
    lengths = [hi - lo for lo, hi in problem.bounds]
    layout, region = _layout(problem, method, given)
    n = DEFAULT_N if method.n is None else method.n
    if given is not None:
        if given.points.ndim != 2 or given.points.shape[1] != dim:
            raise ValueError(f"particles must be {dim}D points of shape (N, {dim}), got {given.points.shape}")
        spacing = given.spacing
    elif region is not None and method.spacing is not None:
        spacing_field, _ = geometry.spacing_field(method.spacing, dim)
        narrow = geometry.generate.refinements_of(method.spacing)
        smallest, spacing = geometry.spacing_range(region, spacing_field, narrow)
        if spacing > smallest * (1 + 1e-9) and method.form != "corrected":
            raise ValueError(
                f"spacing varies ({smallest:.3g} to {spacing:.3g}): h then varies with it, which needs "
                f"form 'corrected' (the {method.form} form takes one h for all particles)"
            )
    elif region is not None:
        spacing = max(lengths) / (n - 1)
    else:
        spacing = sum(lengths) / len(lengths) / (n - 1 if nodes == "boundary" else n)
    kernel = _kernels.kernel(method.kernel, dim, **method.kernel_options)
    hdx = method.resolved_hdx(kernel.support)
    # one-sided normal derivatives: the operator's own degree, or second order for the pairwise forms
    neumann = problem.has_neumann and nodes == "boundary"
    neumann_degree = (method.degree if method.form == "corrected" else 2) if neumann else None
    neumann_hdx = None if neumann_degree is None else max(hdx, one_sided_hdx(kernel.support, neumann_degree, dim))
    damping = _damping(method, kernel, problem, hdx, steady, layout)
    ghosts = method.boundary == "ghost"
    reach_dx = kernel.support * hdx
    box_lattice = layout == "lattice" and region is None
    if method.form == "corrected" and not ghosts and not box_lattice and narrow_fit(reach_dx, method.degree, dim):
        # weak rows widen (the operators stage; a box lattice's rows are all alike, none weak);
        # the halo of a distributed run counts it
        widen, widenings = WEAK_ROW_WIDEN, WEAK_ROW_WIDENINGS
    else:
        widen, widenings = 1.0, 0
    requests = [NeighbourRequest("equations", "all", reach_dx, ghosts=ghosts, widen=widen, widenings=widenings)]
    if neumann_hdx is not None:
        requests.append(NeighbourRequest("neumann", "neumann", kernel.support * neumann_hdx))
    if damping == "residual":
        needed = 2 * math.comb(method.degree + dim, dim)
        requests.append(NeighbourRequest("damping", "all", fit_radius(method.degree), False, needed, WIDEN, WIDENINGS))
    if steady and not planned_reason(method, dim, neumann):
        # the low-order surrogate a wide high-order system's multigrid may be built from
        requests.append(NeighbourRequest("surrogate", "all", kernel.support * SURROGATE_HDX))
    p = Plan(
        problem,
        method,
        kernel,
        spacing,
        hdx,
        nodes,
        neumann_degree,
        neumann_hdx,
        damping,
        layout,
        region,
        tuple(requests),
        neumann_closed=neumann and steady and method.form == "corrected",
    )
    p = replace(p, warnings=tuple(plan_warnings(p, lengths, steady)))
    m = method
    details = {
        "dim": dim,
        "domain": problem.geometry.describe()
        if problem.geometry is not None
        else {"shape": "box", "axes": problem.bounds},
        "layout": layout,
        "nodes": nodes,
        "n": None if given is not None or (region is not None and m.spacing is not None) else n,
        "kernel": m.kernel,
        "hdx": hdx,
        "h": p.h,
        "form": m.form,
        "degree": m.degree if m.form == "corrected" else None,
        "terms": problem.coefficients.terms(),
        "boundary": m.boundary,
        "neumann_degree": neumann_degree,
        "neumann_hdx": neumann_hdx,
        "neumann_closed": p.neumann_closed,
        "damping": damping,
        "solver": m.solver,
        "neighbour_requests": [r.describe() for r in requests],
    }
    form = m.form if m.form != "corrected" else f"corrected (degree {m.degree})"
    text = f"plan: {dim}D, {m.kernel} at hdx = {hdx:g}, {form}, boundary {m.boundary}, solver {m.solver}"
    return p, [Record("plan", details, text)]


def _damping(method: Method, kernel: _kernels.Kernel, problem: Problem, hdx: float, steady: bool, layout: str) -> str:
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
    try:
        stable = lattice_symbol(kernel, method.degree, hdx).stable
    except InsufficientNeighboursError:
        default = default_hdx(method.degree, kernel.support)
        raise InsufficientNeighboursError(
            f"degree {method.degree} at hdx = {hdx:g} leaves a particle of a lattice too few neighbours for its fit; "
            f"try hdx = {max(default, 1.5 * hdx):.3g}"
            + (" (the default for the degree)" if default > 1.5 * hdx else ""),
            None,
        ) from None
    if stable:
        return "none"
    return "residual" if problem.dim > 1 or problem.has_neumann or layout != "lattice" else "none"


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


def narrow_fit(reach_dx: float, degree: int, dim: int) -> bool:
    """Whether a fit of `degree` within `reach_dx` spacings is narrow: in 2D or 3D, fewer
    lattice neighbours in its reach than NARROW_FIT_OVERSAMPLING times its monomials (degree 3
    at h 1.3 in 2D: 21 for 10; at h 2, 50). 1D fits are intervals, never short of a direction."""
    if dim == 1:
        return False
    count = math.pi * reach_dx**2 if dim == 2 else 4 / 3 * math.pi * reach_dx**3
    return count < NARROW_FIT_OVERSAMPLING * math.comb(degree + dim, dim)


def one_sided_hdx(support: float, degree: int, dim: int) -> float:
    """h in spacings that gives a boundary row's one-sided fit of `degree` enough neighbours on a
    lattice: ONE_SIDED_OVERSAMPLING times the monomials in the half disc (2D) or half ball (3D),
    and one more than the monomials on one side in 1D (no geometry there to make the fit
    degenerate); and never fewer than degree + 1 layers of particles inward."""
    m = math.comb(degree + dim, dim)
    count = m + 1 if dim == 1 else ONE_SIDED_OVERSAMPLING * m
    radius = {1: count, 2: math.sqrt(2 * count / math.pi), 3: (3 * count / (2 * math.pi)) ** (1 / 3)}[dim]
    # and degree + 1 layers of particles along the normal, which a lattice needs for the normal's powers
    return max(radius, degree + 0.5) / support
