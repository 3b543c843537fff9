"""Matplotlib set-up shared by every figure: a headless backend and one save routine."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def save(fig, path: Path) -> Path:
    """Write `fig` as a PNG at `path` and close it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def figure(rows: int = 1, cols: int = 1, **kw):
    return plt.subplots(rows, cols, **kw)
