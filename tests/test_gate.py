"""bench/gate.py, the benchmark gate: its verdicts, and one tiny run with this tree on both sides."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "bench"
sys.path.insert(0, str(BENCH))

import gate  # noqa: E402
from headline import CASES  # noqa: E402


def synthetic(times: dict[tuple[str, str], float], calls: list | None = None):
    """A runner returning fixed seconds per (side, case), recording its calls."""

    def run(side, case):
        if calls is not None:
            calls.append((side, case))
        value = times[side, case]
        if isinstance(value, Exception):
            raise value
        return value

    return run


def test_a_slower_case_is_flagged_after_its_extra_rounds():
    times = {("ref", "a"): 1.0, ("new", "a"): 1.5, ("ref", "b"): 1.0, ("new", "b"): 1.05}
    calls = []
    samples = gate.compare(["a", "b"], synthetic(times, calls), rounds=3, threshold=0.10, extra_rounds=2)
    assert gate.verdict(samples["a"], 0.10) == "slower"
    assert gate.verdict(samples["b"], 0.10) == "same"
    assert gate.ratio(samples["a"]) == pytest.approx(1.5)
    assert len(samples["a"].new) == 5 and len(samples["b"].new) == 3  # only the slower case runs again
    assert gate.exit_status(samples, 0.10) == 1
    # the side that goes first alternates by round
    firsts = [calls[i][0] for i in range(0, len(calls), 2)]
    assert firsts[:4] == ["ref", "ref", "new", "new"]
    rows = "\n".join(gate.table(samples, 0.10, ["header"]))
    assert "| a | 1 | 1.5 | 1.500 | slower (5 rounds) |" in rows


def test_verdicts_at_the_threshold_and_faster():
    same = gate.Samples(ref=[1.0, 1.0, 1.2], new=[1.1, 1.0, 1.1])  # medians 1.0 and 1.1: exactly at 1 + threshold
    assert gate.verdict(same, 0.10) == "same"
    assert gate.verdict(gate.Samples(ref=[1.0], new=[0.8]), 0.10) == "faster"
    assert gate.exit_status({"s": same}, 0.10) == 0


def test_a_failed_run_is_reported_not_raised():
    times = {("ref", "a"): 1.0, ("new", "a"): gate.GateError("boom"), ("ref", "b"): 1.0, ("new", "b"): 1.0}
    samples = gate.compare(["a", "b"], synthetic(times), rounds=2, threshold=0.10)
    assert gate.verdict(samples["a"], 0.10) == "failed" and samples["a"].error == "new: boom"
    assert gate.exit_status(samples, 0.10) == 2
    assert "failed (new: boom)" in "\n".join(gate.table(samples, 0.10, []))


def test_install_refuses_a_library_replaced_since_its_build(tmp_path):
    lib, dest = tmp_path / "libsphkit.so", tmp_path / "_native.abi3.so"
    lib.write_bytes(b"ours")
    built = lib.stat()
    gate.install(lib, built, dest)
    assert dest.read_bytes() == b"ours" and not (tmp_path / "_native.abi3.so.new").exists()
    lib.unlink()
    lib.write_bytes(b"another build's")  # a new file where cargo left ours
    with pytest.raises(gate.GateError, match="replaced"):
        gate.install(lib, built, dest)
    assert dest.read_bytes() == b"ours"


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_tiny_gate_against_this_tree(tmp_path):
    import sphkit

    # the package this test imports, installed or built in place, on both sides
    package = Path(sphkit.__file__).resolve().parent.parent
    out = tmp_path / "gate.md"
    cmd = [sys.executable, str(BENCH / "gate.py"), "--ref-path", str(package), "--new-path", str(package)]
    cmd += ["--no-build", "--tiny"]
    cmd += ["--rounds", "1", "--extra-rounds", "0", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr
    lines = out.read_text().splitlines()
    assert lines == proc.stdout.splitlines()
    rows = {
        line.split(" | ")[0].removeprefix("| "): line for line in lines if line.startswith("| ") and "---" not in line
    }
    assert set(rows) == {"case", *CASES}
    for name in CASES:
        verdict = rows[name].rstrip(" |").rsplit(" | ", 1)[1].split(" (")[0]
        assert verdict in ("same", "faster", "slower"), rows[name]
