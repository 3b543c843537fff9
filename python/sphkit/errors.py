"""sphkit's exceptions: every one derives from :class:`SphkitError`.

Bad input raises the built-in ``ValueError``/``TypeError`` (naming the argument) or one of the
classes below that also derive from ``ValueError``; a request too large for the machine raises
``MemoryError``. The Rust core raises these same classes (``sphkit._native`` maps its errors in
one place, ``src/python/errors.rs``).
"""

from __future__ import annotations


class SphkitError(Exception):
    """Base class of sphkit's own exceptions."""


class SingularSystemError(SphkitError):
    """A linear system is structurally or numerically singular: the message says what to change."""


class InsufficientNeighboursError(SphkitError, ValueError):
    """A particle has too few neighbours for the requested operator: increase h or lower the degree.

    ``particle`` is the index of the lowest such particle among the targets of the assembly
    (``None`` when the error is not about one particle).
    """

    def __init__(self, message: str, particle: int | None = None):
        super().__init__(message)
        self.particle = particle

    def __reduce__(self):
        return (type(self), (str(self), self.particle))


class ConvergenceError(SphkitError):
    """An iterative solve did not reach its tolerance: the message says what to change.

    ``iterations`` is the number of iterations taken and ``relative_residual`` the relative
    residual ``||b - A u|| / ||b||`` reached (NaN when unknown).
    """

    def __init__(self, message: str, iterations: int = 0, relative_residual: float = float("nan")):
        super().__init__(message)
        self.iterations = iterations
        self.relative_residual = relative_residual

    def __reduce__(self):
        return (type(self), (str(self), self.iterations, self.relative_residual))


class StabilityError(SphkitError):
    """A time integration would be, or became, unstable: an explicit step above the limit the
    operator's spectrum allows, or non-finite values during a run.

    ``limit`` is the largest stable step the spectrum gave (NaN when unknown).
    """

    def __init__(self, message: str, limit: float = float("nan")):
        super().__init__(message)
        self.limit = limit

    def __reduce__(self):
        return (type(self), (str(self), self.limit))


class SphkitWarning(UserWarning):
    """What a solve warns of (an under-resolved layer, an operator with a growing mode, an
    ill-conditioned system, an estimate that may be too low): each message says what to change.
    :func:`sphkit.solve_bvp` and :func:`sphkit.evolve` issue them through :mod:`warnings` and
    keep them in their result's ``warnings``."""
