"""The distributed path under ``mpiexec``: the same solutions as the serial path on P = 1, 2
and 3 ranks, failures that reach every rank, and a clear error without the ``mpi`` extra.

The MPI runs need mpiexec, mpi4py and petsc4py (the ``mpi`` extra). Without them these tests
skip, unless ``SPHKIT_REQUIRE_MPI=1`` (CI sets it), where they fail.
"""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from mpi_run import ROOT, case_lines, json_lines, mpiexec, needs_mpi, scene_over_two_ranks

from sphkit.distributed.partition import partition

CASES = Path(__file__).resolve().parent / "distributed_cases.py"


@needs_mpi
@pytest.mark.parametrize("ranks", [1, 2, 3])
def test_distributed_solution_equals_the_serial_one(ranks):
    for line in case_lines(ranks, CASES, 14):
        assert line["ranks"] == ranks
        # the degree-7 case's multigrid is the surrogate's, the others' their own
        assert line["surrogate"] == (line["case"] == "box-d7"), line
        # each rank places its part of a box lattice, and of a region's lattice
        assert line["placed_by_ranks"] == (line["case"].startswith("box") or "_lattice" in line["case"]), line
        assert line["same_points"], line
        # Both solves are backward stable (the Krylov ones stop at a true relative residual of
        # 1e-13), so they agree to 1e-9 unless the system's conditioning allows less: two
        # solutions each within condition x eps of the exact one. The serial condition
        # estimate is NaN after an iterative solve (those systems are well conditioned).
        condition = line["serial_condition"]
        bound = 1e-9 if not np.isfinite(condition) else max(1e-9, 4 * condition * np.finfo(float).eps)
        assert line["difference"] <= bound, line
        assert line["error"] == pytest.approx(line["serial_error"], rel=1e-4), line


@needs_mpi
@pytest.mark.parametrize("ranks", [2, 3])
def test_the_error_estimate_over_the_ranks_is_the_serial_one(ranks):
    checked = 0
    for line in case_lines(ranks, CASES, 3, "estimates"):
        ours, theirs = line["errors"], line["serial_errors"]
        # the companion solves agree as the solves do: to 1e-9 of the solution, far below the estimate
        for key in ("estimate", "estimate_l2", "effectivity"):
            assert ours[key] == pytest.approx(theirs[key], rel=1e-5), line
        assert line["warnings"] == line["serial_warnings"], line
        record, serial = line["record"], line["serial_record"]
        assert (record["degree"], record.get("check_degree")) == (serial["degree"], serial.get("check_degree")), line
        if "contraction" in serial:
            assert record["contraction"] == pytest.approx(serial["contraction"], rel=1e-5), line
            checked += 1
    assert checked == 1  # the degree-5 case's convergence check


@needs_mpi
def test_failures_reach_every_rank_without_a_hang():
    (line,) = case_lines(3, CASES, 1, "failures", timeout=300)
    ranks = line["failures"]
    assert len(ranks) == 3
    for outcome in ranks:
        assert outcome["ghost"].startswith("ValueError: method.boundary")
        assert outcome["serial_solver"].startswith("ValueError: method.solver: 'band_lu' is serial only")
        assert outcome["empty_rank"].startswith("ValueError") and "a rank would be empty" in outcome["empty_rank"]
        assert outcome["empty_region_rank"].startswith("ValueError"), outcome
        assert "would own no particle of the region" in outcome["empty_region_rank"]
        assert outcome["not_converging"].startswith("ConvergenceError: PETSc gmres")
        assert outcome["disagreeing"].startswith("ValueError: the ranks disagree")
        assert "method.degree = 5" in outcome["disagreeing"]


@needs_mpi
def test_started_under_mpi_without_the_extra_is_a_clear_error_on_every_rank(tmp_path):
    # a shadowing mpi4py that cannot be imported, as on a machine without the extra
    (tmp_path / "mpi4py").mkdir()
    (tmp_path / "mpi4py" / "__init__.py").write_text("raise ImportError('No module named mpi4py')\n")
    script = tmp_path / "solve.py"
    script.write_text(
        "import os, sphkit\n"
        "from sphkit import Method, Problem\n"
        "from sphkit.boundary import Condition\n"
        "walls = {'left': Condition('dirichlet', 0.0), 'right': Condition('dirichlet', 0.0)}\n"
        "try:\n"
        "    sphkit.solve_bvp(Problem(1, [(0, 1)], rhs=1.0, boundary=walls), Method(n=20))\n"
        "except ImportError as exc:\n"
        # one file per rank: mpiexec may interleave the ranks' stdout mid-line
        f"    open(f'{tmp_path}/rank-{{os.environ[\"OMPI_COMM_WORLD_RANK\"]}}.txt', 'w').write(f'{{type(exc).__name__}}: {{exc}}')\n"
    )
    # the shadow first; sphkit as this process found it (installed, or the PYTHONPATH of a dev tree)
    path = os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])
    done = mpiexec(2, str(script), env={"PYTHONPATH": path}, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    reports = [(tmp_path / f"rank-{rank}.txt").read_text() for rank in range(2)]
    assert all(r.startswith("ImportError") and "the distributed path needs the 'mpi' extra" in r for r in reports)


def test_the_serial_package_does_not_import_mpi_or_petsc():
    code = (
        "import sys, sphkit\n"
        "from sphkit import Method, Problem\n"
        "from sphkit.boundary import Condition\n"
        "walls = {'left': Condition('dirichlet', 0.0), 'right': Condition('dirichlet', 0.0)}\n"
        "sphkit.solve_bvp(Problem(1, [(0, 1)], rhs=1.0, boundary=walls), Method(n=20))\n"
        "print(sorted(m for m in ('mpi4py', 'petsc4py') if m in sys.modules))\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMI", "PMIX"))}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_bisection_gives_equal_compact_parts():
    rng = np.random.default_rng(3)
    points = rng.uniform(0, 1, (1001, 2)) * [4.0, 1.0]
    for ranks in (1, 2, 3, 5):
        parts = partition(points, ranks, 0.1).parts
        sizes = [len(p) for p in parts]
        assert sum(sizes) == len(points) and max(sizes) - min(sizes) <= 1
        assert np.array_equal(np.sort(np.concatenate(parts)), np.arange(len(points)))
    left, right = partition(points, 2, 0.1).parts
    # the first cut is across the long side
    assert points[left, 0].max() <= points[right, 0].min()


@pytest.mark.parametrize("ranks", [2, 3, 7])
def test_halos_hold_every_neighbour_within_the_width(ranks):
    rng = np.random.default_rng(4)
    points = rng.uniform(0, 1, (800, 2))
    points[:100] = np.round(points[:100] * 8) / 8  # ties along the cuts
    width = 0.07
    part = partition(points, ranks, width)
    for own, halo in zip(part.parts, part.halos, strict=True):
        others = np.setdiff1d(np.arange(len(points)), own)
        d = np.linalg.norm(points[others][:, None, :] - points[own][None, :, :], axis=2).min(axis=1)
        assert set(others[d <= width]) <= set(halo)
        assert not set(own) & set(halo)
    assert np.array_equal(np.sort(part.global_numbers()), np.arange(len(points)))


def test_the_halo_holds_the_reach_of_weak_rows_refitted_wider():
    from sphkit import Method, geometry
    from sphkit.boundary import Condition
    from sphkit.bvp import Problem
    from sphkit.distributed.local import halo_width
    from sphkit.pipeline.plan import plan

    disc = geometry.Disc([0.0, 0.0], 1.0)
    prob = Problem(2, disc, rhs=1.0, boundary={"outer": Condition("dirichlet", 0.0)})
    narrow, _ = plan(prob, Method(spacing=0.01, degree=3))
    request = narrow.request("equations")
    assert request.widenings == 2 and request.widen > 1
    assert halo_width(narrow) >= narrow.reach * request.widen**request.widenings * (1 - 1e-12)
    wide, _ = plan(prob, Method(spacing=0.01, degree=5))
    assert wide.request("equations").widenings == 0
    box = Problem(
        2,
        [(0, 1), (0, 1)],
        rhs=1.0,
        boundary={s: Condition("dirichlet", 0.0) for s in ("left", "right", "bottom", "top")},
    )
    lattice, _ = plan(box, Method(n=50, degree=3))  # a box lattice's rows are all alike
    assert lattice.request("equations").widenings == 0


def test_one_part_has_no_halo():
    points = np.random.default_rng(5).uniform(0, 1, (50, 3))
    (halo,) = partition(points, 1, 0.5).halos
    assert halo.size == 0


def test_partition_refuses_an_empty_rank():
    with pytest.raises(ValueError, match="a rank would be empty"):
        partition(np.zeros((2, 1)), 3, 0.1)


@needs_mpi
def test_save_writes_one_dataset_of_every_rank_s_piece(tmp_path):
    meshio = pytest.importorskip("meshio")
    target = tmp_path / "plate.pvtu"
    done = mpiexec(2, str(CASES), "--save", str(target), "plate-d3", timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    (line,) = json_lines(done.stdout)
    index = ET.parse(target).getroot()
    assert index.get("type") == "PUnstructuredGrid"
    names = [a.get("Name") for a in index.iter("PDataArray") if a.get("Name")]
    assert names == ["u", "exact", "error", "volume"]
    sources = [p.get("Source") for p in index.iter("Piece")]
    assert sources == ["plate/plate_0.vtu", "plate/plate_1.vtu"]
    pieces = [meshio.read(tmp_path / s) for s in sources]
    assert sum(len(p.points) for p in pieces) == line["unknowns"]
    for p in pieces:
        assert sorted(p.point_data) == sorted(names)
        assert np.max(np.abs(p.point_data["error"])) <= line["error"] * (1 + 1e-12)


@needs_mpi
def test_sphkit_run_solves_a_scene_over_the_ranks_and_reports_once():
    report, serial = scene_over_two_ranks(ROOT / "examples" / "plate_hole_2d.toml")
    # the solutions agree to rounding of this ill-conditioned (Neumann, degree 5) system, about
    # 1e-10 of |u| ~ 1, which is 1e-3 of its max error: compare the errors absolutely
    assert report["errors"]["max"] == pytest.approx(serial["errors"]["max"], abs=1e-9)
    assert report["n_particles"] == serial["n_particles"]
