"""CSV and Markdown tables from lists of dicts."""

from __future__ import annotations

import csv
from pathlib import Path


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}" if v == v else "nan"
    return "" if v is None else str(v)


def write_csv(rows: list[dict], path: Path) -> Path:
    """Write `rows` (dicts with the same keys) as CSV."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def markdown(rows: list[dict], floatfmt=_fmt) -> str:
    """`rows` as a GitHub Markdown table."""
    keys = list(rows[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(floatfmt(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n"
