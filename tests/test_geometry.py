"""Domains, boundary samples, particle generation, and solves on generated particles."""

import numpy as np
import pytest

from sphkit import geometry as g
from sphkit.boundary import Condition
from sphkit.bvp import Method, Problem, solve_bvp
from sphkit.geometry.generate import spacing_field
from sphkit.scene import scene_from_dict

SQUARE_WITH_HOLE = g.Box([0, 0], [1, 1]) - g.Disc([0.5, 0.5], 0.2).rename(outer="hole")
L_SHAPE = g.Polygon([[-1, -1], [1, -1], [1, 1], [0, 1], [0, 0], [-1, 0]])

DOMAINS = {
    "box2": g.Box([0, 0], [2, 1]),
    "box3": g.Box([0, 0, 0], [1, 1, 1]),
    "disc": g.Disc([0.3, -0.2], 0.7),
    "ball": g.Ball([0, 0, 0], 1.0),
    "annulus": g.Annulus([0, 0], 0.3, 1.0),
    "shell": g.Shell([0, 0, 0], 0.5, 1.0),
    "lshape": L_SHAPE,
    "hole": SQUARE_WITH_HOLE,
    "union": g.Disc([0, 0], 1) | g.Box([0, 0], [2, 1]),
    "intersection": g.Disc([0, 0], 1) & g.Box([0, -2], [2, 2]),
    "ellipse": g.Implicit(lambda p: np.hypot(p[:, 0] / 1.5, p[:, 1]) - 1, [[-2, 2], [-2, 2]]),
}


@pytest.mark.parametrize("name", DOMAINS)
def test_boundary_samples_lie_on_the_boundary_with_outward_unit_normals(name):
    dom = DOMAINS[name]
    dx = 0.1
    s = dom.sample_boundary(lambda p: np.full(len(p), dx), dx)
    tol = 1e-6 if name == "ellipse" else 1e-9
    assert np.max(np.abs(dom.distance(s.points))) < tol
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0, atol=1e-9)
    step = 1e-4
    # at a corner a step along one part's normal may slide along the other part: distance 0
    out, inward = dom.distance(s.points + step * s.normals), dom.distance(s.points - step * s.normals)
    assert np.all(out >= 0) and np.all(inward <= 0)
    _, inverse, counts = np.unique(s.points, axis=0, return_inverse=True, return_counts=True)
    single = counts[inverse.reshape(-1)] == 1  # on one part only: not a corner or an edge
    assert single.mean() > 0.5
    assert np.all(out[single] > 0) and np.all(inward[single] < 0)
    assert set(s.parts) == set(dom.parts) and set(np.unique(s.part)) <= set(range(len(dom.parts)))


def test_parts_keep_their_names():
    assert g.Box([0, 0], [1, 1]).parts == ("left", "right", "bottom", "top")
    assert g.Annulus([0, 0], 1, 2).parts == ("outer", "inner")
    assert SQUARE_WITH_HOLE.parts == ("left", "right", "bottom", "top", "hole")
    assert L_SHAPE.parts == tuple(f"edge{k}" for k in range(6))
    labelled = g.Polygon([[0, 0], [1, 0], [0, 1]], labels=["floor", "slope", "wall"])
    assert labelled.parts == ("floor", "slope", "wall")
    holed = g.Polygon([[0, 0], [3, 0], [3, 3], [0, 3]], holes=[[[1, 1], [2, 1], [2, 2]]])
    assert holed.parts[-1] == "hole0"
    with pytest.raises(ValueError, match="both operands have a boundary part named 'outer'"):
        _ = g.Disc([0, 0], 1) - g.Disc([0, 0], 0.5)


def test_polygon_orientation_does_not_change_the_normals():
    ccw = g.Polygon([[0, 0], [1, 0], [1, 1], [0, 1]])
    cw = g.Polygon([[0, 0], [0, 1], [1, 1], [1, 0]])
    for dom in (ccw, cw):
        s = dom.sample_boundary(lambda p: np.full(len(p), 0.25), 0.25)
        assert np.all(dom.distance(s.points + 1e-3 * s.normals) > 0)
    assert ccw.measure == pytest.approx(1.0) and cw.measure == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("vertices", "holes", "match"),
    [
        ([[0, 0], [1, 1], [1, 0], [0, 1]], (), "touches or crosses"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], (), "coincide"),
        ([[0, 0], [1, 0]], (), "at least 3 vertices"),
        ([[0, 0], [1, 0], [2, 0]], (), "touches or crosses"),  # no area: the closing edge lies on the others
        ([[0, 0], [1, 0], [1, 1], [0, 1]], [[[2, 2], [3, 2], [3, 3]]], "outside the polygon"),
        ([[0, 0], [4, 0], [4, 4], [0, 4]], [[[1, 1], [5, 1], [5, 2]]], "touches or crosses"),
        ([[0, 0], [1, 0], [np.nan, 1]], (), "finite"),
    ],
)
def test_bad_polygons_are_refused(vertices, holes, match):
    with pytest.raises(ValueError, match=match):
        g.Polygon(vertices, holes)


def test_an_implicit_domain_must_have_an_interior_inside_its_bounds():
    with pytest.raises(ValueError, match="the domain is empty"):
        g.Implicit(lambda p: np.hypot(p[:, 0], p[:, 1]) + 1, [[-1, 1], [-1, 1]])
    with pytest.raises(ValueError, match="enlarge bounds"):
        g.Implicit(lambda p: np.hypot(p[:, 0], p[:, 1]) - 2, [[-1, 1], [-1, 1]])
    ellipse = DOMAINS["ellipse"]
    assert ellipse.measure == pytest.approx(1.5 * np.pi, rel=2e-3)


@pytest.mark.parametrize("name", ["disc", "annulus", "hole", "lshape", "ball", "shell", "ellipse", "union"])
def test_generated_particles_are_separated_inside_and_deterministic(name):
    dom = DOMAINS[name]
    dx = 0.1 if dom.dim == 3 else 0.05
    ps = g.generate_particles(dom, dx, seed=3)
    again = g.generate_particles(dom, dx, seed=3)
    other = g.generate_particles(dom, dx, seed=4)
    np.testing.assert_array_equal(ps.points, again.points)
    assert not np.array_equal(ps.points[ps.report["boundary"] :], other.points[other.report["boundary"] :])
    assert np.all(dom.distance(ps.points) < 1e-6)
    q = g.quality(ps, dom, dx, probes=20_000)
    # the front keeps every interior particle a spacing from the others; boundary samples of a
    # sphere, an implicit curve or where domains meet may sit closer
    assert q.min_separation > (0.99 if name in ("disc", "annulus", "hole", "lshape") else 0.45)
    assert q.fill_distance < 1.5
    assert ps.volumes.sum() == pytest.approx(dom.measure, rel=1e-9)
    interior = ps.points[ps.report["boundary"] :]
    from scipy.spatial import cKDTree

    d, _ = cKDTree(interior).query(interior, k=2)
    assert d[:, 1].min() >= dx * (1 - 1e-6)


def test_polygon_corners_are_one_particle_on_both_edges():
    ps = g.generate_particles(g.Polygon([[0, 0], [1, 0], [1, 1], [0, 1]]), 0.1)
    nodes = ps.boundary
    corner = np.flatnonzero(np.all(ps.points == [1.0, 1.0], axis=1))
    assert len(corner) == 1
    entries = np.flatnonzero(nodes.index == corner[0])
    assert sorted(nodes.parts[k] for k in nodes.part[entries]) == ["edge1", "edge2"]


def test_refined_spacing_is_finer_near_the_point():
    ref = g.Refinement(0.05, (0.0, 0.0), 0.2, 0.5)
    ps = g.generate_particles(L_SHAPE, ref)
    r = np.hypot(*ps.points.T)
    near, far = np.sum(r < 0.2), np.sum((r > 0.8) & (r < 1.0))
    # density ~ 1/s^2: near the corner s <= 0.026, between 0.8 and 1 it is 0.05
    assert near / (0.75 * np.pi * 0.2**2) > 2.5 * far / (0.75 * np.pi * (1.0**2 - 0.8**2))
    # the front keeps each new particle its parent's spacing away, a little less than its own
    assert g.quality(ps, L_SHAPE, ref, probes=20_000).min_separation > 0.8


def test_bad_spacings_are_refused():
    disc = DOMAINS["disc"]
    with pytest.raises(ValueError, match="larger than half"):
        g.generate_particles(disc, 1.0)
    with pytest.raises(ValueError, match="spacing must be finite and > 0"):
        g.generate_particles(disc, -0.1)
    with pytest.raises(ValueError, match="spacing must be positive"):
        g.generate_particles(disc, lambda p: np.where(p[:, 0] > 0, 0.05, -1.0))
    with pytest.raises(MemoryError, match="use a larger spacing"):
        g.generate_particles(disc, 1e-6)
    with pytest.raises(ValueError, match="needs a uniform spacing"):
        g.generate_particles(disc, g.Refinement(0.05, (0, 0), 0.5, 0.3), layout="lattice")


U = {
    2: (lambda p: np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) + p[:, 0] ** 2,
        lambda p: -5 * np.sin(2 * p[:, 0]) * np.cos(p[:, 1]) + 2),
    3: (lambda p: np.sin(p[:, 0]) * np.cos(p[:, 1]) * np.exp(p[:, 2] / 2),
        lambda p: -1.75 * np.sin(p[:, 0]) * np.cos(p[:, 1]) * np.exp(p[:, 2] / 2)),
}  # fmt: skip


def _grad2(p):
    return np.stack(
        [2 * np.cos(2 * p[:, 0]) * np.cos(p[:, 1]) + 2 * p[:, 0], -np.sin(2 * p[:, 0]) * np.sin(p[:, 1])], axis=1
    )


def _hole_flux(p):
    """du/dn on the hole: n points into the hole, toward its centre."""
    n = (np.array([0.5, 0.5]) - p) / np.linalg.norm(np.array([0.5, 0.5]) - p, axis=1)[:, None]
    return np.sum(_grad2(p) * n, axis=1)


def _problem(dom, neumann=None) -> Problem:
    u, f = U[dom.dim]
    bd = {part: Condition("dirichlet", u) for part in dom.parts}
    if neumann:
        bd[neumann[0]] = Condition("neumann", neumann[1])
    return Problem(dim=dom.dim, domain=dom, rhs=f, boundary=bd, exact=u)


def _errors(dom, spacings, degree, h, neumann=None, **options):
    prob = _problem(dom, neumann)
    return np.array(
        [solve_bvp(prob, Method(spacing=dx, hdx=h, degree=degree, **options)).errors["max"] for dx in spacings]
    )


@pytest.mark.parametrize(
    ("name", "spacings", "neumann"),
    [
        ("disc", (0.08, 0.04, 0.02), None),
        ("annulus", (0.08, 0.04, 0.02), None),
        ("hole", (0.08, 0.04, 0.02), ("hole", _hole_flux)),
        ("ball", (0.2, 0.14, 0.1), None),
    ],
)
@pytest.mark.parametrize(("degree", "h", "order"), [(3, 2.0, 1.8), (5, 2.6, 3.5)])
def test_observed_orders_on_generated_particles(name, spacings, neumann, degree, h, order):
    e = _errors(DOMAINS[name], spacings, degree, h, neumann)
    observed = np.log(e[0] / e[-1]) / np.log(spacings[0] / spacings[-1])
    assert observed > order, f"errors {e}"


def test_a_neumann_hole_at_degree_5_keeps_its_order_to_fine_spacings_and_solves_iteratively():
    # the one-sided degree-5 rows stalled here near 4e-9 (order 2 from 0.01 to 0.005); the rows
    # closed through a ghost point keep the interior's order 4
    spacings, flux = (0.01, 0.0067, 0.005), ("hole", _hole_flux)
    e = _errors(DOMAINS["hole"], spacings, 5, 2.5, flux, solver="sparse_lu")
    observed = np.log(e[:-1] / e[1:]) / np.log(np.array(spacings[:-1]) / np.array(spacings[1:]))
    assert np.all(observed > 3.5), f"errors {e}"
    # (rtol 1e-12: at 1e-10 the solve's own error, about 2e-8 here, hides the discretisation's)
    method = Method(spacing=0.01, hdx=2.5, degree=5, solver="gmres", rtol=1e-12)
    it = solve_bvp(_problem(DOMAINS["hole"], flux), method)
    assert it.iterations <= 100 and it.errors["max"] < 1.5 * e[0]


def test_weak_rows_of_front_particles_are_refitted_and_the_iterations_stay_bounded():
    # degree 3 at h 1.3 on the front's particles: a few rows whose diagonal holds almost
    # nothing of the row took GMRES from 18 to 54 iterations between 27k and 110k particles
    u, f = U[2]
    disc = g.Disc([0.0, 0.0], 1.0)
    prob = Problem(dim=2, domain=disc, rhs=f, boundary={"outer": Condition("dirichlet", u)}, exact=u)
    r = solve_bvp(prob, Method(spacing=0.005, degree=3))
    (ops,) = [x.details for x in r.built if x.stage == "operators"]
    assert ops["widened"] > 0 and r.iterations <= 25
    assert r.errors["max"] < 1e-5


def test_the_l_shape_converges_at_the_rate_its_corner_allows():
    """u = r^(2/3) sin(2 theta / 3) about the re-entrant corner: the max error falls like dx^(2/3)."""

    def u(p):
        theta = np.mod(np.arctan2(p[:, 1], p[:, 0]) - np.pi, 2 * np.pi)
        return np.hypot(p[:, 0], p[:, 1]) ** (2 / 3) * np.sin(2 * theta / 3)

    prob = Problem(
        dim=2, domain=L_SHAPE, rhs=0.0, boundary={p: Condition("dirichlet", u) for p in L_SHAPE.parts}, exact=u
    )
    e = np.array([solve_bvp(prob, Method(spacing=dx, hdx=2.0)).errors["max"] for dx in (0.08, 0.04, 0.02)])
    observed = np.log2(e[0] / e[-1]) / 2
    assert 0.4 < observed < 1.0, f"errors {e}"


def test_bad_problems_on_domains_name_what_to_fix():
    u, f = U[2]
    disc = DOMAINS["disc"]
    with pytest.raises(ValueError, match=r"boundary conditions missing for parts \['outer'\]"):
        Problem(dim=2, domain=disc, rhs=f, boundary={})
    with pytest.raises(ValueError, match="boundary part 'left' does not exist in the domain"):
        Problem(
            dim=2, domain=disc, rhs=f, boundary={"outer": Condition("dirichlet", u), "left": Condition("dirichlet")}
        )
    with pytest.raises(ValueError, match="domain is 2D but dim is 3"):
        Problem(dim=3, domain=disc, rhs=f, boundary={"outer": Condition("dirichlet")})
    prob = Problem(dim=2, domain=disc, rhs=f, boundary={"outer": Condition("dirichlet", u)})
    with pytest.raises(ValueError, match="boundary 'ghost' mirrors particles across straight walls"):
        solve_bvp(prob, Method(spacing=0.05, boundary="ghost"))
    with pytest.raises(ValueError, match="layout 'jittered' is for boxes"):
        solve_bvp(prob, Method(spacing=0.05, layout="jittered"))
    with pytest.raises(ValueError, match="spacing varies"):
        solve_bvp(prob, Method(spacing=g.Refinement(0.05, (0.3, -0.2), 0.5, 0.3), form="brookshaw"))
    box = Problem(
        dim=2, domain=[[0, 1], [0, 1]], rhs=f, boundary={s: Condition("dirichlet", u) for s in DOMAINS["box2"].parts}
    )
    with pytest.raises(ValueError, match="spacing is for generated particles"):
        solve_bvp(box, Method(n=20, spacing=0.05))


def test_a_box_with_the_front_layout_solves_like_the_lattice():
    u, f = U[2]
    box = Problem(
        dim=2,
        domain=[[0, 1], [0, 1]],
        rhs=f,
        boundary={s: Condition("dirichlet", u) for s in DOMAINS["box2"].parts},
        exact=u,
    )
    front = solve_bvp(box, Method(n=41, layout="front", degree=5, hdx=2.6))
    lattice = solve_bvp(box, Method(n=41, degree=5, hdx=2.6))
    assert front.errors["max"] < 10 * lattice.errors["max"]
    assert next(r for r in front.built if r.stage == "particles").details["generator"] == "advancing front"


def _scene(domain, boundary, **particles):
    return {
        "problem": {"dim": 2, "rhs": "0", "domain": domain, "boundary": boundary},
        "particles": particles or {"spacing": 0.05},
    }


def test_scene_domains_parse_and_errors_name_the_key():
    plate = {
        "shape": "difference",
        "operands": [
            {"shape": "box", "lo": [0, 0], "hi": [1, 1]},
            {"shape": "disc", "center": [0.5, 0.5], "radius": 0.2, "rename": {"outer": "hole"}},
        ],
    }
    sides = {s: {"dirichlet": "0"} for s in ("left", "right", "bottom", "top", "hole")}
    scene = scene_from_dict(_scene(plate, sides))
    assert scene.problem.geometry.parts == ("left", "right", "bottom", "top", "hole")
    assert scene.method.spacing == 0.05
    cases = [
        ({"shape": "circle"}, {}, "problem.domain.shape: must be one of"),
        ({"shape": "disc", "center": [0, 0]}, {}, r"problem.domain.radius: missing required key"),
        ({"shape": "disc", "center": [0, 0], "radius": 1, "size": 2}, {}, "problem.domain.size: unknown key"),
        ({"shape": "disc", "center": [0, 0], "radius": -1}, {}, "problem.domain: radius must be finite and > 0"),
        ({"shape": "polygon", "vertices": [[0, 0], [1, 1], [1, 0], [0, 1]]}, {}, "problem.domain: polygon: edge"),
        ({"shape": "ball", "center": [0, 0, 0], "radius": 1}, {}, "problem.domain: the ball is 3D but problem.dim is 2"),
        ({"shape": "sdf", "expression": "sqrt(x**2 + y**2) + 1", "bounds": [[-1, 1], [-1, 1]]}, {}, "the domain is empty"),
        ({"shape": "disc", "center": [0, 0], "radius": 1}, {"outer": {"dirichlet": "0"}, "inner": {"dirichlet": "0"}},
         "problem.boundary.inner: part 'inner' is not a part of the domain"),
        ({"shape": "annulus", "center": [0, 0], "inner_radius": 0.5, "outer_radius": 1}, {"outer": {"dirichlet": "0"}},
         "problem.boundary.inner: missing condition"),
    ]  # fmt: skip
    for domain, boundary, match in cases:
        with pytest.raises((ValueError, TypeError), match=match):
            scene_from_dict(_scene(domain, boundary or {"outer": {"dirichlet": "0"}}))
    disc = {"shape": "disc", "center": [0, 0], "radius": 1}
    with pytest.raises(ValueError, match="particles.spacing: about .* particles"):
        scene_from_dict(_scene(disc, {"outer": {"dirichlet": "0"}}, spacing=1e-4))
    with pytest.raises(ValueError, match="particles.n: missing required key .or give particles.spacing."):
        scene_from_dict(_scene(disc, {"outer": {"dirichlet": "0"}}, layout="front"))


def test_thin_keeps_a_separated_cover():
    from sphkit import _native

    x = np.linspace(0, 1, 101).reshape(-1, 1)
    kept = _native.thin(np.ascontiguousarray(x), np.full(101, 0.035))
    np.testing.assert_array_equal(kept, np.arange(0, 101, 4))


def test_a_per_particle_h_keeps_the_corrected_laplacian_exact():
    import sphkit

    ref = g.Refinement(0.06, (0.0, 0.0), 0.25, 0.6)
    ps = g.generate_particles(DOMAINS["disc"], ref)
    kernel = sphkit.kernel("wendland_c4", 2)
    L = sphkit.laplacian(ps.points, ps.volumes, kernel, 2.0 * ps.spacings, degree=3)
    x, y = ps.points.T
    np.testing.assert_allclose(L @ (x**2 * y + 3 * y**2), 2 * y + 6, atol=1e-8)
    with pytest.raises(ValueError, match="per-particle h needs form 'corrected'"):
        sphkit.laplacian(ps.points, ps.volumes, kernel, 2.0 * ps.spacings, form="brookshaw")
    with pytest.raises(ValueError, match="one length or one per target"):
        sphkit.laplacian(ps.points, ps.volumes, kernel, np.ones(3), degree=3)


def test_grading_toward_the_l_shape_corner_beats_uniform_spacing():
    """Spacing graded as r^(1 - lambda/q) toward the re-entrant corner (lambda = 2/3, q = 2 for
    degree 3: the grading that equidistributes the error of r^lambda), floored at dx^2: smaller
    errors with fewer particles than a uniform spacing."""

    def u(p):
        theta = np.mod(np.arctan2(p[:, 1], p[:, 0]) - np.pi, 2 * np.pi)
        return np.hypot(p[:, 0], p[:, 1]) ** (2 / 3) * np.sin(2 * theta / 3)

    prob = Problem(
        dim=2, domain=L_SHAPE, rhs=0.0, boundary={p: Condition("dirichlet", u) for p in L_SHAPE.parts}, exact=u
    )
    uniform = solve_bvp(prob, Method(spacing=0.02, hdx=2.0))
    graded = solve_bvp(prob, Method(spacing=g.Refinement(0.04, (0.0, 0.0), 0.04, 1.0, 2 / 3), hdx=2.0))
    assert len(graded.u) < len(uniform.u)
    assert graded.errors["l2"] < 0.5 * uniform.errors["l2"]
    assert graded.errors["max"] < 0.5 * uniform.errors["max"]


def test_given_particles_solve_on_their_domain_and_must_carry_its_parts():
    disc = DOMAINS["disc"]
    ps = g.generate_particles(disc, 0.05, seed=1)

    def u(p):
        return p[:, 0] ** 2 - p[:, 1] ** 3

    def lap(p):
        return 2 - 6 * p[:, 1]

    prob = Problem(dim=2, domain=disc, rhs=lap, boundary={"outer": Condition("dirichlet", u)}, exact=u)
    res = solve_bvp(prob, Method(hdx=2.0), particles=ps)
    assert res.errors["max"] < 1e-9  # a cubic: exact for degree 3, to rounding
    assert next(r for r in res.built if r.stage == "particles").details["layout"] == "given"
    ring = g.Annulus([0.3, -0.2], 0.2, 0.7)
    bad = Problem(dim=2, domain=ring, rhs=lap, boundary={p: Condition("dirichlet", u) for p in ring.parts})
    with pytest.raises(ValueError, match="boundary part 'inner' has a condition but no particle"):
        solve_bvp(bad, Method(hdx=2.0), particles=ps)


def _square_mesh(path, m=17):
    """A triangulated unit square written with meshio: sides tagged by gmsh physical groups."""
    import meshio

    x = np.linspace(0, 1, m)
    X, Y = np.meshgrid(x, x, indexing="ij")
    points = np.stack([X.ravel(), Y.ravel(), np.zeros(m * m)], axis=1)
    k = np.arange(m * m).reshape(m, m)
    a, b, c, d = k[:-1, :-1].ravel(), k[1:, :-1].ravel(), k[1:, 1:].ravel(), k[:-1, 1:].ravel()
    triangles = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    sides = {"south": k[:, 0], "east": k[-1, :], "north": k[:, -1], "west": k[0, :]}
    lines = np.concatenate([np.stack([s[:-1], s[1:]], 1) for s in sides.values()])
    tags = np.repeat(np.arange(1, 5), m - 1)
    mesh = meshio.Mesh(
        points,
        [("triangle", triangles), ("line", lines)],
        cell_data={"gmsh:physical": [np.zeros(len(triangles), dtype=int), tags],
                   "gmsh:geometrical": [np.zeros(len(triangles), dtype=int), tags]},
        field_data={name: np.array([t, 1]) for t, name in enumerate(sides, start=1)},
    )  # fmt: skip
    mesh.write(path, file_format="gmsh22", binary=False)


def test_particles_from_a_mesh_file_carry_its_parts_and_outward_normals(tmp_path):
    path = tmp_path / "square.msh"
    _square_mesh(str(path))
    cloud, ps = g.read_particles(path)
    assert cloud.parts == ("south", "east", "north", "west") and cloud.dim == 2
    assert ps.volumes.sum() == pytest.approx(1.0)
    nodes = ps.boundary
    outward = {"south": [0, -1], "east": [1, 0], "north": [0, 1], "west": [-1, 0]}
    for k, name in enumerate(nodes.parts):
        np.testing.assert_allclose(nodes.normals[nodes.part == k], np.tile(outward[name], (17, 1)), atol=1e-12)

    def u(p):
        return p[:, 0] ** 3 - 2 * p[:, 0] * p[:, 1] ** 2

    def lap(p):
        return 6 * p[:, 0] - 4 * p[:, 0]

    def flux(p):  # du/dn on the east side, x = 1
        return 3 * p[:, 0] ** 2 - 2 * p[:, 1] ** 2

    bd = {name: Condition("dirichlet", u) for name in cloud.parts}
    bd["east"] = Condition("neumann", flux)
    res = solve_bvp(Problem(dim=2, domain=cloud, rhs=lap, boundary=bd, exact=u), Method(hdx=2.0), particles=ps)
    assert res.errors["max"] < 1e-8  # a cubic: exact for degree 3, to rounding
    with pytest.raises(ValueError, match="no signed distance"):
        solve_bvp(Problem(dim=2, domain=cloud, rhs=lap, boundary=bd), Method(spacing=0.1))
    with pytest.raises(ValueError, match="path: no file"):
        g.read_particles(tmp_path / "missing.msh")


def test_a_scene_takes_its_particles_from_a_mesh_file(tmp_path):
    from sphkit.scene import load_scene, run_scene

    _square_mesh(str(tmp_path / "square.msh"))
    scene = tmp_path / "mesh.toml"
    scene.write_text(
        '[problem]\ndim = 2\nrhs = "2*x"\nexact = "x**3 - 2*x*y**2"\n'
        'domain = { shape = "mesh", path = "square.msh" }\n'
        "[problem.boundary]\n"
        + "".join(f'{s} = {{ dirichlet = "x**3 - 2*x*y**2" }}\n' for s in ("south", "north", "west"))
        + 'east = { neumann = "3*x**2 - 2*y**2" }\n[kernel]\nhdx = 2.0\n'
    )
    report = run_scene(load_scene(str(scene)))
    assert report["errors"]["max"] < 1e-8 and report["n_unknowns"] == 17 * 17
    text = scene.read_text().replace("square.msh", str(tmp_path / "square.msh"))  # text: no folder to start from
    with pytest.raises(ValueError, match="particles.spacing: the particles come from the mesh file"):
        load_scene(text.replace("[kernel]", "[particles]\nspacing = 0.1\n[kernel]"), allow_outside_paths=True)
    with pytest.raises(ValueError, match="problem.domain.path: path: no file"):
        load_scene(scene.read_text().replace("square.msh", "nothing.msh"))


def _triangle_file(path, points, triangles):
    import meshio

    meshio.Mesh(np.asarray(points, float), [("triangle", np.asarray(triangles))]).write(str(path), binary=False)
    return path


SQUARE = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]


@pytest.mark.parametrize(
    "points, triangles, match",
    [
        ([[0, 0, 0], [1, 0, 1], [1, 1, 1], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], r"span z in \[0, 1\].*plane z = const"),
        ([*SQUARE, [2, 0, 0]], [[0, 1, 2], [0, 2, 3], [0, 1, 4]], "triangle cell 2 has zero area"),
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [np.nan, 1, 0]], [[0, 1, 2], [0, 2, 3]], "node 3 has a non-finite"),
        ([[0, 0, 0], [1, 0, 0], [1, 1e300, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], "node 2 at .* is beyond"),
        (SQUARE, [[0, 1, 2], [0, 2, -5]], r"triangle cell 1 has node indices \[0, 2, -5\] outside 0 \.\. 3"),
        (SQUARE, [[0, 1, 2], [0, 2, 7]], "triangle cell 1 has node indices"),
    ],
)
def test_bad_meshes_are_refused_naming_the_file_and_the_cell_or_node(tmp_path, points, triangles, match):
    path = _triangle_file(tmp_path / "bad.vtk", points, triangles)
    with pytest.raises(ValueError, match=match) as info:
        g.read_particles(path)
    assert "bad.vtk" in str(info.value)


def test_a_mesh_in_a_plane_z_const_reads_with_its_area(tmp_path):
    path = _triangle_file(tmp_path / "lifted.vtk", np.add(SQUARE, [0, 0, 2.5]), [[0, 1, 2], [0, 2, 3]])
    cloud, ps = g.read_particles(path)
    assert cloud.measure == pytest.approx(1.0) and ps.volumes.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("text", ["", "hello world\nnot a mesh\n"])
def test_an_unreadable_mesh_file_is_a_value_error_naming_it(tmp_path, text):
    path = tmp_path / "garbage.vtk"
    path.write_text(text)
    with pytest.raises(ValueError, match="path: meshio cannot read .*garbage.vtk"):
        g.read_particles(path)


SQUARE_2D = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: g.Polygon(SQUARE_2D * 1e300), "polygon: coordinates must be at most 1e\\+100"),
        (lambda: g.Polygon(SQUARE_2D * 1e-300), "polygon: edge 0 of vertices 1e-300 is outside .* 1e-100 to 1e\\+100"),
        (lambda: g.Disc([0, 0], 1e300), "disc: radius 1e\\+300 is outside the lengths a shape takes"),
        (lambda: g.Disc([0, 0], 1e-300), "disc: radius 1e-300 is outside"),
        (lambda: g.Disc([1e9, 0], 1e-3), "disc: radius 0.001 is below 1e-10 of its largest coordinate"),
        (lambda: g.Box([0, 0], [1e-300, 1]), "box: the shortest side 1e-300"),
        (lambda: g.Annulus([1e5, 0], 1.0, 1.0 + 1e-6), "annulus: the width 1e-06 is below 1e-10"),
    ],
)
def test_shapes_beyond_the_scales_float64_resolves_are_refused_naming_the_limit(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.parametrize("scale", [1e-99, 1e99])
def test_shapes_at_extreme_but_allowed_scales_give_the_same_particles(scale):
    plate = g.Box([0, 0], [scale, scale]) - g.Disc([scale / 2, scale / 2], scale / 4).rename(outer="hole")
    ps = g.generate_particles(plate, scale / 10)
    unit = g.generate_particles(g.Box([0, 0], [1, 1]) - g.Disc([0.5, 0.5], 0.25).rename(outer="hole"), 0.1)
    assert len(ps.points) == len(unit.points)
    np.testing.assert_allclose(ps.points / scale, unit.points, atol=1e-12)
    assert ps.volumes.sum() == pytest.approx(plate.measure)


def test_empty_combinations_are_refused_naming_the_shape():
    with pytest.raises(ValueError, match="the difference is empty"):
        g.generate_particles(g.Box([0, 0], [1, 1]) - g.Disc([0.5, 0.5], 2.0), 0.1)
    apart = g.Disc([0, 0], 1) & g.Disc([1.5, 1.5], 1).rename(outer="other")
    with pytest.raises(ValueError, match="the intersection is empty"):
        g.generate_particles(apart, 0.1)
    with pytest.raises(ValueError, match="intersection: the operands' bounding boxes do not overlap"):
        g.Disc([0, 0], 1) & g.Disc([3, 0], 1).rename(outer="other")
    twice = g.Box([0, 0], [1, 1]) | g.Box([0, 0], [1, 1]).rename(left="l", right="r", bottom="b", top="t")
    with pytest.raises(ValueError, match="union has no boundary particle left.*boundaries coincide"):
        g.generate_particles(twice, 0.1)


def test_a_union_of_many_shapes_is_flat_and_generates():
    chain = g.Disc([0, 0], 0.01)
    for k in range(1, 1200):
        chain = chain | g.Disc([0.005 * k, 0], 0.01).rename(outer=f"o{k}")
    assert len(chain.operands) == 1200 and len(chain.parts) == 1200
    ps = g.generate_particles(chain, 0.004)
    assert np.all(chain.distance(ps.points) < 1e-12) and len(ps.points) > 5000
    assert set(np.unique(ps.boundary.part)) >= {0, 1199}
    plate = g.Box([0, 0], [1, 1])
    for i in range(20):
        plate = plate - g.Disc([0.025 + i / 20, 0.5], 0.01).rename(outer=f"h{i}")
    assert len(plate.operands) == 21 and plate.describe()["operands"][1]["rename"] == {"outer": "h0"}
    assert plate.measure == pytest.approx(1 - 20 * np.pi * 1e-4, rel=1e-3)


def test_a_refinement_narrower_than_the_probe_grid_is_resolved_and_one_narrower_than_its_spacing_refused():
    with pytest.raises(ValueError, match="refine radius 0.01 is below the spacing 0.05"):
        g.Refinement(0.05, (0.503, 0.497), 0.01, 0.01)
    ref = g.Refinement(0.01, (0.503, 0.497), 0.05, 0.01)
    ps = g.generate_particles(g.Box([0, 0], [1, 1]), ref)
    r = np.hypot(ps.points[:, 0] - 0.503, ps.points[:, 1] - 0.497)
    radii = np.linspace(0, 0.005, 400)
    expected = np.trapezoid(2 * np.pi * radii / ref(np.stack([0.503 + radii, 0.497 + 0 * radii], 1)) ** 2, radii)
    assert np.sum(r < 0.005) >= 0.7 * expected  # about 10 particles within half the radius


def test_nesting_of_mixed_combinations_is_evaluated_up_to_its_limit_and_refused_beyond():
    from sphkit.geometry.domain import MAX_NESTING

    plate = g.Box([0, 0], [1, 1])
    for k in range(MAX_NESTING // 2):
        plate = (plate | g.Disc([1 + 0.001 * k, 0.5], 0.01).rename(outer=f"o{k}")) - g.Disc(
            [0.3 + 0.002 * k, 0.5], 0.0005
        ).rename(outer=f"h{k}")
    assert plate.depth == MAX_NESTING
    inside, outside = plate.distance(np.array([[0.1, 0.1], [2.0, 2.0]]))
    assert inside < 0 < outside
    with pytest.raises(ValueError, match=f"union: combinations nested {MAX_NESTING + 1} deep, more than the"):
        plate | g.Disc([0.5, 1.0], 0.1).rename(outer="last")


def test_ctrl_c_stops_a_long_polygon_particle_generation():
    """Particles on a polygon of many edges, sized to take about three seconds, stop within
    half a second of SIGINT with KeyboardInterrupt, and the process stays usable."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from interrupting import interrupt_after_ready

    script = """
        import signal, time, numpy as np
        from sphkit import geometry
        signal.signal(signal.SIGINT, signal.default_int_handler)  # background jobs start with it ignored
        t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
        poly = geometry.Polygon(np.stack([np.cos(t), np.sin(t)], axis=1))
        start = time.perf_counter()
        geometry.generate_particles(poly, 0.01)
        took = time.perf_counter() - start
        spacing = 0.01 * (took / 3.0) ** 0.5  # the time goes as the particle count, 1 / spacing^2
        print("ready", flush=True)
        try:
            geometry.generate_particles(poly, spacing)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            print(len(geometry.generate_particles(poly, 0.1).points) > 100, flush=True)
        """
    out, elapsed = interrupt_after_ready(script, wait=1.0, until="interrupted")
    assert out == ["interrupted", "True"]
    assert elapsed < 0.5, f"took {elapsed:.2f} s to stop"


def test_ctrl_c_stops_a_long_polygon_distance():
    """Signed distances to a polygon of many edges, sized to take about two seconds, stop
    within half a second of SIGINT with KeyboardInterrupt, and the process stays usable."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from interrupting import interrupt_after_ready

    script = """
        import signal, time, numpy as np
        from sphkit import geometry
        signal.signal(signal.SIGINT, signal.default_int_handler)  # background jobs start with it ignored
        t = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
        poly = geometry.Polygon(np.stack([np.cos(t), np.sin(t)], axis=1))
        x = np.random.default_rng(0).uniform(-1, 1, (20_000, 2))
        start = time.perf_counter()
        poly.distance(x)
        per_point = (time.perf_counter() - start) / len(x)
        x = np.random.default_rng(1).uniform(-1, 1, (int(2.0 / per_point), 2))
        print("ready", flush=True)
        try:
            poly.distance(x)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            print(bool(poly.distance(np.zeros((1, 2)))[0] < 0), flush=True)
        """
    out, elapsed = interrupt_after_ready(script, wait=0.3)
    assert out == ["interrupted", "True"]
    assert elapsed < 0.5, f"took {elapsed:.2f} s to stop"


@pytest.mark.parametrize(
    "domain",
    [
        g.Box([0, 0], [1, 2]),
        g.Disc([0, 0], 1),
        g.Polygon([[0, 0], [2, 0], [2, 1], [0, 1.5]]),
        g.Annulus([0, 0], 0.5, 1),
        g.Box([0, 0, 0], [1, 2, 0.5]),
        g.Ball([0, 0, 0], 1),
        g.Box([0, 0], [2, 2]) - g.Disc([1, 1], 0.5).rename(outer="hole"),
    ],
)
def test_the_boundary_size_is_what_its_samples_cover(domain):
    """boundary_size (length or area) against the samples sample_boundary places: each covers
    about spacing^(d-1) of the boundary (a combination counts its operands' boundaries in its
    bounding box, here all of them)."""
    spacing = 0.02
    field, _ = spacing_field(spacing, domain.dim)
    operands = getattr(domain, "operands", [domain])
    covered = sum(len(d.sample_boundary(field, spacing).points) for d in operands) * spacing ** (domain.dim - 1)
    assert covered == pytest.approx(domain.boundary_size(spacing), rel=0.1)


# boundary samples in a window (the box a combination asks its operands for samples in)

WINDOWED = {
    "box2": g.Box([0, 0], [2, 1]),
    "box3": g.Box([0, 0, 0], [1, 2, 0.5]),
    "disc": g.Disc([0.3, -0.2], 0.7),
    "ball": g.Ball([0.1, 0, -0.2], 1.0),
    "annulus": g.Annulus([0, 0], 0.3, 1.0),
    "shell": g.Shell([0, 0, 0], 0.5, 1.0),
    "lshape": L_SHAPE,
    "holed": g.Polygon([[0, 0], [3, 0], [3, 3], [0, 3]], holes=[[[1, 1], [2, 1], [2, 2]]]),
    "renamed": g.Disc([0, 0], 1).rename(outer="rim"),
    "hole": SQUARE_WITH_HOLE,
    "nested": (g.Ball([0, 0, 0], 1) - g.Ball([0.5, 0, 0.5], 0.4).rename(outer="dent"))
    & g.Box([-2, -2, -0.5], [2, 2, 1]),
}


def VARYING(p):
    """A spacing that varies along every curve and surface here."""
    return 0.06 + 0.04 * np.sin(3 * p[:, 0] + 2 * p[:, 1])


def _windows(domain, count, seed):
    """Random boxes about `domain`'s bounds: most cut its boundary, some miss it."""
    rng = np.random.default_rng(seed)
    lo, hi = domain.bounds()
    pad = 0.2 * (hi - lo)
    for _ in range(count):
        a, b = rng.uniform(lo - pad, hi + pad, (2, domain.dim))
        yield np.minimum(a, b), np.maximum(a, b)


def _inside(points, window):
    return np.all((points >= window[0]) & (points <= window[1]), axis=1)


def _assert_same_samples(part, whole, window, spacing):
    """`part` is `whole` cut to `window`: the same points in order (to rounding), normals, parts."""
    keep = _inside(whole.points, window)
    assert len(part.points) == keep.sum()
    np.testing.assert_allclose(part.points, whole.points[keep], rtol=0, atol=1e-9 * spacing)
    np.testing.assert_allclose(part.normals, whole.normals[keep], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(part.part, whole.part[keep])
    assert part.parts == whole.parts


@pytest.mark.parametrize("name", WINDOWED)
def test_a_window_holds_the_whole_boundarys_samples_in_it_at_a_uniform_spacing(name):
    """sample_boundary in a window against the whole boundary's sample cut to it: the same points
    (to rounding: a curve's points in a window are equal steps of its parameter, the whole
    curve's are interpolated by arc length), with their normals and parts."""
    dom, spacing = WINDOWED[name], 0.05
    field, _ = spacing_field(spacing, dom.dim)
    whole = dom.sample_boundary(field, spacing)
    cut = 0
    for window in _windows(dom, 25, seed=1):
        _assert_same_samples(dom.sample_boundary(field, spacing, window), whole, window, spacing)
        cut += bool(np.any(_inside(whole.points, window)))
    assert cut >= 10  # most windows hold part of the boundary


@pytest.mark.parametrize("name", ["box2", "disc", "annulus", "lshape", "holed", "renamed", "hole"])
def test_a_window_holds_the_whole_curves_samples_in_it_at_a_varying_spacing(name):
    """In 2D a curve's samples in a window are the whole curve's there whatever the spacing: its
    arc length in local spacings fixes where each falls."""
    dom = WINDOWED[name]
    field, _ = spacing_field(VARYING, dom.dim)
    whole = dom.sample_boundary(field, 0.02)
    for window in _windows(dom, 25, seed=2):
        _assert_same_samples(dom.sample_boundary(field, 0.02, window), whole, window, 0.02)


@pytest.mark.parametrize("name", ["box3", "ball", "shell", "nested", "ellipse"])
def test_a_window_covers_the_boundary_in_it_at_a_varying_spacing(name):
    """With a varying spacing a surface's samples (and an implicit curve's) in a window are thinned
    there alone, so they may differ from the whole sample's: they lie in the window and on the
    boundary, no two of a part closer than 0.9 of the smaller of their spacings (what thinning at
    0.9 of the spacing keeps), and each whole sample one spacing inside the window has one within
    0.9 of its spacing (it was a candidate there too)."""
    from scipy.spatial import cKDTree

    dom = WINDOWED.get(name) or DOMAINS[name]
    field, _ = spacing_field(VARYING, dom.dim)
    smallest = 0.02
    whole = dom.sample_boundary(field, smallest)
    s_whole = field(whole.points)
    tol = 1e-6 if name == "ellipse" else 1e-9
    for window in _windows(dom, 12, seed=3):
        part = dom.sample_boundary(field, smallest, window)
        assert np.all(_inside(part.points, window))
        assert np.max(np.abs(dom.distance(part.points)), initial=0.0) < tol
        s = field(part.points)
        for k in range(len(part.parts)):
            mine = np.flatnonzero(part.part == k)
            pairs = cKDTree(part.points[mine]).query_pairs(0.9 * s.max(initial=0.0), output_type="ndarray")
            i, j = mine[pairs[:, 0]], mine[pairs[:, 1]]
            gap = np.linalg.norm(part.points[i] - part.points[j], axis=1)
            assert np.all(gap >= 0.9 * np.minimum(s[i], s[j]) * (1 - 1e-9))
        deep = _inside(whole.points, (window[0] + s_whole[:, None], window[1] - s_whole[:, None]))
        if np.any(deep):
            near, _ = cKDTree(part.points).query(whole.points[deep])
            assert np.all(near <= 0.9 * s_whole[deep] * (1 + 1e-9))


@pytest.mark.parametrize(
    "domain",
    [
        g.Disc([0, 0], 1) & g.Box([0.6, -0.3], [1.4, 0.3]),
        g.Ball([0, 0, 0], 1) & g.Box([0.6, -0.3, -0.3], [1.4, 0.3, 0.3]),
        g.Box([-1, -1, -1], [1, 1, 1]) - g.Ball([0.9, 0.9, 0.9], 0.4).rename(outer="dent"),
    ],
)
def test_a_combination_keeps_what_its_operands_whole_samples_would_give(domain):
    """A combination's samples (its operands' in its window) against the operands' whole samples
    kept where they lie strictly inside the other operand (intersection; for the difference's
    first operand, strictly outside the hole; the hole's strictly inside the first, normals
    reversed): the same points, normals and parts."""
    spacing = 0.05
    field, _ = spacing_field(spacing, domain.dim)
    first, second = domain.operands
    a, b = first.sample_boundary(field, spacing), second.sample_boundary(field, spacing)
    tol = 1e-9 * spacing
    if isinstance(domain, g.Intersection):
        keep_a, keep_b, flip = second.distance(a.points) < -tol, first.distance(b.points) < -tol, 1.0
    else:
        keep_a, keep_b, flip = second.distance(a.points) > tol, first.distance(b.points) < -tol, -1.0
    points = np.vstack([a.points[keep_a], b.points[keep_b]])
    normals = np.vstack([a.normals[keep_a], flip * b.normals[keep_b]])
    parts = np.concatenate([a.part[keep_a], b.part[keep_b] + len(first.parts)])
    got = domain.sample_boundary(field, spacing)
    assert len(got.points) == len(points) > 0
    np.testing.assert_allclose(got.points, points, rtol=0, atol=1e-9 * spacing)
    np.testing.assert_allclose(got.normals, normals, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got.part, parts)


def test_bad_windows_are_refused():
    box = WINDOWED["box2"]
    field, _ = spacing_field(0.1, 2)
    with pytest.raises(ValueError, match="window must be None or a pair"):
        box.sample_boundary(field, 0.1, [0, 1, 2])
    with pytest.raises(ValueError, match="window: lo and hi must have 2 entries each"):
        box.sample_boundary(field, 0.1, ([0, 0, 0], [1, 1, 1]))
    with pytest.raises(ValueError, match="window: needs lo <= hi"):
        box.sample_boundary(field, 0.1, ([1, 0], [0, 1]))
    with pytest.raises(ValueError, match="window: needs lo <= hi"):
        box.boundary_size(0.1, ([np.nan, 0], [1, 1]))
    with pytest.raises(TypeError, match="window lo must be an array of real numbers"):
        box.sample_boundary(field, 0.1, (["a", 0], [1, 1]))


def test_a_large_ball_cut_to_a_small_box_at_its_surface_is_sampled_near_the_box_only():
    """A ball of radius 9.7 cut to a box of side 0.016 across its surface, at spacing 0.0016:
    the whole sphere would take 4.6e8 samples. The sphere is sampled in the band between the
    window's z-bounds only (the box grown by WINDOW_MARGIN spacings), whose area (Archimedes:
    2 pi R times its height) is what boundary_size counts with the box's faces; a few hundred
    of its samples lie in the window, and the particles lie in the ball and the box."""
    from sphkit.geometry.domain import WINDOW_MARGIN

    radius, side, spacing = 9.7, 0.016, 0.0016
    c = radius / np.sqrt(3)
    ball, box = g.Ball([0, 0, 0], radius), g.Box([c - side / 2] * 3, [c + side / 2] * 3)
    dom = ball & box
    height = side + 2 * WINDOW_MARGIN * spacing
    assert dom.boundary_size(spacing) == pytest.approx(2 * np.pi * radius * height + 6 * side**2)
    field, _ = spacing_field(spacing, 3)
    pad = WINDOW_MARGIN * spacing
    cap = ball.sample_boundary(field, spacing, (box.lo - pad, box.hi + pad))
    assert 50 < len(cap.points) < 2000
    ps = g.generate_particles(dom, spacing)
    assert ps.report["boundary"] > 100
    assert np.all(ball.distance(ps.points) < 1e-9) and np.all(box.distance(ps.points) < 1e-9)
    on_sphere = np.abs(ball.distance(ps.points)) < 1e-9
    assert on_sphere.sum() > 20  # the cap is sampled, not lost


def test_an_operand_far_larger_than_its_combination_costs_nothing_beyond_it():
    """The ball of radius 9.7 cut to a box of side 0.016 at its centre, at spacing 0.0016 (refused
    while the whole sphere was sampled): the sphere misses the box's window, so the particles are
    the box's own."""
    box = g.Box([0, 0, 0], [0.016] * 3)
    small = g.Ball([0, 0, 0], 9.7) & box
    np.testing.assert_array_equal(g.generate_particles(small, 0.0016).points, g.generate_particles(box, 0.0016).points)


def test_a_boundary_too_large_to_sample_is_refused_before_it_is_sampled():
    """A ball of radius 9.7 less one 1e-5 smaller keeps both spheres whole (its window is the
    outer ball's box): 9.2e8 samples at spacing 0.0016 (2 x 4 pi 9.7^2 / 0.0016^2, about), a
    MemoryError before any is placed, though its interior is small."""
    skin = g.Ball([0, 0, 0], 9.7) - g.Ball([0, 0, 0], 9.69999).rename(outer="inner")
    with pytest.raises(MemoryError, match=r"sampling the boundary takes about 9\.2\de\+08 points"):
        g.generate_particles(skin, 0.0016)


def test_a_face_beyond_a_refinement_has_the_spacing_there():
    """A lone box's face where the spacing is uniform but larger than the smallest (beyond a
    refinement) is thinned to that spacing, not left at the smallest's lattice."""
    ref = g.Refinement(0.1, (0.5, 0.5, 0.5), 0.5, 0.3)  # 0.05 at the centre, 0.1 from 0.3 out
    pts = g.generate_particles(g.Box([0, 0, 0], [1, 1, 1]), ref).points
    from scipy.spatial import cKDTree

    face = pts[np.abs(pts[:, 0]) < 1e-12]
    gaps = cKDTree(face).query(face, k=2)[0][:, 1]
    assert np.median(gaps) > 0.8 * 0.1, f"face particles {np.median(gaps):.3f} apart at spacing 0.1"
