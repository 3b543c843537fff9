"""The stability battery: every case ends in a status, and the warnings say what to change."""

from __future__ import annotations

import contextlib
import csv
import io
import math

import numpy as np
import pytest

import sphkit
from sphkit.bvp import Condition, Method, Problem, solve_bvp
from sphkit.cli import main
from sphkit.linalg import KRYLOV_SOLVERS


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("stab")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["stability", "--quick", "--out", str(out)]) == 0
    with (out / "stability.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    return out, rows, buf.getvalue()


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_files_written(quick_report):
    out, _, printed = quick_report
    for name in ("stability.csv", "stability.md", "stability_map_error.png", "stability_map_condition.png"):
        assert (out / name).stat().st_size > 100
        assert name in printed
    assert (out / "stability_map_error.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_every_row_has_a_status_and_no_silent_nan(quick_report):
    _, rows, _ = quick_report
    assert len(rows) > 50
    families = {r["family"] for r in rows}
    assert {
        "stiff_reaction",
        "convection",
        "reaction_k",
        "resonance",
        "map",
        "domain_length",
        "duplicates",
        "singular",
    } <= families
    for r in rows:
        assert r["status"] in ("ok", "warning", "error")
        err = float(r["error_max"])
        if r["status"] == "error":
            assert r["message"]
        else:
            assert (
                math.isfinite(err)
                and math.isfinite(float(r["backward_error"]))
                and (math.isfinite(float(r["condition"])) or r["solver"] in KRYLOV_SOLVERS)
            )
        if r["status"] == "warning":
            assert r["message"]


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_known_outcomes(quick_report):
    _, rows, _ = quick_report

    def by(fam, **kw):
        found = [r for r in rows if r["family"] == fam and all(r[k] == v for k, v in kw.items())]
        assert found, f"no {fam} rows with {kw}: the check below would hold vacuously"
        return found

    # a layer of width 1e-4 on 200 particles must be flagged
    assert all(
        r["status"] == "warning" and "under-resolved" in r["message"] for r in by("stiff_reaction", param="eps=1e-08")
    )
    assert all("under-resolved" in r["message"] for r in by("convection", param="eps=1e-08"))
    assert all(r["status"] == "error" and "coincide" in r["message"] for r in by("duplicates"))
    assert all(r["status"] == "error" and "singular" in r["message"] for r in by("singular"))
    assert all("resonance" in r["message"] for r in by("resonance", param="k=2.000001"))
    # h below dx: an error or a warning naming hdx
    for r in by("map", hdx="0.5"):
        assert r["status"] != "ok" and ("hdx" in r["message"] or "h " in r["message"])
    # the scale of the domain must not matter once rows are equilibrated
    lengths = by("domain_length", form="corrected")
    rel = [float(r["error_rel"]) for r in lengths]
    conds = [float(r["condition"]) for r in lengths]
    assert max(rel) < 1e-2 and max(rel) / min(rel) < 1.01
    assert max(conds) / min(conds) < 1.01


def test_layer_warning_advice_fixes_the_layer():
    """The warning's advice (more particles) must actually remove it and give a usable answer."""
    eps = 1e-4
    s = math.sqrt(eps)
    prob = Problem(
        1,
        [[0.0, 1.0]],
        -1.0,
        {"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)},
        a=eps,
        c=-1.0,
        exact=lambda p: 1 - (np.exp(-p[:, 0] / s) + np.exp((p[:, 0] - 1) / s)) / (1 + math.exp(-1 / s)),
    )
    coarse = solve_bvp(prob, Method(n=60, hdx=2.0))
    msg = next(w for w in coarse.warnings if "under-resolved" in w)
    n_advised = int(msg.split("use n >= ")[1].split()[0])
    fine = solve_bvp(prob, Method(n=2 * n_advised, hdx=2.0))
    assert not any("under-resolved" in w for w in fine.warnings)
    assert fine.errors["max"] < 0.2 * coarse.errors["max"]


def test_duplicate_particles_are_a_clear_error():
    from sphkit.particles import make_particles

    ps = make_particles([[0.0, 1.0]], 20)
    ps.points = np.vstack([ps.points, ps.points[[5]]])
    ps.volumes = np.concatenate([ps.volumes, ps.volumes[[5]]])
    ps.on_wall = np.vstack([ps.on_wall, ps.on_wall[[5]]])
    prob = Problem(1, [[0.0, 1.0]], 0.0, {"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 1.0)})
    with pytest.raises(ValueError, match="coincide"):
        solve_bvp(prob, Method(n=20, hdx=2.0), particles=ps)


def test_pure_neumann_is_singular_error():
    prob = Problem(1, [[0.0, 1.0]], 0.0, {"left": Condition("neumann", 0.0), "right": Condition("neumann", 0.0)})
    with pytest.raises(sphkit.SingularSystemError, match="Neumann"):
        solve_bvp(prob, Method(n=40, hdx=2.0))
