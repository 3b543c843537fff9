"""Kernels and neighbour lists pickle (spawn pools take them) and come back equal."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import sphkit


@pytest.mark.parametrize(
    ("name", "dim", "options"),
    [
        ("wendland_c4", 2, {}),
        ("gaussian", 3, {"truncation": 2.5, "renormalise": True}),
        ("w_eps", 1, {"normalisation": "paper"}),
    ],
)
def test_kernels_round_trip_with_their_options(name, dim, options):
    k = sphkit.kernel(name, dim, **options)
    again = pickle.loads(pickle.dumps(k))
    r = np.linspace(0.0, k.support, 50)
    assert (again.name, again.dim, again.sigma) == (k.name, k.dim, k.sigma)
    np.testing.assert_array_equal(again.d2w(r, 0.7), k.d2w(r, 0.7))


@pytest.mark.parametrize("periodic", [None, 1.0])
def test_neighbour_lists_round_trip_and_still_query(periodic):
    rng = np.random.default_rng(3)
    x = rng.random((400, 2))
    nb = sphkit.neighbours(x, 0.08, include_self=False, periodic=periodic)
    again = pickle.loads(pickle.dumps(nb))
    for attr in ("indptr", "indices", "distances"):
        np.testing.assert_array_equal(getattr(again, attr), getattr(nb, attr))
    assert (again.radius, again.dim, again.shape) == (nb.radius, nb.dim, nb.shape)
    probes = rng.random((30, 2))
    q, q_again = nb.query(probes), again.query(probes)
    np.testing.assert_array_equal(q_again.indices, q.indices)
    np.testing.assert_array_equal(q_again.distances, q.distances)
    # a query result pickles too (its search is the data's)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(q)).indices, q.indices)


def test_assemblies_round_trip_with_their_particles_and_pattern():
    from sphkit.operators import Assembly

    rng = np.random.default_rng(4)
    x = rng.random((300, 2))
    asm = Assembly(x, np.full(300, 1 / 300), sphkit.kernel("wendland_c4", 2), 0.08, periodic=1.0)
    asm.find_neighbours()  # a pattern kept in Rust
    again = pickle.loads(pickle.dumps(asm))
    assert again.pairs == asm.pairs and again.sources.has_volumes
    for kw in ({"value": 1.0}, {"second": (1.0, 1.0, 0.0)}):
        a, b = asm.reproducing(degree=2, **kw), again.reproducing(degree=2, **kw)
        np.testing.assert_array_equal(a.toarray(), b.toarray())


def test_a_scene_problem_round_trips_and_evaluates_the_same():
    from pathlib import Path

    from sphkit.scene import load_scene

    scene = load_scene(Path(__file__).parents[1] / "examples" / "heat_1d.toml")
    again = pickle.loads(pickle.dumps(scene))
    x = np.linspace(0.0, 1.0, 7).reshape(-1, 1)
    for field in ("rhs", "initial"):
        f, g = getattr(scene.problem, field), getattr(again.problem, field)
        if callable(f):
            np.testing.assert_array_equal(g(x, 0.3) if f.uses_time else g(x), f(x, 0.3) if f.uses_time else f(x))
    assert again.method == scene.method
