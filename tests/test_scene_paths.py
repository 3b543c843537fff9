"""A scene's mesh file: its relative path starts from the scene file's folder, and a path that
leaves that folder (absolute elsewhere, ``..``, a link out) is refused unless the caller allows
it (``sphkit run --allow-outside-paths``, ``allow_outside_paths=True``)."""

from __future__ import annotations

import json

import pytest
from test_geometry import _square_mesh
from test_scenes import run_cli

from sphkit.scene import load_scene, scene_from_dict

pytest.importorskip("meshio")

SCENE = (
    '[problem]\ndim = 2\nrhs = "0"\nexact = "0"\ndomain = {{ shape = "mesh", path = "{path}" }}\n[problem.boundary]\n'
    + "".join(f'{side} = {{{{ dirichlet = "0" }}}}\n' for side in ("south", "east", "north", "west"))
    + "[kernel]\nhdx = 2.0\n"
)


@pytest.fixture
def folders(tmp_path):
    """(the scene's folder, a folder beside it holding the mesh square.msh); the scene's folder
    holds meshes/square.msh too."""
    scenes, other = tmp_path / "scenes", tmp_path / "other"
    (scenes / "meshes").mkdir(parents=True)
    other.mkdir()
    _square_mesh(str(scenes / "meshes" / "square.msh"), m=5)
    _square_mesh(str(other / "square.msh"), m=5)
    return scenes, other


def test_a_relative_mesh_path_starts_from_the_scene_files_folder(folders, tmp_path, monkeypatch):
    scenes, other = folders
    (scenes / "s.toml").write_text(SCENE.format(path="meshes/square.msh"))
    monkeypatch.chdir(other)  # not the scene's folder
    assert load_scene(str(scenes / "s.toml")).particles is not None
    rc, out, _ = run_cli(["run", str(scenes / "s.toml"), "--json"])
    assert rc == 0 and json.loads(out)["n_unknowns"] == 25


@pytest.mark.parametrize("where", ["../other/square.msh", "meshes/../../other/square.msh", "absolute", "link"])
def test_a_mesh_path_leaving_the_scene_folder_is_refused_unless_allowed(folders, where):
    scenes, other = folders
    if where == "absolute":
        where = str(other / "square.msh")
    elif where == "link":
        (scenes / "link.msh").symlink_to(other / "square.msh")
        where = "link.msh"
    scene = scenes / "s.toml"
    scene.write_text(SCENE.format(path=where))
    with pytest.raises(ValueError, match="allow-outside-paths") as info:
        load_scene(scene)
    message = str(info.value)
    assert message.startswith("problem.domain.path: ") and repr(where) in message and str(scenes) in message
    rc, out, err = run_cli(["run", str(scene), "--json"])
    error = json.loads(out)["error"]
    assert rc == 2 and error["key"] == "problem.domain.path" and "--allow-outside-paths" in err
    assert load_scene(scene, allow_outside_paths=True).particles is not None
    rc, out, _ = run_cli(["run", str(scene), "--json", "--allow-outside-paths"])
    assert rc == 0 and json.loads(out)["n_unknowns"] == 25


def test_a_scene_without_a_file_reads_meshes_from_the_current_folder(folders, monkeypatch):
    scenes, other = folders
    monkeypatch.chdir(scenes)
    text = SCENE.format(path="meshes/square.msh")
    assert load_scene(text).particles is not None
    outside = SCENE.format(path=str(other / "square.msh"))
    with pytest.raises(ValueError, match="outside the current folder"):
        load_scene(outside)
    assert load_scene(outside, allow_outside_paths=True).particles is not None
    import tomllib

    data = tomllib.loads(outside)
    with pytest.raises(ValueError, match=r"problem.domain.path: .*allow_outside_paths=True"):
        scene_from_dict(data)
    assert scene_from_dict(data, allow_outside_paths=True).particles is not None
    assert scene_from_dict(data, folder=other).particles is not None  # the scene's folder holds it


def test_the_flag_is_in_the_help():
    _, out, _ = run_cli_help()
    assert "--allow-outside-paths" in out


def run_cli_help():
    import contextlib
    import io

    from sphkit.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as info:
        main(["run", "--help"])
    return info.value.code, out.getvalue(), ""
