"""SPH kernel functions W(r, h) and their first three radial derivatives.

Every kernel is ``W(r, h) = sigma * h**(-p) * f(r / h)`` with a dimensionless profile ``f``,
a constant ``sigma`` per dimension and ``p = dim`` (``p = 0`` only for ``w_eps`` with
``normalisation="paper"``). The numbers are computed in Rust, in parallel, with the GIL released;
Ctrl-C ends a long batch (KeyboardInterrupt) within a fraction of a second.

========================  ========  ==========  ===========================================
name                      support   smoothness  profile f(q), q = r/h
========================  ========  ==========  ===========================================
``gaussian``              3 (cut)   C^inf, cut  exp(-q^2); jumps by exp(-T^2) at the cut T
``cubic_bspline``         2         C^2         2/3 - q^2 + q^3/2 on [0,1), (2-q)^3/6 on [1,2)
``quintic_spline``        3         C^4         (3-q)^5 - 6(2-q)^5 + 15(1-q)^5 (truncated powers)
``wendland_c2``           2         C^2         (1-t)^4 (1+4t), t = q/2 (1D: (1-t)^3 (1+3t))
``wendland_c4``           2         C^4         (1-t)^6 (1+6t+35t^2/3) (1D: (1-t)^5 (1+5t+8t^2))
``wendland_c6``           2         C^6         (1-t)^8 (1+8t+25t^2+32t^3) (1D: (1-t)^7 (...))
``w_eps``                 1         jump        1/(1+q^2), zero for q > 1 (the paper's kernel)
``bump``                  2         C^inf       exp(-1/(1-t^2)), t = q/2
========================  ========  ==========  ===========================================

Constants: Gaussian pi^(-d/2) (the paper, Liu & Liu 2003); cubic B-spline 1, 15/(7 pi), 3/(2 pi)
(Monaghan & Lattanzio 1985, the paper with its R^3/2 typo mended; equal to PySPH's CubicSpline);
quintic 1/120, 7/(478 pi), 1/(120 pi) (Morris, Fox & Zhu 1997); Wendland from exact Beta
integrals (Dehnen & Aly 2012: 1D 5/8, 3/4, 55/64; 2D 7/(4 pi), 9/(4 pi), 39/(14 pi); 3D
21/(16 pi), 495/(256 pi), 1365/(512 pi)); w_eps 2/pi, 1/(pi ln 2), 1/(4 pi - pi^2) for unit mass
(the printed 4/pi gives mass 2 in 1D, see the paper's NOTES); bump 1/mass with the mass computed
once by tanh-sinh quadrature to double precision.

Only ``w_eps`` is discontinuous at its support edge (it drops from c/2 to 0); the cut Gaussian
jumps by exp(-9) ~ 1.2e-4 of its peak at T = 3. All others vanish there with the derivatives
their smoothness class promises.
"""

from __future__ import annotations

import functools
import math
import sys

import numpy as np

from . import _native
from ._validate import positive_scalar, real_array

KERNELS: tuple[str, ...] = tuple(_native.KERNEL_NAMES)

# natural logarithms of the smallest normal and the largest finite float64
_LOG_NORMAL_MIN = math.log(sys.float_info.min)
_LOG_FLOAT_MAX = math.log(sys.float_info.max)


class Kernel:
    """A kernel in a fixed dimension. Build one with :func:`sphkit.kernel`. Kernels pickle (a
    spawn pool can take them): they are rebuilt from their name, dimension and options."""

    __slots__ = ("_native", "_options")

    def __init__(self, native: _native.Kernel, options: dict | None = None):
        self._native = native
        self._options = dict(options or {})

    def __reduce__(self):
        return (functools.partial(kernel, **self._options), (self.name, self.dim))

    @property
    def name(self) -> str:
        """The kernel's name, one of :data:`sphkit.KERNELS`."""
        return self._native.name

    @property
    def dim(self) -> int:
        """Spatial dimension, 1, 2 or 3."""
        return self._native.dim

    @property
    def support(self) -> float:
        """Support radius in units of h: W(r, h) = 0 for r > support * h."""
        return self._native.support

    @property
    def sigma(self) -> float:
        """Dimensionless normalisation: W = sigma h**-h_power f(r/h)."""
        return self._native.sigma

    @property
    def h_power(self) -> int:
        """Power of h in the normalisation (dim, or 0 for w_eps as printed)."""
        return self._native.h_power

    @property
    def continuous_at_edge(self) -> bool:
        """Whether W is continuous (zero) at its support edge."""
        return self._native.continuous_at_edge

    @property
    def smoothness(self) -> int | None:
        """k such that W is C^k on R^dim; None for C-infinity inside the support."""
        return self._native.smoothness

    def __repr__(self) -> str:
        return f"sphkit.kernel({self.name!r}, dim={self.dim})"

    def _h(self, h, order: int) -> float:
        """``h`` checked, and checked to give representable values: the order-``order``
        derivative scales like sigma / h^(h_power + order), which overflows for tiny h (a
        subnormal h gave 0.0, a small one inf) and underflows for huge h (every value 0)."""
        h = positive_scalar(h, "h")
        log_scale = math.log(self.sigma) - (self.h_power + order) * math.log(h)
        if not _LOG_NORMAL_MIN < log_scale < _LOG_FLOAT_MAX:
            raise ValueError(
                f"h = {h:g}: the kernel's values (scale sigma / h^{self.h_power + order} = e^{log_scale:.0f}) are not "
                "representable in float64; rescale the lengths of the problem (to order 1, say)"
            )
        return h

    def _eval(self, r, h, order: int):
        shape = np.shape(r)
        arr = real_array(r, "r").reshape(-1)
        h = self._h(h, order)
        out = np.empty(arr.size)  # numpy allocates: a MemoryError if it cannot
        self._native.eval(arr, h, order, out)
        return out.reshape(shape) if shape else float(out[0])

    def w(self, r, h):
        """W(r, h) at distances ``r >= 0`` (any shape; a scalar gives a float)."""
        return self._eval(r, h, 0)

    def dw(self, r, h):
        """dW/dr at distances ``r`` (analytic)."""
        return self._eval(r, h, 1)

    def d2w(self, r, h):
        """d^2W/dr^2 at distances ``r`` (analytic)."""
        return self._eval(r, h, 2)

    def d3w(self, r, h):
        """d^3W/dr^3 at distances ``r`` (analytic)."""
        return self._eval(r, h, 3)

    def derivative(self, r, h, order: int):
        """d^order W / dr^order for ``order`` in 0..3."""
        if isinstance(order, bool) or not isinstance(order, int | np.integer) or not 0 <= order <= 3:
            raise ValueError(f"order must be an integer in 0..3, got {order!r}")
        return self._eval(r, h, int(order))

    def gradient(self, dx, h):
        """grad W = W'(r) dx / r for displacement vectors ``dx`` of shape (N, dim) (or (N,) in 1D)."""
        arr = real_array(dx, "dx")
        flat = self.dim == 1 and arr.ndim == 1
        if flat:
            arr = arr.reshape(-1, 1)
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise ValueError(f"dx must have shape (N, {self.dim}), got {arr.shape}")
        h = self._h(h, 1)
        out = np.empty(arr.shape)
        self._native.gradient(np.ascontiguousarray(arr), h, out)
        return out.reshape(-1) if flat else out


def kernel(name: str, dim: int = 1, **options) -> Kernel:
    """Build the kernel ``name`` in ``dim`` dimensions.

    Options: ``truncation`` (float, default 3) and ``renormalise`` (bool) for ``gaussian``;
    ``normalisation`` ("unit", default, or "paper") for ``w_eps``. Unknown names, dimensions
    other than 1, 2, 3 and options that do not apply raise ValueError; unknown option names
    raise TypeError.
    """
    if not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__}")
    if isinstance(dim, bool) or not isinstance(dim, int | np.integer):
        raise TypeError(f"dim must be an int, got {type(dim).__name__}")
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim}")
    allowed = {"truncation", "renormalise", "normalisation"}
    unknown = set(options) - allowed
    if unknown:
        raise TypeError(f"unknown kernel option(s) {sorted(unknown)}; known: {sorted(allowed)}")
    if "truncation" in options:
        options["truncation"] = positive_scalar(options["truncation"], "truncation")
    native = _native.Kernel(name, int(dim), **options)
    if not (math.isfinite(native.sigma) and native.sigma > 0):
        # the renormalised Gaussian with a truncation so small that its mass underflows
        raise ValueError(
            f"the {name} kernel's normalisation with options {options} is {native.sigma:g}, not a positive number: "
            "use a larger truncation (the default is 3)"
        )
    return Kernel(native, options)
