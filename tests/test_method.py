"""Method, declared once: its checks, its scene keys, the schema written from it, and the old
spellings that name the new ones."""

from __future__ import annotations

import dataclasses
import math
import pathlib

import numpy as np
import pytest

import sphkit
from sphkit import Condition, Method, Problem
from sphkit.pipeline import scene_keys
from sphkit.scene import scene_from_dict, schema_table

DOCS = pathlib.Path(__file__).resolve().parent.parent / "docs"

#: a value other than the default for every Method field, as a scene writes it
SCENE_VALUES = {
    "n": 21,
    "spacing": None,  # generated particles only: set in its own scene below
    "layout": "jittered",
    "jitter": 0.2,
    "seed": 7,
    "kernel": "cubic_bspline",
    "kernel_options": {},
    "hdx": 1.7,
    "form": "corrected",
    "degree": 5,
    "boundary": "ghost",
    "damping": "residual",
    "solver": "sparse_lu",
    "preconditioner": "ilu0",
    "rtol": 1e-8,
}


def scene_with(values: dict) -> dict:
    """A 1D scene setting each Method field in `values` by its scene key."""
    data: dict = {
        "problem": {
            "dim": 1,
            "domain": [[0, 1]],
            "rhs": "1",
            "boundary": {"left": {"dirichlet": 0}, "right": {"dirichlet": 0}},
        }
    }
    keys = scene_keys()
    values = {"n": 20, **({"layout": "jittered"} if {"jitter", "seed"} & set(values) else {}), **values}
    for name, value in values.items():
        if value is None:
            continue
        table, _, entry = keys[name].partition(".")
        data.setdefault(table, {})[entry] = value
    return data


def test_every_method_field_has_a_scene_key_and_a_scene_sets_it():
    names = [f.name for f in dataclasses.fields(Method)]
    assert set(SCENE_VALUES) == set(names), "a Method field without a scene test value: add it here"
    assert set(scene_keys()) == set(names)
    method = scene_from_dict(scene_with(SCENE_VALUES)).method
    for name, value in SCENE_VALUES.items():
        if value is not None:
            assert getattr(method, name) == value, name
    domain = {"shape": "disc", "center": [0, 0], "radius": 1}
    generated = {"problem": {"dim": 2, "domain": domain, "rhs": "1", "boundary": {"outer": {"dirichlet": 0}}},
                 "particles": {"spacing": 0.25}}  # fmt: skip
    assert scene_from_dict(generated).method.spacing == 0.25


def test_the_documented_schema_is_the_one_the_code_writes():
    text = (DOCS / "scenes.md").read_text()
    assert schema_table() in text, "docs/scenes.md's schema table is stale: paste sphkit.scene.schema_table()"
    for key in scene_keys().values():
        assert f"`{key}`" in schema_table()


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda: Method(h=2.0), TypeError, r"Method\(h=...\) is now Method\(hdx=...\)"),
        (lambda: Method().h, AttributeError, "Method.h is now Method.hdx"),
        (lambda: sphkit.stencil_symbol("wendland_c4", h=2.0), TypeError, r"is now stencil_symbol\(hdx=...\)"),
        (lambda: sphkit.solve(np.eye(2), np.ones(2), method="dense_lu"), TypeError, r"is now solve\(solver=...\)"),
        (lambda: scene_from_dict(scene_with({}) | {"kernel": {"h": 2.0}}), ValueError, "kernel.h: is now kernel.hdx"),
        (lambda: scene_from_dict(scene_with({}) | {"solver": {"method": "auto"}}), ValueError, "solver.name"),
    ],
)
def test_old_spellings_name_the_new_ones(make, error, match):
    with pytest.raises(error, match=match):
        make()


@pytest.mark.parametrize(
    ("field", "value", "error"),
    [
        ("jitter", -1.0, ValueError),
        ("jitter", math.nan, ValueError),
        ("jitter", "0.1", TypeError),
        ("hdx", 0.0, ValueError),
        ("hdx", math.inf, ValueError),
        ("n", 2, ValueError),
        ("n", 10.0, TypeError),
        ("seed", -1, ValueError),
        ("degree", 13, ValueError),
        ("layout", "hexagonal", ValueError),
        ("rtol", 1.0, ValueError),
        ("kernel_options", [1], TypeError),
    ],
)
def test_a_bad_field_is_an_error_naming_it(field, value, error):
    with pytest.raises(error, match=field):
        Method(**{field: value})
    key = scene_keys()[field]
    with pytest.raises((ValueError, TypeError), match=key.replace(".", r"\.")):
        scene_from_dict(scene_with({field: value}))


def test_the_default_hdx_follows_the_degree():
    """Without hdx, degree 5 gets the sweep's reach (7.5 spacings), so a degree-5 solve on a
    disc finds the neighbours its fits need."""
    disc = sphkit.geometry.Disc([0, 0], 1.0)

    def u(p):
        return p[:, 0] ** 3

    prob = Problem(2, disc, rhs=lambda p: 6 * p[:, 0], boundary={"outer": Condition("dirichlet", u)}, exact=u)
    res = sphkit.solve_bvp(prob, Method(spacing=0.1, degree=5))
    assert res.built[0].details["hdx"] == pytest.approx(7.5 / sphkit.kernel("wendland_c4", 2).support)
    assert res.errors["max"] < 1e-6
    assert Method(degree=3).resolved_hdx(2.0) == 1.3


def test_solves_and_runs_print_a_summary():
    prob = Problem(
        1, [(0, 1)], rhs=1.0, boundary={"left": Condition("dirichlet", 0.0), "right": Condition("dirichlet", 0.0)}
    )
    text = str(sphkit.solve_bvp(prob, Method(n=40), estimate=False))
    assert text.startswith("boundary value solve: 40 unknowns")
    for stage in ("plan:", "particles:", "neighbours:", "operator:", "factorisation:", "times (ms):"):
        assert stage in text
    assert "array(" not in text and len(text.splitlines()) < 20


def test_too_few_neighbours_names_the_hdx_to_try():
    disc = sphkit.geometry.Disc([0, 0], 1.0)
    prob = Problem(2, disc, rhs=0.0, boundary={"outer": Condition("dirichlet", 0.0)})
    with pytest.raises(sphkit.InsufficientNeighboursError, match=r"try hdx = 3\.75 \(the default for the degree\)"):
        sphkit.solve_bvp(prob, Method(spacing=0.1, degree=5, hdx=1.3))
