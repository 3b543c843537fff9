"""How the paper report prints numbers and tables: 3 significant figures, and a word for every
cell that holds no number (a failed solve, an error no run reached), explained under its table.

The CSV files beside the report keep every number in full; only their printing is here.
"""

from __future__ import annotations

import math

import numpy as np

#: the word a failed solve's cell reads, by the exception its message starts with, and what it means
FAILURE_WORDS: dict[str, tuple[str, str]] = {
    "SingularSystemError": (
        "failed (singular)",
        "the solve raised sphkit.SingularSystemError: the matrix's condition estimate is above 1 / machine "
        "epsilon (4.5e15), so no digit of the solution would be correct",
    ),
    "ConvergenceError": ("failed (no convergence)", "the iterative solve did not reach its tolerance"),
    "InsufficientNeighboursError": (
        "failed (too few neighbours)",
        "a particle has too few neighbours for the operator's degree",
    ),
    "StabilityError": ("failed (unstable)", "the time integration would be, or became, unstable"),
    "MemoryError": ("failed (out of memory)", "the request does not fit in memory"),
}


def failure_word(message: str) -> str:
    """The short word for a failed solve from its recorded message (``"Type: text"``)."""
    name = message.partition(":")[0].strip()
    return FAILURE_WORDS[name][0] if name in FAILURE_WORDS else f"failed ({name or 'error'})"


def failure_note(word: str, where: str = "") -> str:
    """The footnote explaining `word` (a :func:`failure_word`); `where` names the file that holds
    the full messages."""
    meaning = next((m for w, m in FAILURE_WORDS.values() if w == word), "the solve raised an error")
    return f"*{word}*: {meaning}" + (f"; the full message is in {where}." if where else ".")


def number(v, missing: str = "n/a") -> str:
    """`v` to 3 significant figures (text, booleans and integers as they are); a NaN or None as
    `missing`, infinities as ``inf``."""
    if v is None:
        return missing
    if isinstance(v, str | bool | int | np.integer | np.bool_):
        return str(v)
    v = float(v)
    if math.isnan(v):
        return missing
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.3g}"


def table(rows: list[dict], columns=None, headers=None, missing="n/a", failures=None) -> str:
    """`rows` as a Markdown table of `columns` (all keys by default), headed by `headers` (the
    keys by default), numbers by :func:`number`. `missing` is the word for a NaN, one for all
    columns or a dict by column; `failures` maps a column to the key of the row's failure
    message for it (a non-empty message prints as its :func:`failure_word`)."""
    columns = list(rows[0]) if columns is None else list(columns)
    headers = columns if headers is None else list(headers)
    failures = failures or {}
    words = missing if isinstance(missing, dict) else dict.fromkeys(columns, missing)

    def cell(row, key):
        message = row.get(failures[key], "") if key in failures else ""
        return failure_word(message) if message else number(row[key], words.get(key, "n/a"))

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(r, k) for k in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def footnotes(text: str, notes: dict[str, str]) -> list[str]:
    """The notes whose word appears in a cell of the Markdown `text` (``| word |``), as lines."""
    return [note for word, note in notes.items() if f"| {word} |" in text]
