"""Independent reference profiles in mpmath, written from the formulas in the literature.

Nothing here calls sphkit: the tests compare sphkit against these.
"""

import mpmath as mp

mp.mp.dps = 40


def _tp(a, q, n):
    return (a - q) ** n if q < a else mp.mpf(0)


def _wendland(dim, k):
    if dim == 1:
        return {1: (3, [1, 3]), 2: (5, [1, 5, 8]), 3: (7, [1, 7, 19, 21])}[k]
    return {1: (4, [1, 4]), 2: (6, [1, 6, mp.mpf(35) / 3]), 3: (8, [1, 8, 25, 32])}[k]


def profile(name, dim):
    """(f(q) as an mpmath function, support, breakpoints) for the unnormalised profile."""
    if name == "gaussian":
        return (lambda q: mp.exp(-q * q)), 3, []
    if name == "cubic_bspline":
        return (lambda q: (_tp(2, q, 3) - 4 * _tp(1, q, 3)) / 6), 2, [1]
    if name == "quintic_spline":
        return (lambda q: _tp(3, q, 5) - 6 * _tp(2, q, 5) + 15 * _tp(1, q, 5)), 3, [1, 2]
    if name.startswith("wendland_c"):
        power, poly = _wendland(dim, int(name[-1]) // 2)

        def f(q):
            t = q / 2
            return (1 - t) ** power * sum(c * t**i for i, c in enumerate(poly)) if t < 1 else mp.mpf(0)

        return f, 2, []
    if name == "w_eps":
        return (lambda q: 1 / (1 + q * q)), 1, []
    if name == "bump":
        return (lambda q: mp.exp(-1 / (1 - (q / 2) ** 2)) if q < 2 else mp.mpf(0)), 2, []
    raise KeyError(name)


SPHERE = {1: 2, 2: 2 * mp.pi, 3: 4 * mp.pi}


def mass(name, dim):
    """Mass of the unnormalised profile over R^dim (h = 1), to 30+ digits."""
    f, support, breaks = profile(name, dim)
    pts = [0, *breaks, support]
    return SPHERE[dim] * mp.quad(lambda q: q ** (dim - 1) * f(q), pts)
