"""A study's failed solve, recorded as a row of its table instead of stopping the study."""

from __future__ import annotations

import math

from ..errors import SphkitError

#: what a study's solve may raise and record as a failed row: bad input or settings, sphkit's
#: own errors (singular, unconverged, too few neighbours), a request too large, an overflow
FAILURES: tuple[type[BaseException], ...] = (ValueError, SphkitError, MemoryError, ArithmeticError)


def failed_row(row: dict, exc: BaseException, *missing: str) -> dict:
    """`row` as a failed solve: ``status`` "error", the exception as its ``message``, and NaN
    for each of the `missing` measurements."""
    return {**row, **dict.fromkeys(missing, math.nan), "status": "error", "message": f"{type(exc).__name__}: {exc}"}
