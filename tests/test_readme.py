"""The README's tour runs as written (so the docs stay true)."""

import pathlib
import re

import numpy as np

README = pathlib.Path(__file__).resolve().parent.parent / "README.md"


def test_tour_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has no Python tour"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # our own documentation, not user input
    assert namespace["res"].errors["max"] < 1e-9
    assert namespace["sol"].backward_error < 1e-12
    assert namespace["on_plate"].errors["max"] < 1e-3  # degree 3 at spacing 0.02: about 1e-4
    # the tour's hand-assembled system is the one the pipeline builds (which also equilibrates
    # the rows): the same solution to rounding, condition (~2e5) x eps x max|u| (~10) ~ 4e-10
    np.testing.assert_allclose(namespace["sol"].u, namespace["res"].u, rtol=0, atol=2e-9)


def test_commands_match_ci():
    text = README.read_text()
    ci = (README.parent / ".ci" / "run").read_text()
    test_command = 'pip install ".[test]" && pytest && cargo test --release'
    assert test_command in text and test_command in ci
    assert "pip install . && sphkit paper" in text
