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
