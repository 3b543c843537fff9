"""sphkit.boundary, the public boundary API: conditions, boundary rows, the normal derivative,
the one-pass system and the ghosts, each checked against what it must equal."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import sphkit
from sphkit import boundary as bc
from sphkit.operators import Assembly
from sphkit.particles import make_particles


def tridiagonal(n: int) -> sp.csr_array:
    return sp.csr_array(sp.diags_array([np.ones(n - 1), -2 * np.ones(n), np.ones(n - 1)], offsets=[-1, 0, 1]))


def test_conditions_check_their_kind_and_evaluate_numbers_functions_and_times():
    pts = np.array([[0.0, 1.0], [2.0, 3.0]])
    assert np.array_equal(bc.Condition("dirichlet", 2.5).at(pts), [2.5, 2.5])
    assert np.array_equal(bc.Condition("neumann", lambda p: p[:, 0] + p[:, 1]).at(pts), [1.0, 5.0])
    assert np.array_equal(bc.Condition("dirichlet", lambda p, t: t * p[:, 0]).at(pts, t=2.0), [0.0, 4.0])
    assert bc.takes_time(lambda p, t: p) and not bc.takes_time(lambda p: p) and not bc.takes_time(1.0)
    with pytest.raises(ValueError, match="boundary kind"):
        bc.Condition("robin", 1.0)
    with pytest.raises(ValueError, match="depends on the time t"):
        bc.Condition("dirichlet", lambda p, t: t + 0 * p[:, 0]).at(pts)


def test_dirichlet_rows_replace_exactly_the_listed_rows_and_leave_the_inputs():
    n = 6
    A, b = tridiagonal(n), np.arange(n, dtype=float)
    A2, b2 = bc.dirichlet_rows(A, b, rows=[0, -1], values=[7.0, 9.0])
    dense, expected = A2.toarray(), A.toarray()
    expected[[0, n - 1]] = 0.0
    expected[0, 0] = expected[n - 1, n - 1] = 1.0
    assert np.array_equal(dense, expected)
    assert np.array_equal(b2, [7.0, 1, 2, 3, 4, 9.0])
    assert np.array_equal(b, np.arange(n)) and A.toarray()[0, 0] == -2.0  # inputs unchanged
    with pytest.raises(ValueError, match="rows"):
        bc.dirichlet_rows(A, b, rows=[n], values=0.0)
    with pytest.raises(ValueError, match="b must have shape"):
        bc.dirichlet_rows(A, b[:-1], rows=[0], values=0.0)


def test_neumann_rows_put_the_derivative_rows_in_place():
    n = 5
    A, b = tridiagonal(n), np.zeros(n)
    N = sp.csr_array(np.array([[-1.0, 1.0, 0, 0, 0]]))
    A2, b2 = bc.neumann_rows(A, b, rows=[0], N=N, values=[3.0])
    assert np.array_equal(A2.toarray()[0], [-1.0, 1.0, 0, 0, 0])
    assert np.array_equal(A2.toarray()[1:], A.toarray()[1:]) and b2[0] == 3.0
    with pytest.raises(ValueError, match="N must have one row per listed row"):
        bc.neumann_rows(A, b, rows=[0, 1], N=N, values=[0.0, 0.0])


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_the_normal_derivative_is_exact_for_polynomials_of_its_degree_one_sided(degree):
    x = np.linspace(0.0, 1.0, 41)
    asm = Assembly(x, np.full(41, x[1]), sphkit.kernel("wendland_c4", 1), 2.5 * x[1])
    rows, normals = np.array([0, 40]), np.array([[-1.0], [1.0]])
    D = bc.normal_derivative(asm, rows, normals, degree)
    u = 1.0 + 2.0 * x + 0.5 * x**degree
    du = 2.0 + 0.5 * degree * x ** (degree - 1)
    np.testing.assert_allclose(D @ u, [-du[0], du[40]], rtol=0, atol=1e-9)
    # one-sided: the left row reads only particles to its right, and the reverse
    assert np.all(x[D[[0]].indices] >= x[0]) and np.all(x[D[[1]].indices] <= x[40])
    with pytest.raises(ValueError, match="unit vectors"):
        bc.normal_derivative(asm, rows, 2 * normals, degree)


def test_closed_neumann_rows_hold_the_equation_and_the_condition_for_polynomials_of_their_degree():
    ps = make_particles([[0.0, 1.0], [0.0, 1.0]], 21)
    x, y = ps.points[:, 0], ps.points[:, 1]
    left = np.flatnonzero((x == 0) & (y > 0) & (y < 1))
    normals = np.tile([-1.0, 0.0], (len(left), 1))
    dx = 0.05
    asm = Assembly(ps.points[left], None, sphkit.kernel("wendland_c4", 2), 2.75 * dx, sources=ps.points,
                   source_volumes=ps.volumes)  # fmt: skip
    coefficients = sphkit.operators.Coefficients.of(1.0, 0.0, 2.0, 2)  # lap u + 2 u
    closed = bc.closed_neumann_rows(asm, ps.volumes, left, normals, np.full(len(left), dx), coefficients, 5)
    u = (1 + x + 2 * y) ** 4 * (1 - y) + x**5
    lap = 60 * (1 + x + 2 * y) ** 2 * (1 - y) - 16 * (1 + x + 2 * y) ** 3 + 20 * x**3
    f = lap + 2 * u
    g = -(4 * (1 + x + 2 * y) ** 3 * (1 - y) + 5 * x**4)  # along -x
    assert closed.rows.shape == (len(left), len(x))  # the ghosts leave no column
    np.testing.assert_allclose(closed.rows @ u, closed.values(f[left], g[left]), rtol=1e-9, atol=1e-6)
    assert np.all(np.isfinite(closed.beta)) and np.all(closed.beta != 0)
    with pytest.raises(ValueError, match="distances"):
        bc.closed_neumann_rows(asm, ps.volumes, left, normals, np.zeros(len(left)), coefficients, 5)
    with pytest.raises(ValueError, match="normals must have shape"):
        bc.closed_neumann_rows(asm, ps.volumes, left, normals[:-1], np.full(len(left), dx), coefficients, 5)


def test_boundary_rows_and_the_system_in_one_pass_match_the_row_by_row_calls():
    ps = make_particles([[0.0, 1.0], [0.0, 1.0]], 8)
    conditions = {
        "left": bc.Condition("dirichlet", 1.0),
        "right": bc.Condition("dirichlet", lambda p: p[:, 1]),
        "bottom": bc.Condition("neumann", 0.5),
        "top": bc.Condition("neumann", 0.0),
    }
    rows = bc.boundary_rows(ps.points, ps.boundary_nodes(("left", "right", "bottom", "top")), conditions)
    # a corner takes the Dirichlet condition of its wall
    corner = int(np.flatnonzero((ps.points[:, 0] == 0) & (ps.points[:, 1] == 0))[0])
    assert corner in rows.dirichlet and corner not in rows.neumann
    assert np.all(rows.normals[:, 1] != 0) and set(np.abs(rows.normals[:, 1])) == {1.0}
    n = len(ps.points)
    eq = rows.equations(n)
    assert len(eq) + len(rows.dirichlet) + len(rows.neumann) == n
    asm = Assembly(ps.points, ps.volumes, sphkit.kernel("wendland_c4", 2), 1.6 * ps.spacing)
    L = asm.reproducing(second=(1.0, 1.0, 0.0), rows=eq)
    N = bc.normal_derivative(
        Assembly(
            ps.points[rows.neumann],
            None,
            sphkit.kernel("wendland_c4", 2),
            3.0 * ps.spacing,
            sources=ps.points,
            source_volumes=ps.volumes,
        ),
        np.arange(len(rows.neumann)),
        rows.normals,
        2,
    )
    rhs = np.full(n, 4.0)
    A, b = bc.system(n, eq, L, rows, N, rhs)
    full = sp.lil_array((n, n))
    full[eq] = L
    A_ref, b_ref = bc.neumann_rows(
        sp.csr_array(full), np.where(np.isin(np.arange(n), eq), rhs, 0.0), rows.neumann, N, rows.neumann_values
    )
    A_ref, b_ref = bc.dirichlet_rows(A_ref, b_ref, rows.dirichlet, rows.dirichlet_values)
    np.testing.assert_array_equal(A.toarray(), A_ref.toarray())
    np.testing.assert_array_equal(b, b_ref)


def test_ghosts_mirror_the_walls_and_fold_into_the_operator():
    ps = make_particles([[0.0, 1.0]], 20, nodes="cell")
    conditions = {"left": bc.Condition("dirichlet", 2.0), "right": bc.Condition("neumann", 1.0)}
    reach = 3.5 * ps.spacing
    ghosts = bc.mirror_ghosts(ps.points, [[0.0, 1.0]], conditions, reach)
    left = ghosts.points[:, 0] < 0
    # images across each wall, within the reach: odd for Dirichlet, even for Neumann
    np.testing.assert_allclose(ghosts.points[left, 0], -ps.points[ghosts.source[left], 0])
    assert np.all(ghosts.sign[left] == -1) and np.allclose(ghosts.offset[left], 4.0)
    right = ~left
    np.testing.assert_allclose(ghosts.points[right, 0], 2.0 - ps.points[ghosts.source[right], 0])
    distance = 1.0 - ps.points[ghosts.source[right], 0]
    assert np.all(ghosts.sign[right] == 1) and np.allclose(ghosts.offset[right], 2 * distance * 1.0)
    x = ps.points[:, 0]
    assert len(ghosts) == np.count_nonzero(x < reach) + np.count_nonzero(1.0 - x < reach)  # every one within reach
    # folding: a ghost column's weight lands on its source with the sign, the offset in the shift
    n = len(ps.points)
    L = sp.csr_array(np.hstack([np.eye(n), np.ones((n, len(ghosts)))]))
    A, shift = bc.fold_ghosts(L, ghosts, n)
    expected = np.eye(n)
    np.add.at(expected, (slice(None), ghosts.source), ghosts.sign)
    np.testing.assert_allclose(A.toarray(), expected)
    np.testing.assert_allclose(shift, np.full(n, ghosts.offset.sum()))


def test_a_polygon_whose_edges_share_one_label_is_one_part():
    """An L-shape with every edge labelled "wall": each vertex is one row (it lay on two edges
    of the same part), and the solve is exact for a harmonic quadratic."""
    poly = sphkit.geometry.Polygon([[-1, -1], [1, -1], [1, 1], [0, 1], [0, 0], [-1, 0]], labels=["wall"] * 6)

    def u(p):
        return p[:, 0] ** 2 - p[:, 1] ** 2

    problem = sphkit.Problem(2, poly, rhs=0.0, boundary={"wall": bc.Condition("dirichlet", u)}, exact=u)
    res = sphkit.solve_bvp(problem, sphkit.Method(spacing=0.05))
    assert res.errors["max"] < 1e-8
    nodes = res.particles.boundary
    rows = bc.boundary_rows(res.points, nodes, problem.boundary)
    assert len(np.unique(rows.dirichlet)) == len(rows.dirichlet) == len(np.unique(nodes.index))
