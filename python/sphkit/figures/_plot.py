"""Matplotlib set-up shared by every figure: a headless backend, one save routine and a caption."""

from __future__ import annotations

import textwrap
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


def caption(fig, text: str, width: int = 130, y: float = -0.01, fontsize: float = 7.5):
    """A caption under the figure (left-aligned, wrapped at `width` characters per paragraph;
    ``save`` widens the canvas to hold it): what the figure shows, so it reads without the report."""
    lines = "\n".join(textwrap.fill(p, width) for p in text.split("\n"))
    return fig.text(0.01, y, lines, ha="left", va="top", fontsize=fontsize, color="0.2")
