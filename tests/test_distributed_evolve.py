"""Time-dependent runs over MPI ranks: the same histories as the serial runs on P = 1, 2 and 3
ranks, for implicit and explicit integrators, Dirichlet and Neumann rows whose values depend
on time, box lattices and generated particles; the spectrum estimate's step; failures that
reach every rank; the series written for ParaView."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from mpi_run import ROOT, case_lines, json_lines, mpiexec, needs_mpi, scene_over_two_ranks

CASES = Path(__file__).resolve().parent / "distributed_evolve_cases.py"


@needs_mpi
@pytest.mark.parametrize("ranks", [1, 2, 3])
def test_distributed_run_equals_the_serial_one(ranks):
    for line in case_lines(ranks, CASES, 6):
        assert line["ranks"] == ranks
        assert line["same_points"] and line["same_times"], line
        # every rank owns a share and none holds every particle
        assert len(line["owned"]) == ranks and sum(line["owned"]) == line["particles"], line
        assert ranks == 1 or max(line["owned"]) < line["particles"], line
        # the implicit steps' Krylov solves stop at a true relative residual of 1e-13; the
        # explicit steps are the same products summed in another order
        assert line["difference"] <= 1e-9, line
        assert line["error"] == pytest.approx(line["serial_error"], rel=1e-6), line
        if line["radius"] is not None:
            # the estimate errs safe: at or above the serial spectrum's radius, and close to it
            assert line["serial_radius"] * (1 - 1e-9) <= line["radius"] <= 1.02 * line["serial_radius"], line
            assert line["dt"] <= line["serial_dt"] * (1 + 1e-12), line
            assert line["dt"] >= 0.97 * line["serial_dt"], line


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 3])
def test_the_error_estimate_of_a_run_over_the_ranks_is_the_serial_one(ranks):
    for line in case_lines(ranks, CASES, 2, "estimates"):
        ours, theirs = line["errors"], line["serial_errors"]
        if line["integrator"] == "bdf2":
            # the same half step: the reference runs agree as the runs do
            assert line["dt"] == line["serial_dt"], line
            assert ours["estimate"] == pytest.approx(theirs["estimate"], rel=1e-6), line
        else:
            # the explicit reference steps at a fraction of its own limit: the distributed
            # spectrum's estimate errs safe by under 1%, and the estimate is the spatial error's
            assert 0.99 * line["serial_dt"] <= line["dt"] <= line["serial_dt"], line
            assert ours["estimate"] == pytest.approx(theirs["estimate"], rel=1e-3), line
        assert ours["effectivity"] == pytest.approx(theirs["effectivity"], rel=1e-3), line


@needs_mpi
def test_failures_and_blow_ups_reach_every_rank_without_a_hang():
    (line,) = case_lines(3, CASES, 1, "failures", timeout=300)
    ranks = line["failures"]
    assert len(ranks) == 3
    for outcome in ranks:
        assert outcome["estimate"].startswith("ValueError: estimate must be True, False or 'auto'")
        assert outcome["options"].startswith("TypeError: options must be a dict")
        assert outcome["above_limit"].startswith("StabilityError: dt = 0.05 exceeds the largest stable step of rk4")
        assert outcome["blow_up"].startswith("StabilityError: the solution became non-finite at step")
        assert outcome["ghost"].startswith("ValueError: evolve needs boundary 'rows'")
        assert outcome["one_rank_fails"].startswith("ValueError:"), outcome
        assert "the source cannot be evaluated here" in outcome["one_rank_fails"]
    # the step a blow-up is caught at is the same on every rank
    assert len({outcome["blow_up"] for outcome in ranks}) == 1


@needs_mpi
def test_save_writes_a_series_of_parallel_datasets(tmp_path):
    meshio = pytest.importorskip("meshio")
    target = tmp_path / "heat.pvd"
    done = mpiexec(2, str(CASES), "--save", str(target), "plate_neumann-crank_nicolson", timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    (line,) = json_lines(done.stdout)
    collection = ET.parse(target).getroot()
    steps = [(float(d.get("timestep")), d.get("file")) for d in collection.iter("DataSet")]
    assert [t for t, _ in steps] == pytest.approx([0.0, 0.04, 0.1])  # the steps nearest 0.05 and 0.1 at dt 0.02
    for t, name in steps:
        index = ET.parse(tmp_path / name).getroot()
        assert index.get("type") == "PUnstructuredGrid"
        sources = [p.get("Source") for p in index.iter("Piece")]
        assert len(sources) == 2
        pieces = [meshio.read(tmp_path / s) for s in sources]
        assert sum(len(p.points) for p in pieces) == line["particles"]
        if t == 0.1:
            largest = max(np.max(np.abs(p.point_data["error"])) for p in pieces)
            assert largest == pytest.approx(line["error"], rel=1e-12)


@needs_mpi
def test_sphkit_run_steps_a_time_scene_over_the_ranks_and_reports_once():
    report, serial = scene_over_two_ranks(ROOT / "examples" / "heat_1d.toml")
    assert report["t"] == serial["t"] and report["steps"] == serial["steps"]
    assert report["n_particles"] == serial["n_particles"]
    # the serial run factorises its implicit systems; the distributed one stops GMRES at the
    # method's rtol, 1e-10 by default
    assert report["errors"]["max"] == pytest.approx(serial["errors"]["max"], rel=1e-3)
