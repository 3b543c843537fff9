"""Each rank's own part of a box lattice (sphkit.distributed.blocks), without MPI: the blocks
cover the lattice once, and every rank's share holds what the root's placement and partition
would give it: the same particles, volumes and boundary rows, a halo with every neighbour its
rows reach, and one global number per particle across the ranks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sphkit import Method, Problem
from sphkit.boundary import Condition
from sphkit.distributed.blocks import blocks, lattice_share, takes_lattice
from sphkit.distributed.local import halo_width
from sphkit.pipeline.particles import place_particles
from sphkit.pipeline.plan import plan


def _u(p):
    return np.sin(p[:, 0]) + p[:, -1] ** 2


def _problem(dim: int, neumann: tuple[str, ...] = ()) -> Problem:
    sides = ("left", "right", "bottom", "top", "back", "front")[: 2 * dim]
    walls = {s: Condition("neumann" if s in neumann else "dirichlet", _u) for s in sides}
    return Problem(dim, [(0, 1)] * dim, rhs=lambda p: 0 * p[:, 0], boundary=walls, exact=_u)


CASES = {
    "2D Dirichlet": (_problem(2), Method(n=23, degree=3)),
    "2D Neumann walls, damped": (_problem(2, ("left", "top")), Method(n=21, degree=5, damping="auto")),
    "2D clustered": (_problem(2), Method(n=19, degree=3, layout="clustered")),
    "3D": (_problem(3, ("front",)), Method(n=9, degree=3)),
}


@pytest.mark.parametrize("ranks", [1, 2, 3, 4, 7])
def test_blocks_cover_the_lattice_once_in_balanced_boxes(ranks):
    axes = [np.linspace(0, 1, 13), np.linspace(0, 2, 11)]
    boxes = blocks(axes, ranks)
    assert len(boxes) == ranks
    cover = np.zeros((13, 11), dtype=int)
    for (a0, b0), (a1, b1) in boxes:
        cover[a0:b0, a1:b1] += 1
    assert (cover == 1).all()
    sizes = [(b0 - a0) * (b1 - a1) for (a0, b0), (a1, b1) in boxes]
    # cuts fall between layers: each part is within a layer of its share
    assert max(sizes) - min(sizes) <= 2 * 13


def test_blocks_refuse_an_empty_rank():
    with pytest.raises(ValueError, match="empty"):
        blocks([np.linspace(0, 1, 2), np.linspace(0, 1, 2)], 5)


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("ranks", [1, 2, 3, 4])
def test_each_rank_places_what_the_root_would_send_it(name, ranks):
    problem, method = CASES[name]
    p, _ = plan(problem, method, None)
    assert takes_lattice(p)
    placed, _ = place_particles(p)
    ps, rows = placed.particles, placed.rows
    width = halo_width(p)
    tree = cKDTree(ps.points)
    numbers = np.full(len(ps.points), -1)
    for rank in range(ranks):
        share = lattice_share(p, rank, ranks, width)
        assert share.n_total == len(ps.points)
        original = share.original
        np.testing.assert_array_equal(share.points, ps.points[original])
        np.testing.assert_array_equal(share.volumes, ps.volumes[original])
        assert share.spacing == ps.spacing
        owned = original[: share.owned]
        # every particle a row reaches is in the share
        reached = np.unique(np.concatenate(tree.query_ball_point(ps.points[owned], width * (1 - 1e-9))))
        assert np.isin(reached, original).all()
        # the owned particles' boundary rows, as the whole set's
        position = {int(i): k for k, i in enumerate(owned)}
        expected_d = [position[i] for i in rows.dirichlet if i in position]
        expected_n = [position[i] for i in rows.neumann if i in position]
        assert sorted(share.rows.dirichlet.tolist()) == sorted(expected_d)
        assert sorted(share.rows.neumann.tolist()) == sorted(expected_n)
        by_particle = dict(zip(rows.neumann.tolist(), rows.normals, strict=True))
        for k, normal in zip(share.rows.neumann, share.rows.normals, strict=True):
            np.testing.assert_array_equal(normal, by_particle[int(owned[k])])
        np.testing.assert_array_equal(share.rows.dirichlet_values, _u(share.points[share.rows.dirichlet]))
        # owned numbers are this rank's consecutive block; a halo particle carries its owner's number
        assert (numbers[owned] == -1).all()
        numbers[owned] = share.global_numbers[: share.owned]
        np.testing.assert_array_equal(np.diff(share.global_numbers[: share.owned]), 1)
    assert sorted(numbers.tolist()) == list(range(len(ps.points)))
    for rank in range(ranks):
        share = lattice_share(p, rank, ranks, width)
        np.testing.assert_array_equal(share.global_numbers, numbers[share.original])
