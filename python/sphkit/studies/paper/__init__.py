"""`sphkit paper`: reproduce Chen & Yuan's Table 1 and figures, and measure error against run time.

See :func:`run_paper`. Every number in the report comes from a run of this package; the paper's
own numbers are printed beside ours for comparison, never used as inputs.
"""

from .run import run_paper

__all__ = ["run_paper"]
