"""Time integrators for the semi-discrete system of :mod:`sphkit.evolution`, and their stability regions.

The system is ``du_E/dt = (S u)_E + f_E(t)`` at the equation rows E, with the boundary rows
``(S u)_B = g(t)`` holding at every time (a differential-algebraic system of index 1). The
explicit integrators advance the equation rows and then set the boundary values from the
boundary rows at each stage's time; the implicit ones solve one system per step whose
equation rows are ``u_E - gamma dt (S u)_E`` and whose boundary rows are ``(S u)_B = g``,
factorised once while dt is fixed.

==================  ==========  =====  ======================================================
name                kind        order  stability
==================  ==========  =====  ======================================================
``forward_euler``   explicit    1      ``|1 + z| <= 1``
``ssp_rk3``         explicit    3      ``|1 + z + z^2/2 + z^3/6| <= 1`` (Shu & Osher 1988)
``rk4``             explicit    4      ``|1 + z + ... + z^4/24| <= 1`` (classical Runge-Kutta)
``backward_euler``  implicit    1      A-stable and L-stable: damps stiff modes
``crank_nicolson``  implicit    2      A-stable, not L-stable: stiff modes oscillate undamped
``bdf2``            implicit    2      A-stable and L-stable; first step backward Euler
==================  ==========  =====  ======================================================

``z = dt lambda`` for an eigenvalue lambda of the semi-discrete operator (:func:`sphkit.spectrum`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Integrator:
    """One integrator: its ``name``, ``order``, whether it is ``implicit``, and for explicit
    ones the coefficients of its stability polynomial R(z) (increasing powers)."""

    name: str
    order: int
    implicit: bool
    polynomial: tuple[float, ...] = ()

    def amplification(self, z) -> np.ndarray:
        """The amplification factor R(z) of one step on the mode with ``z = dt lambda``."""
        z = np.asarray(z, dtype=complex)
        if self.name == "backward_euler":
            return 1 / (1 - z)
        if self.name == "crank_nicolson":
            return (1 + z / 2) / (1 - z / 2)
        if self.name == "bdf2":  # the larger root r of (3/2 - z) r^2 - 2 r + 1/2 = 0
            root = np.sqrt(1 + 2 * z)
            plus, minus = (2 + root) / (3 - 2 * z), (2 - root) / (3 - 2 * z)
            return np.where(np.abs(plus) >= np.abs(minus), plus, minus)
        return np.polyval(self.polynomial[::-1], z)

    def largest_dt(self, eigenvalue: complex) -> float:
        """The largest dt for which every step 0 < s <= dt keeps ``|R(s lambda)| <= 1``: inf for
        the A-stable implicit integrators (and for lambda = 0), 0 when no step is stable."""
        lam = complex(eigenvalue)
        if self.implicit or lam == 0:
            return float("inf")
        # with s = t / |lam|, |R(t mu)|^2 - 1 (mu = lam / |lam|) is a real polynomial in t with
        # coefficients of order 1 and a root at 0; the ones below round-off are zeros (the order
        # conditions cancel them exactly)
        mu = lam / abs(lam)
        a = np.array([c * mu**k for k, c in enumerate(self.polynomial)])
        p = np.convolve(a, np.conj(a)).real
        p[0] -= 1.0
        p[np.abs(p) < 1e-12] = 0.0
        low = np.flatnonzero(p)
        if low.size == 0:
            return float("inf")
        p = np.trim_zeros(p[low[0] :], "b")  # divided by the root at 0 (and its multiplicity)
        if p[0] > 0:  # |R| grows from 1 for small steps: no step is stable
            return 0.0
        roots = np.roots(p[::-1]) if p.size > 1 else np.empty(0)
        positive = roots[(np.abs(roots.imag) <= 1e-9 * np.maximum(np.abs(roots), 1)) & (roots.real > 0)].real
        return float(positive.min() / abs(lam)) if positive.size else float("inf")


INTEGRATORS: dict[str, Integrator] = {
    i.name: i
    for i in (
        Integrator("forward_euler", 1, False, (1.0, 1.0)),
        Integrator("ssp_rk3", 3, False, (1.0, 1.0, 1 / 2, 1 / 6)),
        Integrator("rk4", 4, False, (1.0, 1.0, 1 / 2, 1 / 6, 1 / 24)),
        Integrator("backward_euler", 1, True),
        Integrator("crank_nicolson", 2, True),
        Integrator("bdf2", 2, True),
    )
}
EXPLICIT: tuple[str, ...] = tuple(n for n, i in INTEGRATORS.items() if not i.implicit)
IMPLICIT: tuple[str, ...] = tuple(n for n, i in INTEGRATORS.items() if i.implicit)


def integrator(name: str) -> Integrator:
    """The integrator called `name` (one of :data:`INTEGRATORS`)."""
    if name not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {list(INTEGRATORS)}, got {name!r}")
    return INTEGRATORS[name]
