"""Hostile scenes and shapes: the scene parser on dicts built from the schema's own keys with
wrong values, types and extra keys, and the geometry constructors on extreme numbers and wrong
types. Each call gives a result or a ValueError, TypeError or sphkit error, never another
exception, and within a deadline (nothing here generates more than a few thousand particles)."""

from __future__ import annotations

import contextlib
import copy
import math
import os
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sphkit
from sphkit import geometry
from sphkit.scene import CONDITION_KINDS, SHAPES, Scene, scene_from_dict

ALLOWED = (ValueError, TypeError, sphkit.SphkitError)
#: a few seconds in the default profile; SPHKIT_FUZZ sets the examples for a deeper run
FUZZ = settings(
    max_examples=int(os.environ.get("SPHKIT_FUZZ", "60")),
    deadline=timedelta(seconds=5),  # a hang fails instead of waiting for pytest-timeout
    suppress_health_check=[HealthCheck.too_slow],
)
#: a folder that does not exist: a mesh path the fuzzer writes is never read
NOWHERE = Path("/nonexistent-sphkit-fuzz")

# --- values ------------------------------------------------------------------------------

extreme_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 5e-324, 1e-310, 1e-300, 1e-150, 1e100, 1e150, 1e300, 1.7e308, -1e300]),
)
number = st.one_of(st.integers(-5, 200), st.integers(-(2**70), 2**70), extreme_float)
text = st.one_of(
    st.text(max_size=8),
    st.sampled_from(
        ["x", "sin(x)", "1/x", "x +", "9**9**9", "__import__('os')", "y", "z", "t", "exp(-x/1e-300)", "log(x)",
         "corrected5", "corrected99", "corrected", "brookshaw", "gmres", "rows", "ghost", "front", "jittered",
         "box", "disc", "union", "mesh", "outer", "left", "gaussian", "wendland_c4", "bdf2", "rk4"]
    ),
)  # fmt: skip
scalar = st.one_of(st.booleans(), number, text, st.none())


def schema_keys() -> list[str]:
    """Every key name the scene schema uses anywhere (tables, their keys, shapes, conditions)."""
    from sphkit.scene import _SCHEMA

    names = set(_SCHEMA) | {k for keys in _SCHEMA.values() if keys for k in keys}
    names |= {k for required, optional in SHAPES.values() for k in required | optional} | {"shape", "rename", "path"}
    names |= set(CONDITION_KINDS) | {"left", "right", "bottom", "top", "outer", "inner", "point", "factor", "radius"}
    return sorted(names)


KEYS = schema_keys()
key = st.one_of(st.sampled_from(KEYS), st.text(max_size=6))
value = st.recursive(
    scalar,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(key, inner, max_size=4)),
    max_leaves=10,
)

# --- scenes ------------------------------------------------------------------------------

DISC = {"shape": "disc", "center": [0.0, 0.0], "radius": 1.0}
BASES = [
    {
        "problem": {"dim": 1, "domain": [[0.0, 1.0]], "rhs": "sin(x)", "exact": "-sin(x)",
                    "boundary": {"left": {"dirichlet": "0"}, "right": {"neumann": "1"}}},
        "particles": {"n": 20},
    },
    {
        "problem": {"dim": 2, "domain": DISC, "rhs": "1", "boundary": {"outer": {"dirichlet": "x*y"}}},
        "particles": {"spacing": 0.2}, "kernel": {"name": "wendland_c4", "hdx": 2.0},
    },
    {
        "problem": {"dim": 2, "rhs": "0", "boundary": {"outer": {"dirichlet": "0"}, "hole": {"neumann": "0"}},
                    "domain": {"shape": "difference", "operands": [
                        {"shape": "box", "lo": [0.0, 0.0], "hi": [1.0, 1.0], "rename": {s: "outer" for s in ("left", "right", "bottom", "top")}},
                        {**DISC, "radius": 0.2, "center": [0.5, 0.5], "rename": {"outer": "hole"}}]}},
        "particles": {"spacing": 0.1},
    },
    {
        "problem": {"dim": 1, "domain": [[0.0, 1.0]], "rhs": "0", "initial": "sin(pi*x)",
                    "boundary": {"left": {"dirichlet": "0"}, "right": {"dirichlet": "0"}}},
        "particles": {"n": 11}, "time": {"t_end": 0.1, "integrator": "bdf2"}, "operator": {"laplacian": "corrected5"},
        "solver": {"name": "auto"},
    },
]  # fmt: skip


def paths(node, prefix=()):
    """Every (path, node) of tables and lists in a scene dict, the root first."""
    yield prefix, node
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        if isinstance(v, dict | list):
            yield from paths(v, (*prefix, k))


def mostly(ordinary, odd, one_in: int = 5):
    """`ordinary`, and one time in `one_in` `odd`."""
    return st.integers(1, one_in).flatmap(lambda k: odd if k == 1 else ordinary)


def like(original):
    """A value of the same kind as `original` (a number for a number, text for text, a list of
    such for a list), or now and then anything."""
    if isinstance(original, bool):
        similar = st.booleans()
    elif isinstance(original, int):
        similar = st.one_of(st.integers(original - 5, 2 * abs(original) + 5), number)
    elif isinstance(original, float):
        similar = st.one_of(st.floats(min(0.5 * original, 2 * original), max(0.5 * original, 2 * original)), number)
    elif isinstance(original, str):
        similar = text
    elif isinstance(original, list):
        similar = st.lists(like(original[0]) if original else value, min_size=len(original), max_size=len(original))
    else:
        return value
    return mostly(similar, value)


@st.composite
def scenes(draw):
    """A base scene with a few mutations: a key set to a random value, a key deleted, an extra
    key added, a table replaced by a scalar."""
    scene = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(0, 3))):
        spots = list(paths(scene))
        _, node = spots[draw(st.integers(0, len(spots) - 1))]
        action = draw(st.sampled_from(["set", "set", "set", "delete", "add"]))
        if isinstance(node, list):
            if node and action != "add":
                k = draw(st.integers(0, len(node) - 1))
                if action == "set":
                    node[k] = draw(like(node[k]))
                else:
                    del node[k]
            else:
                node.append(draw(value))
        elif action == "add" or not node:
            node[draw(key)] = draw(value)
        else:
            k = draw(st.sampled_from(sorted(node, key=str)))
            if action == "delete":
                del node[k]
            else:
                node[k] = draw(like(node[k]))
    return scene


@pytest.mark.timeout(300)
@FUZZ
@given(scene=scenes())
def test_scene_parser(scene):
    """A scene or an allowed error naming what is wrong."""
    try:
        out = scene_from_dict(scene, folder=NOWHERE)
    except ALLOWED as exc:
        assert str(exc), f"{type(exc).__name__} without a message"
        return
    assert isinstance(out, Scene)


@pytest.mark.timeout(300)
@FUZZ
@given(data=value)
def test_scene_parser_on_anything(data):
    """Any JSON-like value as a whole scene, and as its problem table."""
    for scene in (data, {"problem": data}, {"problem": {"dim": 1, "domain": data}}):
        with contextlib.suppress(ALLOWED):
            scene_from_dict(scene, folder=NOWHERE)


# --- geometry ----------------------------------------------------------------------------

coordinate = mostly(st.floats(-10, 10), extreme_float, 8)
length = mostly(st.floats(1e-3, 10), extreme_float, 8)
#: an argument of the wrong kind: a string, None, a nested or empty list, a boolean
wrong = st.one_of(st.none(), st.booleans(), st.text(max_size=3), st.just([]), st.just([[1.0, 2.0]]), st.just({}))


def point(dim: int):
    return mostly(st.lists(coordinate, min_size=dim, max_size=dim), st.one_of(st.lists(coordinate, max_size=4), wrong))


@st.composite
def constructors(draw, dim: int):
    """(the call as text, a zero-argument function making it) of one primitive."""
    kinds = ["box", "disc", "annulus", "polygon"] if dim == 2 else ["box", "ball", "shell"]
    kind = draw(st.sampled_from(kinds))
    if kind == "box":
        lo = draw(point(dim))
        span = draw(st.lists(length, min_size=dim, max_size=dim))
        with np.errstate(over="ignore", invalid="ignore"):
            above = np.add(lo, span).tolist() if _numeric(lo, dim) else span
        hi = draw(mostly(st.just(above), point(dim)))
        return f"Box({lo!r}, {hi!r})", lambda: geometry.Box(lo, hi)
    if kind in ("disc", "ball"):
        center, radius = draw(point(dim)), draw(mostly(length, wrong))
        cls = geometry.Disc if kind == "disc" else geometry.Ball
        return f"{cls.__name__}({center!r}, {radius!r})", lambda: cls(center, radius)
    if kind in ("annulus", "shell"):
        center, inner, outer = draw(point(dim)), draw(mostly(length, wrong)), draw(mostly(length, wrong))
        cls = geometry.Annulus if kind == "annulus" else geometry.Shell
        return f"{cls.__name__}({center!r}, {inner!r}, {outer!r})", lambda: cls(center, inner, outer)
    vertices = draw(mostly(st.lists(st.lists(coordinate, min_size=2, max_size=2), min_size=3, max_size=7), wrong))
    holes = draw(
        st.one_of(st.just(()), st.lists(st.lists(st.lists(coordinate, min_size=2, max_size=2), max_size=4), max_size=2))
    )
    labels = draw(st.one_of(st.none(), st.lists(st.text(max_size=3), max_size=7)))
    return f"Polygon({vertices!r}, {holes!r}, {labels!r})", lambda: geometry.Polygon(vertices, holes, labels)


def _numeric(values, dim: int) -> bool:
    return isinstance(values, list) and len(values) == dim and all(isinstance(v, float) for v in values)


def attempt(fn, *args):
    """`fn(*args)`, or None after an allowed error."""
    try:
        return fn(*args)
    except ALLOWED:
        return None


@st.composite
def domains(draw):
    """(dim, the expression as text, a function building it) of a primitive or a union,
    intersection or difference of up to three, the later ones' parts renamed apart."""
    dim = draw(st.sampled_from([2, 3]))
    built = [draw(constructors(dim)) for _ in range(draw(st.integers(1, 3)))]
    ops = [draw(st.sampled_from(["|", "&", "-"])) for _ in built[1:]]

    def build():
        out = built[0][1]()
        for k, (op, (_, make)) in enumerate(zip(ops, built[1:], strict=True)):
            other = make()
            other = other.rename(**{p: f"{p}{k}" for p in other.parts})
            out = {"|": out.__or__, "&": out.__and__, "-": out.__sub__}[op](other)
        return out

    said = built[0][0] + "".join(f" {op} {made}" for op, (made, _) in zip(ops, built[1:], strict=True))
    return dim, said, build


@pytest.mark.timeout(300)
@FUZZ
@given(shape=domains(), cells=st.floats(3, 12))
def test_geometry_constructors_and_queries(shape, cells):
    """A shape from extreme numbers and wrong types: an allowed error, or a domain whose bounds,
    measure and signed distances are finite, and whose particles (when few enough) are finite."""
    dim, _, build = shape
    domain = attempt(build)
    if domain is None:
        return
    bounds = attempt(domain.bounds)
    if bounds is None:
        return
    lo, hi = bounds
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi >= lo)
    probes = np.vstack([0.5 * (lo + hi), lo, hi])
    d = attempt(domain.distance, probes)
    assert d is None or d.shape == (3,)
    measure = attempt(lambda: domain.measure)
    if measure is None:
        return
    assert math.isfinite(measure) and measure >= 0
    spacing = float(np.max(hi - lo)) / cells
    if not (spacing > 0 and math.isfinite(spacing)) or measure / spacing**dim > 2000:
        return
    # a combination samples each operand's whole boundary at its spacing: a ball of radius 10
    # cut to a box of side 0.02 takes minutes, so operands far larger than the spacing are left out
    widest = max(float(np.max(np.subtract(*o.bounds()[::-1]))) for o in getattr(domain, "operands", [domain]))
    if widest / spacing > 200:
        return
    ps = attempt(geometry.generate_particles, domain, spacing)
    if ps is not None:
        assert np.all(np.isfinite(ps.points)) and np.all(ps.volumes > 0) and len(ps.points) < 20_000
