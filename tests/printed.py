"""Checks that a Markdown report prints for a reader: no raw floats, no bare NaN."""

from __future__ import annotations

import re

#: a number in a Markdown table cell
NUMBER = re.compile(r"^-?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?$")


def significant_figures(cell: str) -> int:
    """The significant figures of a printed decimal number (0 for an integer: not a measurement)."""
    mantissa = cell.lstrip("-").partition("e")[0]
    if "." not in mantissa and "e" not in cell:
        return 0
    return len(mantissa.replace(".", "").lstrip("0"))


def cells(markdown: str) -> list[str]:
    """The body cells of the Markdown tables in `markdown`."""
    lines = markdown.splitlines()
    header = {k - 1 for k, line in enumerate(lines) if line.startswith("|---")}
    body = [
        line for k, line in enumerate(lines) if line.startswith("|") and k not in header and not line.startswith("|---")
    ]
    return [c.strip() for line in body for c in line.strip("|").split("|")]


def assert_printed_for_a_reader(markdown: str) -> None:
    for cell in cells(markdown):
        assert cell.lower() not in ("nan", "none", "inf"), markdown
        if NUMBER.match(cell):
            assert significant_figures(cell) <= 3, (cell, markdown)
