"""Results saved for ParaView (sphkit.output through meshio): what is written is read back value
for value, for steady solves (.vtu, .xdmf), time series (.pvd, .xdmf) and `sphkit run --out`."""

from __future__ import annotations

import importlib.util
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import sphkit
from sphkit import Condition, Method, Problem, geometry
from sphkit.cli import main

meshio = pytest.importorskip("meshio")

EXAMPLES = Path(__file__).parent.parent / "examples"
HAS_H5PY = importlib.util.find_spec("h5py") is not None


def poisson_2d(exact: bool = True) -> Problem:
    """-lap u = 2 pi^2 u on the unit square, u = sin(pi x) sin(pi y), zero on the walls (the
    exact solution given when `exact`)."""

    def u(p):
        return np.sin(np.pi * p[:, 0]) * np.sin(np.pi * p[:, 1])

    walls = {side: Condition("dirichlet", 0.0) for side in ("left", "right", "bottom", "top")}
    return Problem(
        2, [(0, 1), (0, 1)], a=-1.0, rhs=lambda p: 2 * np.pi**2 * u(p), boundary=walls, exact=u if exact else None
    )


def expected_boundary(particles, parts) -> tuple[np.ndarray, np.ndarray]:
    """Per particle: the lowest part index of its boundary entries (-1 for none) and the
    normalised sum of their normals (zero for none), from the particles' BoundaryNodes."""
    nodes = particles.boundary_nodes(parts)
    n, dim = particles.points.shape
    part, normal = np.full(n, -1), np.zeros((n, 3))
    for i in range(n):
        mine = np.flatnonzero(nodes.index == i)
        if mine.size:
            part[i] = nodes.part[mine].min()
            total = nodes.normals[mine].sum(axis=0)
            normal[i, :dim] = total / np.linalg.norm(total)
    return part, normal


def check_read_back(mesh, res, parts) -> None:
    """`mesh` (read back) holds `res`'s particles, solution and boundary, value for value."""
    n, dim = res.points.shape
    assert mesh.points.shape == (n, 3)
    assert np.array_equal(mesh.points[:, :dim], res.points) and not mesh.points[:, dim:].any()
    assert [(c.type, len(c.data)) for c in mesh.cells] == [("vertex", n)]
    assert np.array_equal(mesh.cells[0].data[:, 0], np.arange(n))
    data = mesh.point_data
    assert set(data) == {"u", "exact", "error", "part", "normal", "volume"}
    assert np.array_equal(data["u"], res.u)
    assert np.array_equal(data["exact"], res.exact)
    assert np.array_equal(data["error"], res.u - res.exact)
    assert np.abs(data["error"]).max() == res.errors["max"]
    part, normal = expected_boundary(res.particles, parts)
    assert np.array_equal(data["part"], part)
    np.testing.assert_allclose(data["normal"], normal, rtol=0, atol=1e-15)
    assert np.array_equal(data["volume"], res.particles.volumes)


def test_a_2d_solve_saved_as_vtu_reads_back_value_for_value(tmp_path):
    prob = poisson_2d()
    res = sphkit.solve_bvp(prob, Method(n=9, hdx=1.5))
    path = res.save(tmp_path / "poisson")
    assert path == tmp_path / "poisson.vtu" and path.is_file()  # .vtu by default
    mesh = meshio.read(path)
    check_read_back(mesh, res, prob.parts)
    # the four walls and four corners (diagonal normals), 7 x 7 inside
    part = mesh.point_data["part"].reshape(9, 9)
    assert (part[1:-1, 1:-1] == -1).all() and (part[0] == 0).all() and (part[-1, 1:-1] == 1).all()
    assert mesh.point_data["normal"][0] == pytest.approx([-(0.5**0.5), -(0.5**0.5), 0.0])


def test_a_1d_solve_is_padded_to_three_coordinates(tmp_path):
    prob = Problem(
        1,
        [(0, np.pi)],
        rhs=lambda p: np.sin(p[:, 0]),
        boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)},
        exact=lambda p: -np.sin(p[:, 0]),
    )
    res = sphkit.solve_bvp(prob, Method(n=21, hdx=2.0, degree=3))
    mesh = meshio.read(res.save(tmp_path / "line.vtu"))
    check_read_back(mesh, res, prob.parts)
    normal = mesh.point_data["normal"]
    assert normal[0].tolist() == [-1.0, 0.0, 0.0] and normal[-1].tolist() == [1.0, 0.0, 0.0]
    assert mesh.point_data["part"][[0, -1]].tolist() == [0, 1]


def test_generated_particles_keep_their_parts_and_normals(tmp_path):
    plate = geometry.Box([0, 0], [1, 1]) - geometry.Disc([0.5, 0.5], 0.25).rename(outer="hole")
    u = lambda p: p[:, 0] + 2 * p[:, 1]  # noqa: E731
    prob = Problem(2, plate, rhs=0.0, boundary={part: Condition("dirichlet", u) for part in plate.parts}, exact=u)
    res = sphkit.solve_bvp(prob, Method(spacing=0.1, hdx=2.0))
    assert res.particles.boundary is not None
    mesh = meshio.read(res.save(tmp_path / "plate.vtu"))
    check_read_back(mesh, res, prob.parts)
    hole = mesh.point_data["part"] == plate.parts.index("hole")
    radial = mesh.points[hole, :2] - 0.5
    # outward from the plate: into the hole, toward its centre
    np.testing.assert_allclose(
        mesh.point_data["normal"][hole, :2], -radial / np.linalg.norm(radial, axis=1)[:, None], atol=1e-6
    )


def test_a_solve_without_an_exact_solution_writes_no_error(tmp_path):
    res = sphkit.solve_bvp(poisson_2d(exact=False), Method(n=7, hdx=1.5), estimate=False)
    mesh = meshio.read(res.save(tmp_path / "s.vtu"))
    assert set(mesh.point_data) == {"u", "part", "normal", "volume"} and np.array_equal(mesh.point_data["u"], res.u)


def test_unsupported_suffixes_and_a_missing_meshio_are_clear_errors(tmp_path, monkeypatch):
    res = sphkit.solve_bvp(poisson_2d(), Method(n=7, hdx=1.5))
    for name in ("s.csv", "s.pvd", "s.vtk"):
        with pytest.raises(ValueError, match=r"^path: unsupported suffix .*\.vtu, \.xdmf"):
            res.save(tmp_path / name)
    with pytest.raises(TypeError, match="path must be"):
        res.save(3)
    run = sphkit.evolve(heat(), Method(n=11, hdx=2.0), 0.1, dt=0.05)
    with pytest.raises(ValueError, match=r"^path: unsupported suffix '\.vtu'.*\.pvd, \.xdmf"):
        run.save(tmp_path / "run.vtu")
    assert not list(tmp_path.iterdir())
    monkeypatch.setitem(sys.modules, "meshio", None)  # import meshio raises ImportError
    with pytest.raises(ImportError, match=r"pip install \"sphkit\[mesh\]\""):
        res.save(tmp_path / "s.vtu")
    with pytest.raises(ImportError, match=r"sphkit\[mesh\]"):
        run.save(tmp_path / "run.pvd")


def test_a_2d_solve_saved_as_xdmf(tmp_path):
    res = sphkit.solve_bvp(poisson_2d(), Method(n=7, hdx=1.5))
    if not HAS_H5PY:
        with pytest.raises(ImportError, match="needs h5py"):
            res.save(tmp_path / "s.xdmf")
        return
    mesh = meshio.read(res.save(tmp_path / "s.xdmf"))
    check_read_back(mesh, res, poisson_2d().parts)


def heat() -> Problem:
    """u_t = u'' + x on (0, 1), u = exp(-pi^2 t) sin(pi x) + x t (u(1) = t)."""
    return Problem(
        1,
        [(0, 1)],
        rhs=lambda p, t: p[:, 0],
        boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", lambda p, t: t + 0 * p[:, 0])},
        exact=lambda p, t: np.exp(-(np.pi**2) * t) * np.sin(np.pi * p[:, 0]) + p[:, 0] * t,
        initial=lambda p: np.sin(np.pi * p[:, 0]),
    )


def read_pvd(path: Path) -> list[tuple[float, Path]]:
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(float(d.get("timestep")), path.parent / d.get("file")) for d in root.iter("DataSet")]


def test_a_time_run_saved_as_pvd_has_one_vtu_per_output_time(tmp_path):
    prob = heat()
    run = sphkit.evolve(prob, Method(n=21, hdx=2.0), 0.2, dt=0.01, outputs=[0.05, 0.1, 0.2])
    assert run.exact_history is not None and np.array_equal(run.exact_history[-1], run.exact)
    path = run.save(tmp_path / "heat")
    assert path == tmp_path / "heat.pvd"
    steps = read_pvd(path)
    assert [t for t, _ in steps] == run.t.tolist() == pytest.approx([0.0, 0.05, 0.1, 0.2])
    assert [f.name for _, f in steps] == [f"heat_{k:04d}.vtu" for k in range(4)]
    for k, (t, file) in enumerate(steps):
        mesh = meshio.read(file)
        assert np.array_equal(mesh.points[:, 0], run.points[:, 0]) and not mesh.points[:, 1:].any()
        assert np.array_equal(mesh.point_data["u"], run.history[k])
        exact = prob.exact(run.points, t)
        assert np.array_equal(mesh.point_data["exact"], exact)
        assert np.array_equal(mesh.point_data["error"], run.history[k] - exact)
        assert mesh.point_data["part"][[0, 1, -1]].tolist() == [0, -1, 1]
    assert np.array_equal(mesh.point_data["u"], run.u)  # the last output is t_end


def test_a_time_run_saved_as_xdmf_is_one_series(tmp_path):
    run = sphkit.evolve(heat(), Method(n=11, hdx=2.0), 0.1, dt=0.025, outputs=[0.05, 0.1])
    path = run.save(tmp_path / "heat.xdmf")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["heat.xdmf"]  # data inline
    reader = meshio.xdmf.TimeSeriesReader(path)
    points, cells = reader.read_points_cells()
    assert np.array_equal(points[:, 0], run.points[:, 0]) and cells[0].type == "vertex"
    assert reader.num_steps == len(run.t) == 3
    for k in range(reader.num_steps):
        t, data, _ = reader.read_data(k)
        assert t == run.t[k]
        assert np.array_equal(data["u"], run.history[k]) and np.array_equal(data["exact"], run.exact_history[k])


def run_cli(argv, capsys) -> tuple[int, str, str]:
    rc = main(argv)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_sphkit_run_out_writes_solution_vtu(tmp_path, capsys):
    out = tmp_path / "sine"
    rc, _, err = run_cli(["run", str(EXAMPLES / "sine_1d.toml"), "--out", str(out)], capsys)
    assert rc == 0, err
    mesh = meshio.read(out / "solution.vtu")
    table = np.loadtxt(out / "solution.csv", delimiter=",", skiprows=1)  # x, u, exact, error
    assert np.array_equal(mesh.points[:, 0], table[:, 0]) and not mesh.points[:, 1:].any()
    for column, name in enumerate(("u", "exact", "error"), start=1):
        assert np.array_equal(mesh.point_data[name], table[:, column])
    # ghosts: cell-centred particles, none on a wall
    assert (mesh.point_data["part"] == -1).all() and not mesh.point_data["normal"].any()


def test_sphkit_run_out_writes_a_series_for_a_time_dependent_scene(tmp_path, capsys):
    out = tmp_path / "heat"
    rc, _, err = run_cli(["run", str(EXAMPLES / "heat_1d.toml"), "--out", str(out)], capsys)
    assert rc == 0, err
    steps = read_pvd(out / "solution.pvd")
    assert [t for t, _ in steps] == pytest.approx([0.0, 0.1, 0.25, 0.5])
    last = meshio.read(steps[-1][1])
    table = np.loadtxt(out / "solution.csv", delimiter=",", skiprows=1)  # x, u, exact, error at t_end
    assert np.array_equal(last.point_data["u"], table[:, 1])
    assert np.array_equal(last.point_data["error"], table[:, 3])


def test_sphkit_run_out_without_meshio_writes_the_rest_and_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "meshio", None)
    scene = tmp_path / "line.toml"
    scene.write_text(
        '[problem]\ndim = 1\ndomain = [[0.0, 1.0]]\nrhs = "2"\nexact = "x*x"\n'
        '[problem.boundary]\nleft = { dirichlet = "0" }\nright = { dirichlet = "1" }\n[particles]\nn = 11\n'
    )
    rc, _, err = run_cli(["run", str(scene), "--out", str(tmp_path / "o")], capsys)
    assert rc == 0 and "no ParaView files" in err and "sphkit[mesh]" in err
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["report.json", "solution.csv"]
