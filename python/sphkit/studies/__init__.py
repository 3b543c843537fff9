"""Studies built on the library: the paper's reproduction (:mod:`sphkit.studies.paper`,
``sphkit paper``), the stability battery (:mod:`sphkit.studies.stability`,
:mod:`sphkit.studies.stability_time`, ``sphkit stability``) and the error estimates' battery
(:mod:`sphkit.studies.effectivity`). Each runs many solves and records a failed one as a row
(:func:`failed_row`) rather than stopping."""

from .failures import failed_row

__all__ = ["failed_row"]
