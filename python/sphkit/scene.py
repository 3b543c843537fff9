"""Scenes: one boundary value problem (or, with a ``[time]`` table, a time-dependent one) and
how to solve it, from a TOML file or a dict.

:func:`load_scene` reads TOML (a path or the text itself), :func:`scene_from_dict` validates a
dict with the same layout and :func:`run_scene` solves it and returns the JSON-ready report.
The schema (every key, its default, and what it maps to) is the table under "Scenes" in the README.
Validation is strict: unknown keys, missing keys, wrong types, bad expressions and settings
that contradict each other raise ``ValueError``/``TypeError`` naming the dotted key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import geometry
from .boundary import SIDES, TREATMENTS, Condition
from .bvp import Method, Problem, solve_bvp
from .evolve import EvolveResult, evolve
from .expressions import compile_expression
from .integrators import INTEGRATORS
from .kernels import KERNELS
from .linalg import METHODS, PRECONDITIONERS
from .operators import LAPLACIAN_FORMS, check_degree, parse_form_label
from .particles import LAYOUTS, ParticleSet

DEFAULT_DEGREE = 3
#: the most particles a scene may ask for
MAX_PARTICLES = 5_000_000
#: the largest integer a scene may hold (a seed is an unsigned 64-bit number)
MAX_INTEGER = 2**64 - 1
#: the keys of each shape of `problem.domain` as a table (besides `shape` and `rename`)
SHAPES: dict[str, tuple[set[str], set[str]]] = {  # shape: (required, optional)
    "box": ({"lo", "hi"}, set()),
    "disc": ({"center", "radius"}, set()),
    "ball": ({"center", "radius"}, set()),
    "annulus": ({"center", "inner_radius", "outer_radius"}, set()),
    "shell": ({"center", "inner_radius", "outer_radius"}, set()),
    "polygon": ({"vertices"}, {"holes", "labels"}),
    "sdf": ({"expression", "bounds"}, {"part"}),
    "union": ({"operands"}, set()),
    "intersection": ({"operands"}, set()),
    "difference": ({"operands"}, set()),
}

_SCHEMA = {
    "title": None,
    "description": None,
    "problem": {"dim", "domain", "a", "b", "c", "rhs", "exact", "name", "boundary", "initial"},
    "particles": {"n", "spacing", "refine", "layout", "jitter", "seed"},
    "kernel": {"name", "h", "options"},
    "operator": {"laplacian", "degree", "boundary"},
    "solver": {"method", "preconditioner", "rtol", "tolerance"},
    "time": {"t_end", "dt", "cfl", "integrator", "outputs", "check"},
}


@dataclass(frozen=True)
class TimeSettings:
    """A scene's ``[time]`` table: the arguments of :func:`sphkit.evolve`."""

    t_end: float
    dt: float | None = None
    cfl: float | None = None
    integrator: str = "bdf2"
    outputs: tuple[float, ...] | None = None
    check: bool = True


@dataclass
class Scene:
    """A :class:`~sphkit.bvp.Problem` and a :class:`~sphkit.bvp.Method`, with a title and the
    source text's settings (``settings``, the validated dict) for reports."""

    problem: Problem
    method: Method
    title: str = ""
    description: str = ""
    settings: dict = field(default_factory=dict)
    #: the particles read from a mesh file (``problem.domain.shape = "mesh"``), else None
    particles: ParticleSet | None = None
    #: the ``[time]`` table of a time-dependent scene, else None
    time: TimeSettings | None = None
    #: ``solver.tolerance``: the max error to reach, sphkit choosing n, h and degree
    tolerance: float | None = None


def load_scene(source) -> Scene:
    """A scene from a file (a ``Path``, or a ``str`` naming an existing file, or one without
    newlines and ``=`` signs: a path either way) or from TOML text; the file is UTF-8 (a byte-order
    mark is allowed)."""
    if isinstance(source, Path) or (isinstance(source, str) and _names_a_file(source)):
        text = _read_scene_file(Path(source))
    elif isinstance(source, str):
        text = source
    else:
        raise TypeError(f"load_scene takes a path or TOML text, got {type(source).__name__}")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"scene is not valid TOML: {exc}") from None
    except RecursionError:
        raise ValueError("scene is nested too deeply to be a scene (arrays or tables within each other)") from None
    folder = Path(source).parent if isinstance(source, Path) or _names_a_file(source) else None
    return scene_from_dict(data, folder=folder)


def _names_a_file(source: str) -> bool:
    """Whether `source` is meant as a path rather than TOML text."""
    if "\n" in source:
        return False
    try:
        exists = Path(source).exists()
    except (OSError, ValueError):  # a name too long for a path, or with a NUL byte
        exists = False
    return exists or "=" not in source


def _read_scene_file(path: Path) -> str:
    if not path.exists():
        hint = " (the name ends in a space)" if str(path) != str(path).rstrip() else ""
        raise ValueError(f"scene file {str(path)!r} does not exist{hint}")
    if not path.is_file():
        raise ValueError(f"scene file {str(path)!r} is not a regular file")
    data = path.read_bytes()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"scene file {str(path)!r} is not UTF-8 text (byte {data[exc.start]:#04x} at offset {exc.start}): "
            "save it as UTF-8"
        ) from None


def _table(d, key) -> dict:
    if not isinstance(d, dict):
        raise TypeError(f"{key}: expected a table, got {type(d).__name__}")
    return d


def _unknown(d: dict, allowed, prefix: str):
    for k in d:
        if k not in allowed:
            raise ValueError(f"{prefix}{k}: unknown key; allowed here: {', '.join(sorted(allowed))}")


def _number(d, key, full, default=None, *, integer=False):
    if key not in d:
        if default is None:
            raise ValueError(f"{full}: missing required key")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise TypeError(f"{full}: expected a number, got {type(v).__name__} {v!r}")
    if integer and not isinstance(v, int):
        raise TypeError(f"{full}: expected an integer, got {v!r}")
    if isinstance(v, int) and abs(v) > MAX_INTEGER:
        raise ValueError(f"{full}: {str(v)[:20]}... is too large (at most {MAX_INTEGER})")
    if not math.isfinite(v):
        raise ValueError(f"{full}: must be finite, got {v!r}")
    return v


def _choice(d, key, full, choices, default):
    v = d.get(key, default)
    if not isinstance(v, str) or v not in choices:
        raise ValueError(f"{full}: must be one of {', '.join(choices)}, got {v!r}")
    return v


def _parse_box(dom, dim: int) -> list:
    if not isinstance(dom, list) or len(dom) != dim:
        raise ValueError(
            f"problem.domain: expected {dim} [lo, hi] pair(s) (one per axis) or a table with a shape, got {dom!r}"
        )
    domain = []
    for k, axis in enumerate(dom):
        key = f"problem.domain[{k}]"
        if not isinstance(axis, list) or len(axis) != 2:
            raise ValueError(f"{key}: expected [lo, hi], got {axis!r}")
        lo, hi = (_number({"v": v}, "v", key) for v in axis)
        if not hi > lo:
            raise ValueError(f"{key}: needs hi > lo, got [{lo}, {hi}]")
        domain.append([float(lo), float(hi)])
    return domain


def _numbers(value, key: str) -> list:
    """A (nested) list of finite numbers."""
    if isinstance(value, list):
        return [_numbers(v, f"{key}[{k}]") for k, v in enumerate(value)]
    return float(_number({"v": value}, "v", key))


def _parse_domain(d: dict, dim: int, key: str) -> geometry.Domain:
    """A geometry domain from its table (see :data:`SHAPES`); errors name the key."""
    shape = d.get("shape")
    if shape not in SHAPES:
        raise ValueError(f"{key}.shape: must be one of {', '.join(SHAPES)}, got {shape!r}")
    required, optional = SHAPES[shape]
    _unknown(d, required | optional | {"shape", "rename"}, f"{key}.")
    for k in sorted(required - set(d)):
        raise ValueError(f"{key}.{k}: missing required key (shape {shape!r} needs {', '.join(sorted(required))})")
    try:
        if shape in ("union", "intersection", "difference"):
            ops = d["operands"]
            if not isinstance(ops, list) or len(ops) < 2:
                raise ValueError(f"{key}.operands: expected a list of at least two domain tables, got {ops!r}")
            parts = [
                _parse_domain(_table(o, f"{key}.operands[{k}]"), dim, f"{key}.operands[{k}]") for k, o in enumerate(ops)
            ]
            out = parts[0]
            for other in parts[1:]:
                out = {"union": out | other, "intersection": out & other, "difference": out - other}[shape]
        elif shape == "sdf":
            part = d.get("part", "boundary")
            fn = compile_expression(d["expression"], f"{key}.expression", dim)
            out = geometry.Implicit(fn, _numbers(d["bounds"], f"{key}.bounds"), part, text=d["expression"])
        elif shape == "polygon":
            holes = _numbers(d.get("holes", []), f"{key}.holes")
            out = geometry.Polygon(_numbers(d["vertices"], f"{key}.vertices"), holes, d.get("labels"))
        else:
            cls = {"box": geometry.Box, "disc": geometry.Disc, "ball": geometry.Ball,
                   "annulus": geometry.Annulus, "shell": geometry.Shell}[shape]  # fmt: skip
            args = {k: _numbers(d[k], f"{key}.{k}") for k in required}
            out = cls(**args)
        if "rename" in d:
            out = out.rename(**_table(d["rename"], f"{key}.rename"))
    except (ValueError, TypeError) as exc:
        if str(exc).startswith(key):
            raise
        raise type(exc)(f"{key}: {exc}") from None
    if out.dim != dim:
        raise ValueError(f"{key}: the {shape} is {out.dim}D but problem.dim is {dim}")
    return out


def _read_mesh(d: dict, dim: int, folder: Path | None) -> tuple[geometry.PointCloud, ParticleSet]:
    """problem.domain = { shape = "mesh", path = "..." }: the particles of a mesh file (relative
    paths from the scene file's folder)."""
    _unknown(d, {"shape", "path"}, "problem.domain.")
    path = d.get("path")
    if not isinstance(path, str):
        raise ValueError(f"problem.domain.path: expected the mesh file's path, got {path!r}")
    full = Path(path) if Path(path).is_absolute() or folder is None else folder / path
    try:
        cloud, ps = geometry.read_particles(full)
    except (ValueError, ImportError) as exc:
        raise ValueError(f"problem.domain.path: {exc}") from None
    if cloud.dim != dim:
        raise ValueError(f"problem.domain.path: the mesh is {cloud.dim}D but problem.dim is {dim}")
    return cloud, ps


def _parse_time(t: dict) -> TimeSettings:
    """The ``[time]`` table."""
    _unknown(t, _SCHEMA["time"], "time.")
    if "t_end" not in t:
        raise ValueError("time.t_end: missing required key")
    values = {}
    for k in ("t_end", "dt", "cfl"):
        if k in t:
            v = float(_number(t, k, f"time.{k}"))
            if not v > 0:
                raise ValueError(f"time.{k}: must be > 0, got {v}")
            values[k] = v
    if "dt" in values and "cfl" in values:
        raise ValueError("time.cfl: give time.dt or time.cfl, not both")
    integrator = _choice(t, "integrator", "time.integrator", tuple(INTEGRATORS), "bdf2")
    outputs = None
    if "outputs" in t:
        raw = t["outputs"]
        if not isinstance(raw, list) or any(isinstance(v, list) for v in raw):
            raise TypeError(f"time.outputs: expected a list of times, got {raw!r}")
        outputs = tuple(_numbers(raw, "time.outputs"))
        if not outputs or any(not 0 < v <= values["t_end"] for v in outputs):
            raise ValueError(f"time.outputs: times in (0, t_end = {values['t_end']:g}], got {t['outputs']!r}")
    check = t.get("check", True)
    if not isinstance(check, bool):
        raise TypeError(f"time.check: expected true or false, got {check!r}")
    return TimeSettings(integrator=integrator, outputs=outputs, check=check, **values)


def _parse_problem(p: dict, folder: Path | None = None, timed: bool = False) -> tuple[Problem, ParticleSet | None]:
    """The problem table; with `timed` (a ``[time]`` table) ``initial`` is required and ``t``
    may appear in ``rhs``, boundary values and ``exact``."""
    _unknown(p, _SCHEMA["problem"], "problem.")
    dim = _number(p, "dim", "problem.dim", integer=True)
    if dim not in (1, 2, 3):
        raise ValueError(f"problem.dim: must be 1, 2 or 3, got {dim}")
    if "domain" not in p:
        raise ValueError("problem.domain: missing required key")
    dom = p["domain"]
    given = None
    if isinstance(dom, dict) and dom.get("shape") == "mesh":
        domain, given = _read_mesh(dom, dim, folder)
    else:
        domain = _parse_domain(dom, dim, "problem.domain") if isinstance(dom, dict) else _parse_box(dom, dim)
    a = float(_number(p, "a", "problem.a", 1.0))
    if a == 0:
        raise ValueError("problem.a: must be non-zero (the equation must be second order)")
    c = float(_number(p, "c", "problem.c", 0.0))
    b_raw = p.get("b", 0.0)
    if isinstance(b_raw, list):
        if len(b_raw) != dim:
            raise ValueError(f"problem.b: a list needs {dim} entries (one per axis), got {len(b_raw)}")
        b = tuple(float(_number({"v": v}, "v", f"problem.b[{k}]")) for k, v in enumerate(b_raw))
        if not any(b):
            b = 0.0
    else:
        b = float(_number(p, "b", "problem.b", 0.0))
        if b != 0 and dim > 1:
            raise ValueError(f"problem.b: in {dim}D give one coefficient per axis, e.g. b = [{b}, 0.0]")
    if "rhs" not in p:
        raise ValueError("problem.rhs: missing required key")
    if timed and "initial" not in p:
        raise ValueError("problem.initial: missing required key (u at t = 0 of a time-dependent scene)")
    if "initial" in p and not timed:
        raise ValueError("problem.initial: only for a time-dependent scene (add a [time] table with t_end)")
    rhs = compile_expression(p["rhs"], "problem.rhs", dim, time=timed)
    exact = compile_expression(p["exact"], "problem.exact", dim, time=timed) if "exact" in p else None
    initial = compile_expression(p["initial"], "problem.initial", dim) if timed else None
    name = p.get("name", "scene")
    if not isinstance(name, str):
        raise TypeError(f"problem.name: expected a string, got {type(name).__name__}")
    if "boundary" not in p:
        raise ValueError("problem.boundary: missing required table")
    bd = _table(p["boundary"], "problem.boundary")
    box = not isinstance(domain, geometry.Domain)
    sides = [s for axis in SIDES[:dim] for s in axis] if box else list(domain.parts)
    what = "side" if box else "part"
    boundary = {}
    for side, cond in bd.items():
        key = f"problem.boundary.{side}"
        if side not in sides:
            other = [s for axis in SIDES for s in axis]
            why = (
                (f"does not exist in {dim}D" if side in other else "is not a side")
                if box
                else "is not a part of the domain"
            )
            where = f"sides in {dim}D" if box else "the domain's parts"
            raise ValueError(f"{key}: {what} {side!r} {why}; {where}: {', '.join(sides)}")
        cond = _table(cond, key)
        if len(cond) != 1 or next(iter(cond)) not in ("dirichlet", "neumann"):
            raise ValueError(
                f"{key}: expected exactly one of {{ dirichlet = ... }} or {{ neumann = ... }}, got {cond!r}"
            )
        kind, value = next(iter(cond.items()))
        boundary[side] = Condition(kind, compile_expression(value, f"{key}.{kind}", dim, time=timed))
    missing = [s for s in sides if s not in boundary]
    if missing:
        raise ValueError(
            f"problem.boundary.{missing[0]}: missing condition (every {what} needs one: {', '.join(sides)})"
        )
    problem = Problem(
        dim=dim, domain=domain, rhs=rhs, boundary=boundary, a=a, b=b, c=c, exact=exact, name=name, initial=initial
    )
    return problem, given


def _parse_method(data: dict, problem: Problem, given: bool = False) -> Method:
    dim = problem.dim
    parts = _table(data.get("particles", {}), "particles")
    _unknown(parts, _SCHEMA["particles"], "particles.")
    if given:
        for k in parts:
            raise ValueError(f"particles.{k}: the particles come from the mesh file (problem.domain.path)")
        parts = {"n": 100}
    layouts = ("auto", *LAYOUTS, *geometry.LAYOUTS)
    layout = _choice(parts, "layout", "particles.layout", tuple(dict.fromkeys(layouts)), "auto")
    region = problem.geometry
    generated = region is not None or layout == "front"
    if "spacing" in parts and not generated:
        raise ValueError("particles.spacing: only for a geometry domain or layout = 'front'; on a box lattice give n")
    if "n" not in parts and not ("spacing" in parts and generated):
        raise ValueError("particles.n: missing required key" + (" (or give particles.spacing)" if generated else ""))
    n = _number(parts, "n", "particles.n", 100, integer=True)
    if n < 3:
        raise ValueError(f"particles.n: must be >= 3 per axis, got {n}")
    if not generated and n**dim > MAX_PARTICLES:
        raise ValueError(f"particles.n: {n} per axis in {dim}D is {n**dim} particles (limit {MAX_PARTICLES:.0e})")
    spacing = None
    if "spacing" in parts:
        spacing = float(_number(parts, "spacing", "particles.spacing"))
        if spacing <= 0:
            raise ValueError(f"particles.spacing: must be > 0 (a length), got {spacing}")
    if "refine" in parts:
        spacing = _parse_refine(_table(parts["refine"], "particles.refine"), spacing, dim)
    if generated:
        _check_count(region, problem, n, spacing)
    for k in ("jitter", "seed"):
        if k in parts and layout not in ("jittered", "front") and not (k == "seed" and layout == "auto" and generated):
            raise ValueError(
                f"particles.{k}: only used with layout = 'jittered'{' or front' if k == 'seed' else ''} (layout is {layout!r})"
            )
    jitter = float(_number(parts, "jitter", "particles.jitter", 0.1))
    if not 0 <= jitter <= 1:
        raise ValueError(f"particles.jitter: must be in [0, 1] (a fraction of the spacing), got {jitter}")
    seed = _number(parts, "seed", "particles.seed", 0, integer=True)
    if seed < 0:
        raise ValueError(f"particles.seed: must be >= 0, got {seed}")

    kern = _table(data.get("kernel", {}), "kernel")
    _unknown(kern, _SCHEMA["kernel"], "kernel.")
    kname = _choice(kern, "name", "kernel.name", KERNELS, "wendland_c4")
    h = float(_number(kern, "h", "kernel.h", 1.3))
    if h <= 0:
        raise ValueError(f"kernel.h: must be > 0 (in units of the particle spacing), got {h}")
    options = _table(kern.get("options", {}), "kernel.options")
    for k, v in options.items():
        if not isinstance(v, bool | int | float | str):
            raise TypeError(f"kernel.options.{k}: expected a number, a boolean or a string, got {v!r}")

    op = _table(data.get("operator", {}), "operator")
    _unknown(op, _SCHEMA["operator"], "operator.")
    lap = op.get("laplacian", "corrected")
    try:
        form, named = parse_form_label(lap) if isinstance(lap, str) else (None, None)
    except ValueError:
        form, named = None, None
    if form is None:
        raise ValueError(
            f"operator.laplacian: must be one of {', '.join(LAPLACIAN_FORMS)} or corrected<degree>, got {lap!r}"
        )
    degree = named or DEFAULT_DEGREE
    if "degree" in op:
        if form != "corrected":
            raise ValueError(f"operator.degree: only used with laplacian = 'corrected' (laplacian is {lap!r})")
        if named is not None and op["degree"] != named:
            raise ValueError(f"operator.degree: {op['degree']!r} contradicts laplacian = {lap!r}")
        degree = _number(op, "degree", "operator.degree", integer=True)
    if form == "corrected":
        try:
            check_degree(degree)
        except ValueError as exc:
            raise ValueError(f"operator.degree: {exc}") from None
    boundary = _choice(op, "boundary", "operator.boundary", TREATMENTS, "rows")

    sol = _table(data.get("solver", {}), "solver")
    _unknown(sol, _SCHEMA["solver"], "solver.")
    solver = _choice(sol, "method", "solver.method", METHODS, "auto")
    preconditioner = _choice(sol, "preconditioner", "solver.preconditioner", PRECONDITIONERS, "amg")
    rtol = _number(sol, "rtol", "solver.rtol", 1e-10)
    if not 0 < rtol < 1:
        raise ValueError(f"solver.rtol: must be in (0, 1), got {rtol!r}")
    try:
        from .kernels import kernel as make_kernel

        make_kernel(kname, dim, **options)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"kernel: {exc}") from None
    return Method(
        n=n,
        layout=layout,
        jitter=jitter,
        seed=seed,
        kernel=kname,
        kernel_options=dict(options),
        h=h,
        form=form,
        degree=degree,
        boundary=boundary,
        solver=solver,
        preconditioner=preconditioner,
        rtol=float(rtol),
        spacing=spacing,
    )


def _parse_refine(r: dict, spacing: float | None, dim: int) -> geometry.Refinement:
    """particles.refine: the spacing shrinking toward a point (:class:`sphkit.geometry.Refinement`)."""
    _unknown(r, {"point", "factor", "radius", "power"}, "particles.refine.")
    if spacing is None:
        raise ValueError("particles.refine: needs particles.spacing (the spacing away from the refined point)")
    point = _numbers(r.get("point"), "particles.refine.point") if "point" in r else None
    if not isinstance(point, list) or len(point) != dim:
        raise ValueError(f"particles.refine.point: expected {dim} coordinates, got {r.get('point')!r}")
    values = {
        k: float(_number(r, k, f"particles.refine.{k}", None if k != "power" else 1.0))
        for k in ("factor", "radius", "power")
    }
    try:
        return geometry.Refinement(spacing, tuple(point), **values)
    except ValueError as exc:
        raise ValueError(f"particles.refine: {exc}") from None


def _check_count(region, problem: Problem, n: int, spacing) -> None:
    """Refuse a generated set larger than MAX_PARTICLES (estimated from the measure)."""
    lo, hi = np.array(problem.bounds).T
    if region is None:
        region = geometry.Box(lo, hi)
    if spacing is None:
        finest = float(np.max(hi - lo)) / (n - 1)
    else:
        finest = spacing.spacing * spacing.factor if isinstance(spacing, geometry.Refinement) else spacing
    estimate = region.measure / finest**problem.dim
    if estimate > MAX_PARTICLES:
        key = "particles.n" if spacing is None else "particles.spacing"
        raise ValueError(
            f"{key}: about {estimate:.3g} particles at the finest spacing {finest:.3g} (limit {MAX_PARTICLES:.0e})"
        )


def scene_from_dict(data: dict, *, folder: Path | None = None) -> Scene:
    """Validate a scene dict (the TOML layout) and build its :class:`Scene`; a mesh file's
    relative path starts from `folder` (the scene file's, under :func:`load_scene`)."""
    data = _table(data, "scene")
    _unknown(data, _SCHEMA, "")
    for k in ("title", "description"):
        if k in data and not isinstance(data[k], str):
            raise TypeError(f"{k}: expected a string, got {type(data[k]).__name__}")
    if "problem" not in data:
        raise ValueError("problem: missing required table")
    time = _parse_time(_table(data["time"], "time")) if "time" in data else None
    problem, given = _parse_problem(_table(data["problem"], "problem"), folder, time is not None)
    method = _parse_method(data, problem, given is not None)
    if time is not None and method.boundary != "rows":
        raise ValueError("operator.boundary: a time-dependent scene needs 'rows' (ghost values cannot follow g(t))")
    tolerance = _tolerance(data, time is not None, given is not None)
    title = data.get("title", problem.name)
    return Scene(problem, method, title, data.get("description", ""), data, given, time, tolerance)


def _tolerance(data: dict, timed: bool, given: bool) -> float | None:
    """``solver.tolerance``: a max error in (0, 1), for a steady scene on generated particles."""
    sol = data.get("solver", {})
    if "tolerance" not in sol:
        return None
    tol = float(_number(sol, "tolerance", "solver.tolerance"))
    if not 0 < tol < 1:
        raise ValueError(f"solver.tolerance: must be in (0, 1) (a max error), got {tol!r}")
    if timed or given:
        why = "a time-dependent scene" if timed else "particles read from a mesh file"
        raise ValueError(f"solver.tolerance: chooses n, h and degree, which {why} does not allow")
    return tol


def _finite_or_none(v):
    v = float(v)
    return v if math.isfinite(v) else None


def _json_ready(value):
    """`value` with numpy scalars as Python numbers and non-finite floats as None."""
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return _finite_or_none(value)
    return value


def _particles_text(built, n: int) -> str:
    """How the particles were placed, for the report's header line."""
    details = next(r.details for r in built if r.stage == "particles")
    if "generator" in details:
        s = details["spacing"]
        spacing = f"{s['smallest']:.3g} to {s['largest']:.3g}" if isinstance(s, dict) else f"{s:g}"
        return f"{details['count']} particles ({details['generator']}, spacing {spacing})"
    if details["layout"] == "given":
        return f"{details['count']} particles (given)"
    return f"n = {n} per axis"


def run_scene(scene: Scene) -> dict:
    """Solve `scene`; return the report: n, dim, kernel, errors (with an exact solution; at
    t_end for a time-dependent scene), times, warnings and built, the records of what was
    built, and for a boundary value problem backward_error, condition (None after an
    iterative solve), the solve method and its iterations, for a time-dependent one the
    integrator, dt, steps, the output times and the spectrum's summary (JSON-ready:
    non-finite numbers become None)."""
    if not isinstance(scene, Scene):
        raise TypeError(f"run_scene takes a Scene, got {type(scene).__name__}")
    return scene_report(scene, solve_scene(scene))


def solve_scene(scene: Scene):
    """The :class:`~sphkit.bvp.BvpResult` of `scene`, or its
    :class:`~sphkit.evolve.EvolveResult` when it has a ``[time]`` table."""
    if scene.time is None:
        if scene.tolerance is not None:
            return solve_bvp(scene.problem, scene.method, tolerance=scene.tolerance)
        return solve_bvp(scene.problem, scene.method, particles=scene.particles)
    t = scene.time
    return evolve(
        scene.problem,
        scene.method,
        t.t_end,
        dt=t.dt,
        cfl=t.cfl,
        integrator=t.integrator,
        outputs=t.outputs,
        check=t.check,
        particles=scene.particles,
    )


def scene_report(scene: Scene, res) -> dict:
    """The report of :func:`run_scene` from a solve of `scene` already made (`res`, from
    :func:`solve_scene`)."""
    # what was solved, from the plan's record: with solver.tolerance it is not the scene's method
    plan = res.built[0].details
    n = next((a["n"] for a in getattr(res, "attempts", ()) if a.get("answer")), scene.method.n)
    out = {
        "title": scene.title,
        "n": n,
        "spacing": float(plan["h"] / plan["h_over_dx"]),
        "particles": _particles_text(res.built, n),
        "dim": scene.problem.dim,
        "n_unknowns": len(res.points),
        "kernel": plan["kernel"],
        "h": plan["h_over_dx"],
        "laplacian": plan["form"] if plan["form"] != "corrected" else f"corrected (degree {plan['degree']})",
        "boundary": plan["boundary"],
    }
    if res.errors:
        out["errors"] = {k: _finite_or_none(v) for k, v in res.errors.items()}
    out["times"] = {k: float(v) for k, v in res.times.items()}
    if isinstance(res, EvolveResult):
        out.update(integrator=res.integrator, t_end=float(res.t[-1]), dt=res.dt, steps=res.steps, t=res.t.tolist())
        spec = res.spectrum
        if spec is not None:
            out["spectrum"] = _json_ready(
                {
                    "method": spec.method,
                    "rightmost": [spec.rightmost.real, spec.rightmost.imag],
                    "radius": spec.radius,
                    "growing": len(spec.growing),
                }
            )
    else:
        out["backward_error"] = _finite_or_none(res.backward_error)
        out["condition"] = _finite_or_none(res.condition)
        out["method"] = res.method
        out["iterations"] = int(res.iterations)
        if res.attempts:
            out["attempts"] = _json_ready(res.attempts)
    out["warnings"] = list(res.warnings)
    out["built"] = [_json_ready(r.as_dict()) for r in res.built]
    if not np.all(np.isfinite(res.u)):  # pragma: no cover - solve_bvp raises first
        raise ValueError("solution is not finite")
    return out
