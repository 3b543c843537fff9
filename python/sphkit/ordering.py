"""Fill-reducing column orderings from particle positions, for :func:`sphkit.solve`.

:func:`nested_dissection` bisects the particles recursively across the widest axis of their
box at the median coordinate; the particles within ``radius`` of each cut form its separator and
are eliminated after both halves. Eliminating separators last keeps the fill of each half to
itself: in 2D the LU factors then hold ``O(N log N)`` entries, against the ``N^1.5`` measured
with COLAMD on the particle operators (``docs/solve.md``).
"""

from __future__ import annotations

import numpy as np

from . import _native
from ._validate import particles, positive_scalar


def nested_dissection(points, radius) -> np.ndarray:
    """The nested-dissection elimination order of ``points`` as an int64 permutation.

    ``points`` has shape (N,) or (N, d) with d = 1, 2 or 3; ``radius`` is the distance within
    which two particles are coupled in the matrix (the kernel's support, ``kernel.support * h``).
    Each separator is the slab within ``radius`` of a cut, ``2 radius`` wide, which separates
    the pattern of ``A^T A`` (couplings up to ``2 radius``) whose fill an LU with partial pivoting
    follows. Sets of at most 64 particles, or boxes thinner than their separator, keep their
    natural order. The result depends only on the input (not on the thread count).

    Pass it as ``ordering=`` to :func:`sphkit.solve` or :func:`sphkit.factorise` for a matrix
    whose row and column ``i`` belong to particle ``i``. Raises ValueError naming ``points``
    (wrong shape, NaN or inf) or ``radius`` (not finite and > 0), TypeError for non-real input.
    """
    return _native.nested_dissection(particles(points), positive_scalar(radius, "radius"))
