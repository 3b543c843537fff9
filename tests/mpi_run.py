"""Running a script under ``mpiexec`` from a test: the distributed tests' launcher.

The MPI runs need mpiexec, mpi4py and petsc4py (the ``mpi`` extra). Without them the tests
marked :data:`needs_mpi` skip, unless ``SPHKIT_REQUIRE_MPI=1`` (CI sets it), where they fail.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MISSING = [m for m in ("mpi4py", "petsc4py") if importlib.util.find_spec(m) is None]
if shutil.which("mpiexec") is None:
    MISSING.append("mpiexec")
REQUIRED = os.environ.get("SPHKIT_REQUIRE_MPI") == "1"

needs_mpi = pytest.mark.skipif(bool(MISSING) and not REQUIRED, reason=f"the mpi extra is missing: {MISSING}")


def mpiexec(ranks: int, *args: str, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """`args` run by Python under ``mpiexec -n ranks`` (oversubscribed: this machine may have
    fewer cores), one thread per rank; fails the test on a timeout (a hang)."""
    assert not MISSING, f"the mpi extra is missing: {MISSING} (pip install '.[mpi]', see docs/distributed.md)"
    command = ["mpiexec", "--allow-run-as-root", "--oversubscribe", "-n", str(ranks), sys.executable, "-W", "ignore"]
    environment = {**os.environ, "RAYON_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", **(env or {})}
    try:
        return subprocess.run(
            [*command, *args], capture_output=True, text=True, timeout=timeout, env=environment, cwd=ROOT
        )
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"mpiexec -n {ranks} {args} did not finish in {timeout} s (a hang): {exc.stdout}")


def json_lines(out: str) -> list[dict]:
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def case_lines(ranks: int, script: Path, count: int, *args: str, timeout: float = 600) -> list[dict]:
    """The JSON lines a cases `script` prints under ``mpiexec -n ranks`` (it must succeed and
    print `count` of them)."""
    done = mpiexec(ranks, str(script), *args, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = json_lines(done.stdout)
    assert len(lines) == count, done.stdout
    return lines


def scene_over_two_ranks(scene: Path) -> tuple[dict, dict]:
    """`sphkit run scene --json` under ``mpiexec -n 2``: rank 0's report (the one printed; it
    must say the run was distributed) and the serial run's."""
    from sphkit.scene import load_scene, run_scene

    code = "import sys; from sphkit.cli import console; sys.exit(console())"
    done = mpiexec(2, "-c", code, "run", str(scene), "--json", timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    (report,) = json_lines(done.stdout)  # rank 0 reports; rank 1 says nothing
    texts = [r["text"] for r in report["built"]]
    assert any(t.startswith("distributed over 2 rank(s)") for t in texts), texts
    return report, run_scene(load_scene(scene))
