"""`sphkit paper --quick`: the files exist and say what the report claims."""

import csv
import math
import re

import pytest
from printed import assert_printed_for_a_reader

from sphkit.cli import main

#: the paper's quick run (a minute or more): CI runs it with `pytest -m slow`
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1800)]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["paper", "--quick", "--out", str(out)]) == 0
    return out


def read(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_files_written(report):
    for name in (
        "report.md",
        "table1.csv",
        "table1.md",
        "table1_consistent.csv",
        "eps_sweep.csv",
        "error_vs_time.csv",
        "references.csv",
        "convergence_orders.csv",
        "fig3_eps_sensitivity.png",
        "fig4_pointwise_error.png",
        "error_vs_time_exp.png",
        "fig1_2_kernel_w_eps.png",
    ):
        assert (report / name).stat().st_size > 100, name


def test_error_vs_time_columns_and_sane_values(report):
    rows = read(report / "error_vs_time.csv")
    assert {"problem", "kernel", "form", "boundary", "n", "error_max", "error_l2", "time_total"} <= set(rows[0])
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) > 0.8 * len(rows)
    for r in ok:
        assert math.isfinite(float(r["error_max"])) and float(r["error_max"]) >= 0
        assert 0 < float(r["time_total"]) < 60
    for r in rows:
        assert r["status"] == "ok" or r["message"], r  # every failure says why


def test_claimed_orders_are_observed(report):
    orders = {
        (o["problem"], o["kernel"], o["form"], o["boundary"]): float(o["order"])
        for o in read(report / "convergence_orders.csv")
    }
    assert orders[("exp", "wendland_c4", "corrected3", "rows")] >= 1.9
    assert abs(orders[("exp", "wendland_c4", "corrected5", "rows")] - 4) < 0.5
    # the paper's operator does not converge on a problem that is not an eigenfunction
    assert orders[("exp", "w_eps", "direct", "rows")] < 0.5


def test_table1_primary_reading(report):
    rows = [r for r in read(report / "table1.csv") if r["reading"] == "primary reading"]
    by_n = {int(r["n"]): r for r in rows}
    # W_B with h = dx is the 3-point stencil: NOTES.md's 1.327e-5 at n = 250
    assert float(by_n[250]["W_B_ours"]) == pytest.approx(1.327e-5, rel=2e-3)
    # the paper's W_eps figure is not reproduced by its own operator
    assert float(by_n[250]["W_eps_ours"]) > 1e3 * float(by_n[250]["W_eps_paper"])


def test_report_backs_claims_with_numbers(report):
    text = (report / "report.md").read_text()
    assert "does not reproduce" in text
    assert "eigenfunction" in text
    consistent = {(r["problem"], int(r["n"])): r for r in read(report / "table1_consistent.csv")}
    assert float(consistent[("exp", 250)]["corrected7"]) < 1.2e-10
    assert f"{float(consistent[('exp', 250)]['corrected7']):.3g}" in text


def test_report_stands_alone(report):
    """Every figure is named and captioned, every table prints 3 significant figures and says why
    where it holds no number, and the Pareto fronts are tables."""
    text = (report / "report.md").read_text()
    for k in (1, 2, 3, 4):
        assert re.search(rf"^- \*\*Figure {k}\*\* \(`[^)]+`\): The paper's Figure {k}, .+\.$", text, re.M), k
    for png in report.glob("*.png"):
        assert f"`{png.name}`" in text, png.name
    for name in ("report.md", "table1.md", "table1_consistent.md", "convergence_orders.md"):
        assert_printed_for_a_reader((report / name).read_text())
    assert not re.search(r"\bnan\b", text)
    assert text.count("| kernel | form | boundary | n | max error | time (s) |") == 3  # one Pareto front per problem
    table1 = (report / "table1.md").read_text()
    failed = [r for r in read(report / "table1.csv") if r["W_eps_failure"]]
    assert failed and all(r["W_eps_failure"].startswith("SingularSystemError") for r in failed)
    assert table1.count("| failed (singular) |") == len(failed) and "*failed (singular)*: the solve raised" in table1
