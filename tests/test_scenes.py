"""Scenes: safe expressions, strict schema validation, `built` lists and `sphkit run`."""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from sphkit.cli import main
from sphkit.expressions import compile_expression
from sphkit.scene import load_scene, run_scene, scene_from_dict

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.toml"))

BASE = """
[problem]
dim = 1
domain = [[0.0, 3.141592653589793]]
rhs = "sin(x)"
exact = "-sin(x)"

[problem.boundary]
left = { dirichlet = "0" }
right = { dirichlet = "0" }

[particles]
n = 60
"""


def scene_dict(**tables) -> dict:
    """The base scene as a dict with `tables` merged in (a None value deletes the key)."""
    import tomllib

    d = tomllib.loads(BASE)
    for dotted, value in tables.items():
        *path, last = dotted.split("__")
        node = d
        for p in path:
            node = node.setdefault(p, {})
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
    return d


def run_cli(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


# --- expressions -------------------------------------------------------------------------


def test_expression_values_match_numpy():
    x = np.linspace(0.1, 2.0, 7)
    f = compile_expression("sin(pi*x)**2 + exp(-x)/sqrt(x) - abs(x - 1) + e % 2", "k", 1)
    want = np.sin(np.pi * x) ** 2 + np.exp(-x) / np.sqrt(x) - np.abs(x - 1) + math.e % 2
    np.testing.assert_allclose(f(x.reshape(-1, 1)), want, rtol=1e-14)
    g = compile_expression("x*y - z + maximum(x, y)", "k", 3)
    p = np.array([[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0]])
    np.testing.assert_allclose(g(p), [1 * 2 - 3 + 2, -0.5 - 0 + 0.5])


def test_number_is_a_constant_field():
    f = compile_expression(2.5, "k", 2)
    assert np.all(f(np.zeros((4, 2))) == 2.5)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("__import__('os').system('echo hi')", "not allowed"),
        ("x.__class__", "Attribute"),
        ("(lambda: 1)()", "not allowed"),
        ("[x for x in range(3)]", "ListComp"),
        ("x[0]", "Subscript"),
        ("open('f')", "open"),
        ("sin(x=1)", "keyword"),
        ("foo + 1", "unknown name 'foo'"),
        ("'text'", "real numbers"),
        ("1j", "real numbers"),
        ("x < 1", "Compare"),
        ("x if x else 1", "IfExp"),
        ("sin", "function"),
        ("sin(x, x)", "argument"),
        ("", "empty"),
        ("1 +", "cannot parse"),
        ("(" * 300 + "x" + ")" * 300, "problem.rhs"),
        ("x" + "+x" * 2000, "longer"),
    ],
)
def test_hostile_or_bad_expressions_are_rejected_naming_the_key(text, fragment):
    with pytest.raises(ValueError) as info:
        compile_expression(text, "problem.rhs", 1)
    assert str(info.value).startswith("problem.rhs")
    assert fragment in str(info.value)


def test_huge_power_is_float_and_rejected_not_hung():
    f = compile_expression("9**9**9", "problem.rhs", 1)
    with pytest.raises(ValueError, match="not finite"):
        f(np.zeros((2, 1)))


def test_coordinate_outside_dimension_names_the_key():
    with pytest.raises(ValueError, match=r"problem.exact: coordinate 'y' does not exist in 1D"):
        compile_expression("x + y", "problem.exact", 1)


# --- schema ------------------------------------------------------------------------------


def test_load_base_scene_defaults():
    s = load_scene(BASE)
    assert (s.problem.a, s.problem.b, s.problem.c) == (1.0, 0.0, 0.0)
    assert (s.method.form, s.method.degree, s.method.boundary, s.method.solver) == ("corrected", 3, "rows", "auto")


@pytest.mark.parametrize(
    "tables, key",
    [
        ({"problem__foo": 1}, "problem.foo"),
        ({"extra": {}}, "extra"),
        ({"particles__spacing": 0.1}, "particles.spacing"),
        ({"problem__rhs": None}, "problem.rhs"),
        ({"problem__dim": None}, "problem.dim"),
        ({"particles__n": None}, "particles.n"),
        ({"problem__boundary__right": None}, "problem.boundary.right"),
        ({"problem__boundary__top": {"dirichlet": "0"}}, "problem.boundary.top"),
        ({"problem__boundary__left": {"robin": "0"}}, "problem.boundary.left"),
        ({"problem__boundary__left": {"dirichlet": "q"}}, "problem.boundary.left.dirichlet"),
        ({"problem__rhs": "__import__('os')"}, "problem.rhs"),
        ({"problem__dim": 4}, "problem.dim"),
        ({"problem__dim": 2}, "problem.domain"),
        ({"problem__domain": [[1.0, 0.0]]}, "problem.domain[0]"),
        ({"problem__a": 0.0}, "problem.a"),
        ({"problem__c": "1"}, "problem.c"),
        ({"particles__n": 2}, "particles.n"),
        ({"particles__n": 10.5}, "particles.n"),
        ({"particles__layout": "hexagonal"}, "particles.layout"),
        ({"particles__jitter": 0.2}, "particles.jitter"),
        ({"kernel__name": "nope"}, "kernel.name"),
        ({"kernel__hdx": -1.0}, "kernel.hdx"),
        ({"kernel__radius": 2.0}, "kernel.radius"),
        ({"operator__laplacian": "fancy"}, "operator.laplacian"),
        ({"operator__laplacian": "brookshaw", "operator__degree": 5}, "operator.degree"),
        ({"operator__laplacian": "corrected5", "operator__degree": 7}, "operator.degree"),
        ({"operator__boundary": "mirror"}, "operator.boundary"),
        ({"solver__name": "multigrid"}, "solver.name"),
        ({"solver__rtol": 0}, "solver.rtol"),
        ({"solver__rtol": "small"}, "solver.rtol"),
        ({"solver__preconditioner": "ilu"}, "solver.preconditioner"),
        ({"solver__tol": 1e-8}, "solver.tol"),
    ],
)
def test_bad_scenes_fail_naming_the_key(tables, key):
    with pytest.raises((ValueError, TypeError)) as info:
        scene_from_dict(scene_dict(**tables))
    assert key in str(info.value)


def test_b_in_2d_must_be_a_vector():
    d = scene_dict(problem__dim=2, problem__domain=[[0.0, 1.0], [0.0, 1.0]], problem__b=1.0, problem__rhs="0")
    d["problem"]["boundary"].update(bottom={"dirichlet": 0}, top={"dirichlet": 0})
    with pytest.raises(ValueError, match="problem.b"):
        scene_from_dict(d)
    d["problem"]["b"] = [1.0, 0.0]
    assert scene_from_dict(d).problem.b == (1.0, 0.0)


def test_corrected_degree_spellings():
    assert scene_from_dict(scene_dict(operator__laplacian="corrected5")).method.degree == 5
    assert scene_from_dict(scene_dict(operator__degree=7)).method.degree == 7


def test_bad_toml_and_missing_file():
    with pytest.raises(ValueError, match="TOML"):
        load_scene("[problem\n")
    with pytest.raises(ValueError, match="does not exist"):
        load_scene("no/such/scene.toml")


# --- built: a scene builds only what it needs ------------------------------------------------


def built_of(**tables) -> list[dict]:
    """The records (stage, details, text) of what the scene built."""
    return run_scene(scene_from_dict(scene_dict(**tables)))["built"]


def stage(built, name) -> list[dict]:
    return [r["details"] for r in built if r["stage"] == name]


def test_built_corrected_rows_1d():
    built = built_of(particles__n=200)
    assert [r["stage"] for r in built] == ["plan", "particles", "neighbours", "operators", "boundary", "solve"]
    assert stage(built, "particles") == [
        {"count": 200, "layout": "lattice", "nodes": "boundary", "dim": 1, "spacing": pytest.approx(np.pi / 199)}
    ]
    assert stage(built, "neighbours")[0]["purpose"] == "equations"
    (op,) = stage(built, "operators")
    assert op == {"form": "corrected", "degree": 3, "terms": ["lap"], "kernel_orders": [0], "rows": 198}
    assert stage(built, "boundary") == [{"kind": "dirichlet", "rows": 2}]
    assert stage(built, "solve")[0]["solver"] == "band_lu"  # a 1D operator on sorted particles is a band
    # str() of a record is its text
    assert built[3]["text"] == "operator: corrected (degree 3) for lap; kernel orders [0]"


def test_tiny_systems_factorise_densely():
    from sphkit.linalg import DENSE_MAX_N

    assert stage(built_of(particles__n=DENSE_MAX_N), "solve")[0]["solver"] == "dense_lu"
    assert stage(built_of(particles__n=DENSE_MAX_N + 1), "solve")[0]["solver"] == "band_lu"
    assert stage(built_of(particles__n=DENSE_MAX_N + 1, solver__name="sparse_lu"), "solve")[0]["solver"] == "sparse_lu"


def test_built_brookshaw_needs_first_derivative_only():
    built = built_of(operator__laplacian="brookshaw", operator__boundary="ghost")
    (op,) = stage(built, "operators")
    assert (op["form"], op["terms"], op["kernel_orders"]) == ("brookshaw", ["lap"], [1])
    assert stage(built, "particles")[1]["ghosts"] > 0
    assert stage(built, "boundary") == [{"treatment": "ghost", "ghosts": stage(built, "particles")[1]["ghosts"]}]


def test_built_direct_1d_second_derivative_only_no_gradient_without_b():
    (op,) = stage(built_of(operator__laplacian="direct"), "operators")
    assert (op["terms"], op["kernel_orders"]) == (["lap"], [2])
    (op,) = stage(built_of(operator__laplacian="direct", problem__b=1.0, problem__rhs="cos(x) + sin(x)"), "operators")
    assert (op["terms"], op["kernel_orders"]) == (["lap", "grad"], [1, 2])


def test_built_identity_and_gradient_only_when_asked():
    (op,) = stage(built_of(problem__c=-1.0, problem__rhs="2*sin(x)"), "operators")
    assert (op["terms"], op["kernel_orders"]) == (["lap", "identity"], [0])


def test_built_neumann_rows_record_their_normal_derivative():
    built = built_of(problem__boundary__right={"neumann": "-cos(pi)"}, kernel__hdx=2.0)
    ops = stage(built, "operators")
    assert [o["form"] for o in ops] == ["corrected", "normal derivative"]
    # the one-sided row's own h: (degree + 2) particles on one side over the support (2 h)
    assert ops[1] == {
        "form": "normal derivative",
        "degree": 3,
        "hdx": 2.5,
        "rows": 1,
        "closed": True,
        "kernel_orders": [0],
    }
    neumann = {"kind": "neumann", "rows": 1, "degree": 3, "closed": True}
    assert stage(built, "boundary") == [{"kind": "dirichlet", "rows": 1}, neumann]


def test_built_2d_ghosts():
    d = scene_dict(
        problem__dim=2,
        problem__domain=[[0.0, 1.0], [0.0, 1.0]],
        problem__rhs="-2*pi**2*sin(pi*x)*sin(pi*y)",
        problem__exact="sin(pi*x)*sin(pi*y)",
        particles__n=20,
        operator__boundary="ghost",
    )
    d["problem"]["boundary"].update(bottom={"dirichlet": 0}, top={"dirichlet": 0})
    report = run_scene(scene_from_dict(d))
    particles = stage(report["built"], "particles")
    assert (particles[0]["count"], particles[0]["nodes"], particles[0]["dim"]) == (400, "cell", 2)
    assert particles[1]["ghosts"] > 0
    assert report["errors"]["max"] < 0.05


# --- running -----------------------------------------------------------------------------------


def test_run_json_reports_errors_that_match_a_known_accuracy(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(BASE)
    rc, out, _ = run_cli(["run", str(path), "--json"])
    assert rc == 0
    report = json.loads(out)
    for key in ("n", "dim", "kernel", "errors", "times", "backward_error", "condition", "warnings", "built"):
        assert key in report
    assert report["n"] == 60 and report["dim"] == 1
    # degree-3 corrected on 60 nodes: second order, error about (pi/59)^2 / 12 and well above 1e-12
    assert 1e-7 < report["errors"]["max"] < 1e-2
    assert report["times"]["total"] >= max(v for k, v in report["times"].items() if k != "total")
    assert report["backward_error"] < 1e-8
    assert set(report["times"]) == {"plan", "particles", "neighbours", "operators", "boundary", "solve", "total"}
    assert all(set(r) == {"stage", "details", "text"} for r in report["built"])
    assert 1 <= report["condition"] < 1e12


def test_run_without_exact_reports_only_the_estimate(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(BASE.replace('exact = "-sin(x)"\n', ""))
    rc, out, _ = run_cli(["run", str(path), "--json"])
    errors = json.loads(out)["errors"]
    assert rc == 0 and set(errors) == {"estimate", "estimate_l2"}
    assert 0 < errors["estimate"] < 1e-3  # u'' = sin x at n = 60, degree 3: the error is about 2e-4


def test_run_bad_scene_exits_2_naming_the_key(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(BASE.replace("right = {", "top = {"))
    rc, out, err = run_cli(["run", str(path)])
    assert rc == 2 and out == ""
    assert "problem.boundary.top" in err


def test_run_singular_scene_is_an_error_not_nan(tmp_path):
    path = tmp_path / "s.toml"
    text = (
        BASE.replace('left = { dirichlet = "0" }', 'left = { neumann = "0" }')
        .replace('right = { dirichlet = "0" }', 'right = { neumann = "0" }')
        .replace('"sin(x)"', '"0"')
        .replace('exact = "-sin(x)"\n', "")
    )
    path.write_text(text + "\n[kernel]\nhdx = 2.0\n")
    rc, _, err = run_cli(["run", str(path)])
    assert rc == 2 and "singular" in err


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_examples_run(path):
    assert len(EXAMPLES) >= 4
    rc, out, err = run_cli(["run", str(path), "--json"])
    assert rc == 0, err
    report = json.loads(out)
    assert report["errors"]["max"] < 0.05
    assert not report["warnings"]


def test_run_plot_draws_a_figure_and_refuses_1d(tmp_path):
    png = tmp_path / "plate.png"
    rc, out, err = run_cli(["run", str(EXAMPLES[0].parent / "disc_2d.toml"), "--plot", str(png)])
    assert rc == 0, err
    assert "particles (advancing front, spacing 0.02)" in out
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    rc, _, err = run_cli(["run", str(EXAMPLES[0].parent / "sine_1d.toml"), "--plot", str(tmp_path / "x.png")])
    assert rc == 2 and "--plot draws 2D and 3D problems" in err


def test_scene_files_are_found_and_read_whatever_their_name_and_encoding(tmp_path):
    text = (EXAMPLES[0].parent / "sine_1d.toml").read_text()
    for name, data in [
        ("scene.txt", text.encode()),
        ("SCENE.TOML", text.encode()),
        ("bom.toml", b"\xef\xbb\xbf" + text.encode()),
    ]:
        (tmp_path / name).write_bytes(data)
        assert load_scene(str(tmp_path / name)).problem.dim == 1
    (tmp_path / "latin.toml").write_bytes(text.encode() + b"\n# caf\xe9\n")
    (tmp_path / "dir.toml").mkdir()
    cases = [
        (str(tmp_path / "latin.toml"), r"is not UTF-8 text \(byte 0xe9"),
        (str(tmp_path / "dir.toml"), "is not a regular file"),
        (str(tmp_path / "scene.txt") + " ", r"does not exist \(the name ends in a space\)"),
        ("a = " + "[" * 3000 + "]" * 3000, "nested too deeply"),
    ]
    for source, match in cases:
        with pytest.raises(ValueError, match=match):
            load_scene(source)


#: the least a 1D scene needs, as a dict
MINIMAL_1D = {
    "problem": {
        "dim": 1,
        "domain": [[0, 1]],
        "rhs": "0",
        "boundary": {"left": {"dirichlet": "0"}, "right": {"dirichlet": "0"}},
    }
}


def test_huge_numbers_in_scenes_are_errors_naming_the_key():
    base = MINIMAL_1D
    with pytest.raises(ValueError, match="problem.rhs: the number 9999.* is too large for float64"):
        scene_from_dict({**base, "problem": {**base["problem"], "rhs": "9" * 400 + " + x"}})
    with pytest.raises(ValueError, match=r"particles.seed: 1000.* is too large \(at most 18446744073709551615\)"):
        scene_from_dict({**base, "particles": {"n": 10, "layout": "jittered", "seed": 10**400}})
    with pytest.raises(ValueError, match="problem.rhs: the number"):
        scene_from_dict({**base, "problem": {**base["problem"], "rhs": 10**400}})


def test_kernel_options_take_booleans_and_strings():
    base = MINIMAL_1D
    scene = scene_from_dict(
        {**base, "particles": {"n": 20}, "kernel": {"name": "gaussian", "options": {"renormalise": True}}}
    )
    assert scene.method.kernel_options == {"renormalise": True}
    scene = scene_from_dict(
        {**base, "particles": {"n": 20}, "kernel": {"name": "w_eps", "options": {"normalisation": "paper"}}}
    )
    assert scene.method.kernel_options == {"normalisation": "paper"}


def test_bad_output_folders_are_refused_before_any_work(tmp_path):
    (tmp_path / "file").write_text("x")
    for out, match in [
        (str(tmp_path / "file"), "exists and is not a folder"),
        ("", "give a folder name"),
        ("/proc/sphkit", "cannot write there"),
    ]:
        for command in ("stability", "kernels", "paper"):
            rc, _, err = run_cli([command, "--out", out] + (["--quick"] if command != "kernels" else []))
            assert rc == 2 and match in err, (command, out, err)


def test_a_scene_title_cannot_send_escape_sequences_to_the_terminal(tmp_path):
    text = (EXAMPLES[0].parent / "sine_1d.toml").read_text()
    path = tmp_path / "title.toml"
    path.write_text(
        'title = "\\u001b[31mred\\u001b[0m"\n'
        + "\n".join(line for line in text.splitlines() if not line.startswith("title"))
    )
    rc, out, err = run_cli(["run", str(path)])
    assert rc == 0, err
    assert "\x1b" not in out and out.startswith("\\x1b[31mred\\x1b[0m")


def test_neumann_sides_work_at_the_default_h_in_1d_2d_and_3d():
    """A one-sided Neumann row needs more neighbours than the centred rows at h = 1.3 give: the
    rows choose their own, wider support."""
    from sphkit.bvp import Condition, Method, Problem, solve_bvp

    def u(p):
        return np.sin(p[:, 0]) * np.exp(p[:, 1:].sum(axis=1) / 2)

    for dim in (1, 2, 3):
        sides = [s for axis in (("left", "right"), ("bottom", "top"), ("back", "front"))[:dim] for s in axis]
        bd = {s: Condition("dirichlet", u) for s in sides}
        bd["right"] = Condition("neumann", lambda p: np.cos(p[:, 0]) * np.exp(p[:, 1:].sum(axis=1) / 2))

        def rhs(p, dim=dim):
            return (-1 + 0.25 * (dim - 1)) * u(p)

        errors = [
            solve_bvp(Problem(dim, [(0, 1)] * dim, rhs=rhs, boundary=bd, exact=u), Method(n=n)).errors["max"]
            for n in ((20, 40) if dim < 3 else (8, 12))
        ]
        assert errors[1] < errors[0] < 1e-3, (dim, errors)


def test_run_json_prints_the_error_as_json(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        '[problem]\ndim = 2\nrhs = "0"\ndomain = { shape = "disc", center = [0.0, 0.0], radius = -1.0 }\n'
        '[problem.boundary]\nouter = { dirichlet = "0" }\n[particles]\nspacing = 0.1\n'
    )
    rc, out, err = run_cli(["run", str(path), "--json"])
    assert rc == 2 and "radius must be finite and > 0" in err
    error = json.loads(out)["error"]
    assert error["type"] == "ValueError" and error["key"] == "problem.domain"
    assert "radius must be finite and > 0" in error["message"]
    rc, out, _ = run_cli(["run", str(tmp_path / "missing.toml"), "--json"])
    assert rc == 2 and json.loads(out)["error"]["key"] is None


@pytest.mark.parametrize(
    "text, key, suggestion",
    [
        (BASE.replace("[particles]", "[partcles]"), "partcles", "particles"),
        (BASE + "\n[kernel]\nhdxx = 2.0\n", "kernel.hdxx", "hdx"),
        (BASE.replace("n = 60", "spcing = 0.1"), "particles.spcing", "spacing"),
        (BASE.replace('rhs = "sin(x)"', 'rhs = "sin(x)"\nexcat = "0"'), "problem.excat", "exact"),
        (BASE.replace("right = {", "rigth = {"), "problem.boundary.rigth", "right"),
        (
            BASE.replace('right = { dirichlet = "0" }', 'right = { dirchlet = "0" }'),
            "problem.boundary.right.dirchlet",
            "dirichlet",
        ),
        (BASE + "\n[time]\nt_end = 1.0\ndtt = 0.1\n", "time.dtt", "dt"),
        (BASE + "\n[grid]\nn = 3\n", "grid", None),
    ],
    ids=["top", "kernel", "particles", "problem", "side", "condition", "time", "no-match"],
)
def test_run_json_names_an_unknown_key_and_the_nearest_valid_one(tmp_path, text, key, suggestion):
    path = tmp_path / "typo.toml"
    path.write_text(text)
    rc, out, err = run_cli(["run", str(path), "--json"])
    assert rc == 2
    error = json.loads(out)["error"]
    assert error["key"] == key, error
    assert error["message"].startswith(f"{key}: ")
    if suggestion is None:
        assert "did you mean" not in error["message"]
    else:
        assert f"did you mean {suggestion!r}?" in error["message"] and f"did you mean {suggestion!r}?" in err


def test_run_out_writes_the_solution_field(tmp_path):
    out = tmp_path / "disc"
    rc, _, err = run_cli(["run", str(EXAMPLES[0].parent / "disc_2d.toml"), "--out", str(out)])
    assert rc == 0, err
    table = np.loadtxt(out / "solution.csv", delimiter=",", skiprows=1)
    header = (out / "solution.csv").read_text().splitlines()[0]
    assert header == "x,y,u,exact,error"
    np.testing.assert_allclose(table[:, 4], table[:, 2] - table[:, 3], atol=1e-15)
    report = json.loads((out / "report.json").read_text())
    assert report["n_unknowns"] == len(table) and abs(table[:, 4]).max() == pytest.approx(report["errors"]["max"])
    assert (out / "solution.png").stat().st_size > 10_000
    (tmp_path / "file").write_text("x")
    rc, _, err = run_cli(["run", str(EXAMPLES[0].parent / "disc_2d.toml"), "--out", str(tmp_path / "file")])
    assert rc == 2 and "exists and is not a folder" in err


def test_a_tolerance_scene_reports_the_configuration_it_solved():
    scene = load_scene(Path(__file__).parents[1] / "examples" / "sine_1d.toml")
    scene.tolerance = 1e-6
    report = run_scene(scene)
    answer = [a for a in report["attempts"] if a.get("answer")]
    assert len(answer) == 1 and report["n"] == answer[0]["n"] != scene.method.n
    assert report["boundary"] == "rows" and report["laplacian"] == f"corrected (degree {answer[0]['degree']})"
    assert report["errors"]["max"] <= 1e-6 and report["n_unknowns"] == answer[0]["particles"]


@pytest.mark.parametrize(
    "argv", [["--help"], ["run", "--help"], ["paper", "--help"], ["kernels", "--help"], ["stability", "--help"]]
)
def test_command_help_is_plain_text(argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0
    text = out.getvalue()
    assert text.startswith("usage: sphkit")
    for markup in ("``", ":func:", ":class:", ":mod:", ":data:", ":meth:", "`"):
        assert markup not in text, (markup, text)


def test_docstring_markup_becomes_plain_text():
    from sphkit.cli import plain_text

    rst = "Solve a scene (:func:`~sphkit.scene.run_scene`, :class:`sphkit.pipeline.Method`) with ``sphkit run``;\n    `out` is a folder."
    assert plain_text(rst) == "Solve a scene (run_scene, sphkit.pipeline.Method) with sphkit run; out is a folder."


def test_run_json_reports_the_particle_count_and_n_only_where_n_was_used():
    generated = run_scene(load_scene(EXAMPLES[0].parent / "disc_2d.toml"))  # particles.spacing on a disc
    (placed,) = stage(generated["built"], "particles")
    assert generated["n"] is None and generated["n_particles"] == placed["count"] == generated["n_unknowns"] > 1000
    lattice = run_scene(load_scene(EXAMPLES[0].parent / "sine_1d.toml"))
    assert lattice["n"] == 250 and lattice["n_particles"] == 250
