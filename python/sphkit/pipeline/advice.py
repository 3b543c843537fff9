"""The warnings a plan gives before anything is built: each says what is wrong and what to
change."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import InsufficientNeighboursError
from ..symbol import lattice_symbol
from .problem import Problem

if TYPE_CHECKING:
    from .plan import Plan

#: a boundary or interior layer narrower than this many particle spacings is under-resolved
LAYER_SPACINGS = 2.0
#: an oscillatory solution with fewer particles than this per wavelength is under-resolved
WAVELENGTH_SPACINGS = 8.0


def plan_warnings(p: Plan, lengths: list[float], steady: bool = True) -> list[str]:
    """What the plan alone says is wrong: a kernel too narrow or too wide, layers and waves the
    spacing cannot resolve, a resonance, a solution unique only up to a constant, a growing
    mode left undamped, an inconsistent form."""
    m, prob, k = p.method, p.problem, p.kernel
    out = []
    if k.support * p.hdx < 2.0:
        out.append(
            f"the kernel reaches {k.support * p.hdx:.3g} particle spacings (hdx = {p.hdx:g}): fewer than 2 "
            "neighbours a side; expect an inaccurate or singular operator: increase hdx"
        )
    out += scale_warnings(prob, p.spacing, p.nodes)
    if steady:
        out += resonance_warning(prob)
        out += null_space_warning(prob)
    if p.hdx > 8.0:
        out.append(
            f"hdx = {p.hdx:g} is a wide kernel: the smoothing error grows like h^2 (Brookshaw reaches O(1) errors by "
            "16 dx) and the corrected moment matrices lose conditioning; use hdx of 1.2-4"
        )
    shortest = min(lengths)
    if p.reach > 0.5 * shortest:
        out.append(
            f"the kernel reaches {p.reach / shortest:.2g} of the domain's shortest side (hdx = {p.hdx:g}, "
            f"support {k.support:g} h): the operator smooths over the whole problem; use hdx of 1.2-4 or more particles"
        )
    # an undamped operator with a growing mode, where the method asked for none ("auto" leaves
    # undamped only what the damping study found it does not change)
    if m.form == "corrected" and m.damping == "none" and prob.coefficients.a != 0:
        try:
            sym = lattice_symbol(k, m.degree, p.hdx)
        except InsufficientNeighboursError:  # the operators stage says so, with the h to try
            sym = None
        if sym is not None and not sym.stable:
            where = ", ".join(f"{t / np.pi:.2g} pi" for t in sym.at)
            out.append(
                f"the {m.kernel} Laplacian of degree {m.degree} at hdx = {p.hdx:g} amplifies a mode: its lattice symbol is "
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


def needed_n(problem: Problem, width: float, per_width: float, nodes: str) -> int:
    """Particles per axis whose spacing puts `per_width` spacings across `width` on every axis."""
    longest = max(hi - lo for lo, hi in problem.bounds)
    cells = int(np.ceil(per_width * longest / width))
    return cells + 1 if nodes == "boundary" else cells


def scale_warnings(problem: Problem, spacing: float, nodes: str) -> list[str]:
    """Warnings for layers or waves the particle spacing cannot resolve.

    In ``a u'' + b u' + c u`` the length scales are ``sqrt(|a/c|)`` (a boundary layer when
    ``a c < 0``, a wave of length ``2 pi sqrt(|a/c|)`` when ``a c > 0``) and ``|a/b|`` (a
    convective layer)."""
    out = []
    coef = problem.coefficients
    a, c = coef.a, coef.c
    bmax = float(np.max(np.abs(coef.b)))
    if c != 0 and a * c < 0:
        width = np.sqrt(-a / c)
        if width < LAYER_SPACINGS * spacing:
            out.append(
                f"boundary layer under-resolved: width sqrt(|a/c|) = {width:.3g} is {width / spacing:.3g} particle spacings "
                f"(< {LAYER_SPACINGS:g}); use n >= {needed_n(problem, width, LAYER_SPACINGS, nodes)} per axis"
            )
    elif c != 0:
        wavelength = 2 * np.pi * np.sqrt(a / c)
        if wavelength < WAVELENGTH_SPACINGS * spacing:
            out.append(
                f"oscillation under-resolved: wavelength 2 pi sqrt(|a/c|) = {wavelength:.3g} is {wavelength / spacing:.3g} "
                f"particle spacings (< {WAVELENGTH_SPACINGS:g}); use n >= "
                f"{needed_n(problem, wavelength, WAVELENGTH_SPACINGS, nodes)} per axis"
            )
    if bmax != 0:
        width = abs(a) / bmax
        if width < LAYER_SPACINGS * spacing:
            out.append(
                f"convective layer under-resolved: width |a/b| = {width:.3g} is {width / spacing:.3g} particle spacings "
                f"(< {LAYER_SPACINGS:g}); use n >= {needed_n(problem, width, LAYER_SPACINGS, nodes)} per axis"
            )
    return out


def null_space_warning(problem: Problem) -> list[str]:
    """A warning when every part of the boundary is Neumann and c = 0: constants solve the
    homogeneous problem, so a steady solution is unique only up to one (and exists only when
    the data are compatible), and the solver returns whichever constant it reaches."""
    if problem.coefficients.c != 0 or any(cond.kind != "neumann" for cond in problem.boundary.values()):
        return []
    return [
        "every boundary part is Neumann and c = 0 (a pure Neumann problem): the solution is unique only up to a "
        "constant (and exists only when the rhs and the fluxes are compatible), and the solve returns whichever "
        "constant the solver reaches; to pin it, make a part of the boundary Dirichlet, or use c != 0"
    ]


def resonance_warning(problem: Problem) -> list[str]:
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
