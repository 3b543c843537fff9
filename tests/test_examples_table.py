"""The examples table of docs/scenes.md is the one scripts/examples_table.py generates from
examples/ (every example solved: about 2 s)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("examples_table", ROOT / "scripts" / "examples_table.py")
assert SPEC is not None and SPEC.loader is not None
examples_table = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(examples_table)

STEADY = {
    "title": "sine | 1D",
    "n": 250,
    "n_particles": 250,
    "kernel": "cubic_bspline",
    "laplacian": "corrected (degree 3)",
    "boundary": "ghost",
    "solver": "band_lu",
    "errors": {"max": 4.896787e-05, "l2": 3.698e-05},
}
TIMED = {
    **{k: v for k, v in STEADY.items() if k != "solver"},
    "title": "heat",
    "n": None,
    "n_particles": 6958,
    "integrator": "bdf2",
    "steps": 100,
    "t_end": 0.5,
    "errors": {"max": 9.08e-07, "l2": 0.0123},
}


def test_rows_are_formatted_from_the_reports():
    assert examples_table.short(4.896787e-05) == "4.9e-5" and examples_table.short(0.0123) == "1.2e-2"
    text = examples_table.table({"b.toml": TIMED, "a.toml": STEADY})
    lines = text.splitlines()
    assert lines[:2] == examples_table.HEADER.splitlines()
    assert lines[2] == (
        "| `a.toml` | sine \\| 1D | 250 | 250 | cubic_bspline, corrected (degree 3), ghost | band_lu | 4.9e-5 | 3.7e-5 |"
    )
    assert lines[3] == (
        "| `b.toml` | heat | - | 6,958 | cubic_bspline, corrected (degree 3), ghost | bdf2, 100 steps to t = 0.5 "
        "| 9.1e-7 | 1.2e-2 |"
    )
    page = f"intro\n{examples_table.BEGIN}\nold\n{examples_table.END}\nafter\n"
    new = examples_table.replace_block(page, text)
    assert (
        examples_table.block(new) == text
        and new.startswith("intro\n")
        and new.endswith(f"{examples_table.END}\nafter\n")
    )
    with pytest.raises(ValueError, match="no examples table"):
        examples_table.block("no markers")


def test_the_documented_examples_table_is_the_generated_one():
    page = (ROOT / "docs" / "scenes.md").read_text()
    generated = examples_table.table(examples_table.solve_examples())
    assert len(generated.splitlines()) == 2 + len(list((ROOT / "examples").glob("*.toml")))
    assert examples_table.block(page) == generated, (
        "docs/scenes.md's examples table is stale: run python scripts/examples_table.py --write docs/scenes.md"
    )
