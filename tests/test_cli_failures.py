"""`sphkit run` when things go wrong: every failure is one line on stderr and exit status 2
(130 for an interrupt), never a traceback, and with --json one error object on stdout."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_scenes import BASE, run_cli

import sphkit.scene
from sphkit.cli import INTERRUPTED

DISC = (
    '[problem]\ndim = 2\nrhs = "0"\ndomain = {{ shape = "disc", center = [0.0, 0.0], radius = {radius} }}\n'
    '[problem.boundary]\nouter = {{ dirichlet = "0" }}\n[particles]\nspacing = {spacing}\n'
)


def failed(tmp_path, text: str, *extra: str) -> dict:
    """Run `text` as a scene with --json: assert the one-line failure and return its error object."""
    path = tmp_path / "scene.toml"
    path.write_text(text)
    rc, out, err = run_cli(["run", str(path), "--json", *extra])
    assert rc == 2, (out, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    lines = out.strip().splitlines()
    assert len(lines) == 1, out  # nothing but the JSON object on stdout
    return json.loads(lines[0])["error"]


@pytest.mark.parametrize("spacing", ["5e-324", "1e-200", "1e-160"])
def test_a_spacing_too_small_to_count_particles_is_an_error_naming_it(tmp_path, spacing):
    error = failed(tmp_path, DISC.format(radius=1.0, spacing=spacing))
    assert error["key"] == "particles.spacing" and "particles at the finest spacing" in error["message"]


def test_a_disc_of_radius_1e300_is_an_error_naming_the_domain(tmp_path):
    error = failed(tmp_path, DISC.format(radius=1e300, spacing=1e299))
    assert error["key"] == "problem.domain" and "radius 1e+300" in error["message"]


def test_shapes_nested_too_deeply_are_an_error_naming_the_domain(tmp_path):
    shape = '{ shape = "disc", center = [0.0, 0.0], radius = 1.0 }'
    for _ in range(150):
        shape = f'{{ shape = "union", operands = [{shape}, {{ shape = "disc", center = [0.0, 0.0], radius = 1.0 }}] }}'
    text = DISC.format(radius=1.0, spacing=0.1).replace(
        'domain = { shape = "disc", center = [0.0, 0.0], radius = 1.0 }', f"domain = {shape}"
    )
    error = failed(tmp_path, text)
    assert error["key"].startswith("problem.domain.operands[0]") and "nested more than" in error["message"]


def test_a_scene_dict_nested_past_the_recursion_limit_is_a_value_error():
    shape = {"shape": "disc", "center": [0.0, 0.0], "radius": 1.0}
    for _ in range(1500):
        shape = {"shape": "union", "operands": [shape, dict(shape)]}
    scene = {"problem": {"dim": 2, "rhs": "0", "domain": shape, "boundary": {}}, "particles": {"spacing": 0.1}}
    with pytest.raises(ValueError, match="problem.domain"):
        sphkit.scene.scene_from_dict(scene)


def test_a_union_of_1500_shapes_parses(tmp_path):
    operands = [
        {"shape": "disc", "center": [float(k), 0.0], "radius": 0.6, "rename": {"outer": f"o{k}"}} for k in range(1500)
    ]
    scene = {
        "problem": {"dim": 2, "rhs": "0", "domain": {"shape": "union", "operands": operands},
                    "boundary": {f"o{k}": {"dirichlet": "0"} for k in range(1500)}},
        "particles": {"spacing": 0.5},
    }  # fmt: skip
    assert len(sphkit.scene.scene_from_dict(scene).problem.parts) == 1500


MESH_SCENE = (
    '[problem]\ndim = 2\nrhs = "0"\ndomain = {{ shape = "mesh", path = "{name}" }}\n'
    '[problem.boundary]\nboundary = {{ dirichlet = "0" }}\n'
)


@pytest.mark.parametrize(
    "name, content, says",
    [
        ("empty.vtk", b"", "Illegal VTK header"),
        ("garbage.vtk", bytes(range(256)) * 3, "meshio cannot read"),
        ("header.vtk", b"# vtk DataFile Version 4.2\nx\nASCII\nDATASET FOO\n", "FOO"),
        ("nothing.msh", b"garbage\n", "meshio cannot read"),
        ("no_suffix", b"x", "ReadError"),
    ],
)
def test_an_unreadable_mesh_file_is_one_error_naming_the_path(tmp_path, name, content, says):
    pytest.importorskip("meshio")
    (tmp_path / name).write_bytes(content)
    error = failed(tmp_path, MESH_SCENE.format(name=name))
    assert error["key"] == "problem.domain.path" and name in error["message"] and says in error["message"]


def test_ctrl_c_during_a_run_is_a_short_message_and_status_130(tmp_path, monkeypatch):
    def interrupted(scene, **options):
        raise KeyboardInterrupt

    monkeypatch.setattr(sphkit.scene, "solve_scene", interrupted)
    path = tmp_path / "s.toml"
    path.write_text(BASE)
    rc, out, err = run_cli(["run", str(path)])
    assert rc == INTERRUPTED == 130 and out == "" and err.strip().endswith("interrupted")
    rc, out, err = run_cli(["run", str(path), "--json"])
    assert rc == 130 and json.loads(out)["error"] == {
        "type": "KeyboardInterrupt",
        "message": "interrupted",
        "key": None,
    }


def test_a_failure_no_check_foresaw_is_still_one_line(tmp_path, monkeypatch):
    def broken(scene, **options):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(sphkit.scene, "solve_scene", broken)
    error = failed(tmp_path, BASE)
    assert error == {"type": "ZeroDivisionError", "message": "float division by zero", "key": None}


def test_a_full_disk_while_writing_the_output_folder_is_one_error(tmp_path, monkeypatch):
    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(Path, "write_text", full)
    path = tmp_path / "s.toml"
    path.write_bytes(BASE.encode())
    rc, out, err = run_cli(["run", str(path), "--json", "--out", str(tmp_path / "out")])
    assert rc == 2 and "No space left on device" in err and "Traceback" not in err
    assert json.loads(out)["error"]["type"] == "OSError"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("json_flag", [[], ["--json"]])
def test_a_full_disk_on_stdout_is_one_line_and_status_2(tmp_path, json_flag):
    path = tmp_path / "s.toml"
    path.write_text(BASE)
    code = "import sys; from sphkit.cli import console; sys.argv = ['sphkit', *sys.argv[1:]]; sys.exit(console())"
    with open("/dev/full", "w") as full:
        done = subprocess.run(
            [sys.executable, "-c", code, "run", str(path), *json_flag],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONPATH": str(Path(sphkit.scene.__file__).parent.parent)},
            timeout=120,
        )
    assert done.returncode == 2 and "No space left on device" in done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
