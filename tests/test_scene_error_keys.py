"""The error object of `sphkit run --json` carries the scene key its message names: the key the
scene wrote (``operator.laplacian`` where the scene wrote corrected<degree>), for every kind of
mistake, and a wrong scene never runs with status 0."""

from __future__ import annotations

import pytest
from test_cli_failures import failed
from test_scenes import BASE

SHAPES_2D = (
    '[problem]\ndim = 2\nrhs = "0"\ndomain = {{ shape = "{shape}", operands = [{{ shape = "disc", center = [0.0, 0.0], '
    'radius = 0.5 }}, {{ shape = "disc", center = [{x}, 0.0], radius = 1.0, rename = {{ outer = "hole" }} }}] }}\n'
    '[problem.boundary]\nouter = {{ dirichlet = "0" }}\nhole = {{ dirichlet = "0" }}\n[particles]\nspacing = 0.1\n'
)


def with_rhs(rhs: str, extra: str = "") -> str:
    return BASE.replace('rhs = "sin(x)"', f"rhs = {rhs}{extra}")


@pytest.mark.parametrize(
    "text, key, says",
    [
        ("colour = 1\n" + BASE, "colour", "unknown key"),
        (BASE + '\n[kernel]\nname = "gaussian"\noptions = { truncation = -1.0 }\n', "kernel.options", "truncation"),
        (BASE + '\n[kernel]\nname = "gaussian"\noptions = { width = 1.0 }\n', "kernel.options", "width"),
        (SHAPES_2D.format(shape="difference", x=0.0), "problem.domain", "the difference is empty"),
        (SHAPES_2D.format(shape="intersection", x=5.0), "problem.domain", "empty"),
        (BASE + '\n[operator]\nlaplacian = "corrected99"\n', "operator.laplacian", "names degree 99"),
        (BASE + '\n[operator]\nlaplacian = "corrected1"\n', "operator.laplacian", "names degree 1"),
        (BASE + "\n[operator]\ndegree = 99\n", "operator.degree", "2..12"),
        (with_rhs('"sin(x, x)"'), "problem.rhs", "sin takes 1 argument"),
        (with_rhs('"x +"'), "problem.rhs", "cannot parse"),
        (with_rhs('"nope(x)"'), "problem.rhs", "'nope' is not allowed"),
        (with_rhs('"1/x"'), "problem.rhs", "not finite"),
        (with_rhs('"y"'), "problem.rhs", "y"),
        (BASE.replace('exact = "-sin(x)"', 'exact = "x if x else 0"'), "problem.exact", "IfExp"),
        (BASE.replace('left = { dirichlet = "0" }', 'left = { dirichlet = "x**" }'), "problem.boundary.left.dirichlet", "parse"),
        (with_rhs('"sin(x)"', "\nb = [1.0, 2.0]"), "problem.b", "needs 1 entries"),
        (with_rhs('"sin(x)"', "\nb = []"), "problem.b", "needs 1 entries"),
        (with_rhs('"sin(x)"', "\nb = [[1.0]]"), "problem.b[0]", "expected a number"),
    ],
    ids=[
        "top-level", "options-range", "options-unknown", "empty-difference", "disjoint-intersection",
        "laplacian-degree-high", "laplacian-degree-low", "degree", "arguments", "syntax", "function",
        "not-finite", "coordinate", "exact", "boundary-value", "b-long", "b-empty", "b-nested",
    ],
)  # fmt: skip
def test_the_error_object_names_the_key_the_scene_wrote(tmp_path, text, key, says):
    error = failed(tmp_path, text)
    assert error["key"] == key, error
    assert error["message"].startswith(f"{key}: ") and says in error["message"], error
