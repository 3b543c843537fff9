"""How the paper report prints: 3 significant figures, a word and a note for every cell without a
number, every figure captioned (fast: no sweep; `tests/test_paper.py` checks the written report)."""

from __future__ import annotations

import math

from printed import assert_printed_for_a_reader

from sphkit.studies.paper import table1
from sphkit.studies.paper.report import figures, orders_markdown, table1_markdown
from sphkit.studies.paper.text import failure_word, number, table


def test_numbers_print_to_three_significant_figures_and_missing_ones_as_words():
    assert number(0.00676266) == "0.00676" and number(135001.2) == "1.35e+05" and number(250) == "250"
    assert number(math.nan) == "n/a" and number(math.nan, "not reached") == "not reached"
    assert number(True) == "True" and number("w_eps") == "w_eps" and number(math.inf) == "inf"
    rows = [{"a": 0.123456, "b": math.nan, "why": ""}, {"a": math.nan, "b": 2.0, "why": "SingularSystemError: x"}]
    text = table(rows, ["a", "b"], missing="not reached", failures={"a": "why"})
    assert text.splitlines()[2:] == ["| 0.123 | not reached |", "| failed (singular) | 2 |"]
    assert failure_word("ConvergenceError: gmres stalled") == "failed (no convergence)"
    assert failure_word("ZeroDivisionError: x") == "failed (ZeroDivisionError)"


def test_table1_cells_of_a_failed_solve_say_why():
    """W_eps at n = 1000 under the primary reading is singular (condition estimate about 2e17)."""
    rows = table1.table1_rows([250, 1000], readings=(table1.PRIMARY,))
    assert math.isnan(rows[1]["W_eps_ours"]) and rows[1]["W_eps_failure"].startswith("SingularSystemError")
    assert rows[0]["W_eps_failure"] == "" and rows[0]["W_eps_ours"] > 1e3  # the numbers are unchanged
    text = table1_markdown(rows)
    assert "| failed (singular) |" in text and "W_eps_failure" not in text.splitlines()[0]
    assert "*failed (singular)*: the solve raised sphkit.SingularSystemError" in text
    assert_printed_for_a_reader(text)
    other = table1_markdown(table1.table1_rows([300], readings=(table1.PRIMARY,)))  # an n the paper does not print
    assert "| not in the paper |" in other and "*not in the paper*: the paper's Table 1 has no column" in other
    assert "failed" not in other


def test_an_order_without_a_number_is_explained():
    orders = [{"problem": "sin", "order": math.nan, "smallest_error": 0.000123456}]
    text = orders_markdown(orders)
    assert "| sin | n/a | 0.000123 |" in text and "*n/a*: fewer than two n ran" in text


def test_every_figure_has_a_label_and_a_one_line_caption():
    listed = figures()
    labels = [label for label, _, _ in listed]
    assert labels[:4] == ["Figure 1", "Figure 2", "Figure 3", "Figure 4"]
    assert len(set(labels)) == len(labels)
    files = [f for _, names, _ in listed for f in names]
    assert len(set(files)) == len(files)
    for name in ("fig3_eps_sensitivity.png", "fig4_pointwise_error.png", "fig2_w_eps_as_printed.png"):
        assert name in files
    for _, _, caption in listed:
        assert "\n" not in caption and caption.endswith(".") and len(caption) > 40
