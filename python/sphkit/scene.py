"""Scenes: one boundary value problem (or, with a ``[time]`` table, a time-dependent one) and
how to solve it, from a TOML file or a dict.

:func:`load_scene` reads TOML (a path or the text itself), :func:`scene_from_dict` validates a
dict with the same layout and :func:`run_scene` solves it and returns the JSON-ready report.
The schema (every key, its default, and what it maps to) is in ``docs/scenes.md``; the method's
part of it is written from the :class:`~sphkit.pipeline.Method` fields' declarations
(:func:`sphkit.pipeline.schema_rows`).
Validation is strict: unknown keys, missing keys, wrong types, bad expressions and settings
that contradict each other raise ``ValueError``/``TypeError`` naming the dotted key.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import geometry
from .boundary import SIDES, Condition
from .bvp import solve_bvp
from .distributed import DistributedBvpResult, DistributedEvolveResult
from .distributed import takes as distributed_takes
from .distributed.comm import resolve as resolve_communicator
from .evolution import EvolveResult, evolve
from .expressions import compile_expression
from .geometry.generate import check_not_empty
from .integrators import INTEGRATORS
from .kernels import kernel as make_kernel
from .operators import LAPLACIAN_FORMS, parse_form_label
from .particles import ParticleSet
from .pipeline import Method, Problem, scene_keys, schema_rows
from .pipeline.method import FieldError, FieldTypeError
from .pipeline.plan import DEFAULT_N

#: the most particles a scene may ask for
MAX_PARTICLES = 5_000_000
#: the largest integer a scene may hold (a seed is an unsigned 64-bit number)
MAX_INTEGER = 2**64 - 1
#: the deepest a shape may sit in unions, intersections and differences within each other
#: (Python's recursion limit is 1000; a flat list of operands takes any number)
MAX_NESTING = 100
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

#: the scene keys of the method's fields, and the tables they sit in
SCENE_KEYS: dict[str, str] = scene_keys()
METHOD_TABLES: tuple[str, ...] = tuple(dict.fromkeys(key.partition(".")[0] for key in SCENE_KEYS.values()))
#: keys a scene may hold beyond the method's fields: a spacing shrinking toward a point, and a
#: tolerance that lets sphkit choose the particles and degree
EXTRA_KEYS = {"particles": {"refine"}, "solver": {"tolerance"}}
#: the keys of a boundary condition's table, one of which it holds
CONDITION_KINDS = ("dirichlet", "neumann")
#: old scene keys and the ones that replaced them
RENAMED_KEYS = {"kernel.h": "kernel.hdx", "solver.method": "solver.name"}
RENAMED_WHY = {
    "kernel.h": "h in particle spacings; h is a length wherever sphkit takes one",
    "solver.method": "the linear solver's name: 'method' names the whole Method",
}

_SCHEMA = {
    "title": None,
    "description": None,
    "problem": {"dim", "domain", "a", "b", "c", "rhs", "exact", "name", "boundary", "initial"},
    **{
        t: {key.partition(".")[2] for key in SCENE_KEYS.values() if key.startswith(t + ".")} | EXTRA_KEYS.get(t, set())
        for t in METHOD_TABLES
    },
    "time": {"t_end", "dt", "cfl", "integrator", "outputs", "check"},
}


#: the schema's rows besides the method's fields (key, default, meaning), in table order
_PROBLEM_ROWS = (
    ("title`, `description", 'problem name, ""', "free text"),
    ("problem.dim", "required", "1, 2 or 3"),
    ("problem.domain", "required", "one `[lo, hi]` per axis, `hi > lo`; or a table with a `shape` (Domains, below)"),
    ("problem.a", "1.0", "coefficient of u'' (1D) or lap u; non-zero"),
    ("problem.b", "0.0", "coefficient of u' in 1D; in 2D/3D a list, one per axis (`b = [1.0, 0.0]`)"),
    ("problem.c", "0.0", "coefficient of u"),
    ("problem.rhs", "required", "expression or number"),
    ("problem.exact", "-", "expression; turns on `errors` (at `t_end` in a time-dependent scene)"),
    ("problem.initial", "required with `[time]`", "expression of x, y, z: u at t = 0 (a time-dependent scene only)"),
    ("problem.name", '"scene"', "free text"),
    (
        "problem.boundary.PART",
        "required for every part",
        "`{ dirichlet = EXPR }` (u = g) or `{ neumann = EXPR }` "
        "(du/dn = g, outward normal); a box's parts are `left`/`right`, `bottom`/`top`, `back`/`front`",
    ),
)
_EXTRA_ROWS = (
    (
        "particles.refine",
        "-",
        "generated layouts: `{ point, factor, radius, power = 1.0 }`: the spacing shrinks to "
        "`factor * spacing` at `point`, back to `spacing` at `radius`",
    ),
    (
        "solver.tolerance",
        "-",
        "a max error to reach: sphkit chooses n, hdx and degree (`solve_bvp(..., tolerance=)`); "
        "not with `[time]` or a mesh file",
    ),
)
_TIME_ROWS = (
    (
        "time.t_end",
        "required with `[time]`",
        "makes the scene time-dependent: u_t = a lap u + b . grad u + c u + rhs to `t_end` (`sphkit.evolve`)",
    ),
    (
        "time.dt` / `time.cfl",
        "-",
        "the step, or a fraction of the explicit limit (at most one); default 0.9 of the "
        "limit (explicit), `t_end / 100` (implicit)",
    ),
    ("time.integrator", '"bdf2"', "`forward_euler`, `ssp_rk3`, `rk4`, `backward_euler`, `crank_nicolson`, `bdf2`"),
    ("time.outputs", "[t_end]", "times in (0, t_end] to keep the solution at"),
    (
        "time.check",
        '"auto"',
        "compute the spectrum first: refuse an explicit step above the limit, warn of growing modes; "
        '"auto" skips it for an implicit run of a damped operator over 400 rows, where it decides nothing',
    ),
)


def schema_table() -> str:
    """The scene schema as a Markdown table: every key, its default and its meaning; the
    method's rows come from the :class:`~sphkit.pipeline.Method` fields' declarations."""
    rows = ["| key | default | field | meaning |", "| --- | --- | --- | --- |"]
    rows += [f"| `{k}` | {d} | | {m} |" for k, d, m in _PROBLEM_ROWS]
    rows += schema_rows()
    rows += [f"| `{k}` | {d} | | {m} |" for k, d, m in (*_EXTRA_ROWS, *_TIME_ROWS)]
    return "\n".join(rows)


@dataclass(frozen=True)
class TimeSettings:
    """A scene's ``[time]`` table: the arguments of :func:`sphkit.evolve`."""

    t_end: float
    dt: float | None = None
    cfl: float | None = None
    integrator: str = "bdf2"
    outputs: tuple[float, ...] | None = None
    check: bool | str = "auto"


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


def load_scene(source, *, allow_outside_paths: bool = False) -> Scene:
    """A scene from a file (a ``Path``, or a ``str`` naming an existing file, or one without
    newlines and ``=`` signs: a path either way) or from TOML text; the file is UTF-8 (a byte-order
    mark is allowed). A mesh file's path is relative to the scene file's folder (the current
    folder for TOML text) and must stay in it unless `allow_outside_paths`."""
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
    return scene_from_dict(data, folder=folder, allow_outside_paths=allow_outside_paths)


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


class UnknownKeyError(ValueError):
    """A scene key that does not exist where it stands (misspelt or misplaced): ``key`` is its
    dotted name and ``suggestion`` the nearest valid key there, or None when none is close."""

    def __init__(self, message: str, key: str, suggestion: str | None = None):
        super().__init__(message)
        self.key = key
        self.suggestion = suggestion

    def __reduce__(self):
        return (type(self), (str(self), self.key, self.suggestion))


def nearest_key(key: str, allowed) -> str | None:
    """The valid key closest in spelling to `key` (difflib's ratio of at least 0.6), or None."""
    close = difflib.get_close_matches(key, sorted(allowed), n=1, cutoff=0.6)
    return close[0] if close else None


def unknown_key(full: str, name: str, allowed, what: str) -> UnknownKeyError:
    """The error for `name` (dotted `full`) where only `allowed` may stand: `what` says what it
    is not and lists them; the nearest valid key is suggested when one is close."""
    suggestion = nearest_key(name, allowed)
    hint = f"did you mean {suggestion!r}? " if suggestion else ""
    return UnknownKeyError(f"{full}: {what}; {hint}allowed here: {', '.join(sorted(allowed))}", full, suggestion)


def _unknown(d: dict, allowed, prefix: str):
    for k in d:
        if k not in allowed:
            raise unknown_key(f"{prefix}{k}", k, allowed, "unknown key")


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


def _numbers(value, key: str):
    """A (nested) list of finite numbers (or one number)."""
    if isinstance(value, list):
        return [_numbers(v, f"{key}[{k}]") for k, v in enumerate(value)]
    return float(_number({"v": value}, "v", key))


def _parse_domain(d: dict, dim: int, key: str, depth: int = 0) -> geometry.Domain:
    """A geometry domain from its table (see :data:`SHAPES`); errors name the key."""
    if depth > MAX_NESTING:
        raise ValueError(f"{key}: shapes nested more than {MAX_NESTING} deep; list the operands in one table instead")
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
                _parse_domain(_table(o, f"{key}.operands[{k}]"), dim, f"{key}.operands[{k}]", depth + 1)
                for k, o in enumerate(ops)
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
        if str(exc).startswith(key) or isinstance(exc, UnknownKeyError):
            raise
        raise type(exc)(f"{key}: {exc}") from None
    if out.dim != dim:
        raise ValueError(f"{key}: the {shape} is {out.dim}D but problem.dim is {dim}")
    return out


def _read_mesh(
    d: dict, dim: int, folder: Path | None, allow_outside_paths: bool = False
) -> tuple[geometry.PointCloud, ParticleSet]:
    """problem.domain = { shape = "mesh", path = "..." }: the particles of a mesh file (relative
    paths from the scene file's folder, or the current folder for a scene without a file),
    which must lie in that folder unless `allow_outside_paths`."""
    _unknown(d, {"shape", "path"}, "problem.domain.")
    path = d.get("path")
    if not isinstance(path, str) or not path.strip():
        raise ValueError(f"problem.domain.path: expected the mesh file's path, got {path!r}")
    base = Path.cwd() if folder is None else Path(folder)
    try:
        full = Path(path) if Path(path).is_absolute() else base / path
        outside = not full.resolve().is_relative_to(base.resolve())
    except (OSError, ValueError) as exc:  # a NUL byte, a symlink loop
        raise ValueError(f"problem.domain.path: {path!r} is not a usable path ({exc})") from None
    if outside and not allow_outside_paths:
        # a scene file from elsewhere must not read files beyond its own folder unasked
        where = "the scene file's folder" if folder is not None else "the current folder"
        raise ValueError(
            f"problem.domain.path: {path!r} is outside {where} ({base}); to read it, pass --allow-outside-paths "
            "to sphkit run (allow_outside_paths=True to load_scene or scene_from_dict)"
        )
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
    check = t.get("check", "auto")
    if not (isinstance(check, bool) or check == "auto"):
        raise TypeError(f'time.check: expected true, false or "auto", got {check!r}')
    return TimeSettings(integrator=integrator, outputs=outputs, check=check, **values)


def _parse_problem(
    p: dict, folder: Path | None = None, timed: bool = False, allow_outside_paths: bool = False
) -> tuple[Problem, ParticleSet | None]:
    """The problem table; with `timed` (a ``[time]`` table) ``initial`` is required and ``t``
    may appear in ``rhs``, boundary values and ``exact``; a mesh file is read from `folder`
    (see :func:`_read_mesh`)."""
    _unknown(p, _SCHEMA["problem"], "problem.")
    dim = _number(p, "dim", "problem.dim", integer=True)
    if dim not in (1, 2, 3):
        raise ValueError(f"problem.dim: must be 1, 2 or 3, got {dim}")
    if "domain" not in p:
        raise ValueError("problem.domain: missing required key")
    dom = p["domain"]
    given = None
    domain: geometry.Domain | list
    if isinstance(dom, dict) and dom.get("shape") == "mesh":
        domain, given = _read_mesh(dom, dim, folder, allow_outside_paths)
    else:
        domain = _parse_domain(dom, dim, "problem.domain") if isinstance(dom, dict) else _parse_box(dom, dim)
    a = float(_number(p, "a", "problem.a", 1.0))
    if a == 0:
        raise ValueError("problem.a: must be non-zero (the equation must be second order)")
    c = float(_number(p, "c", "problem.c", 0.0))
    b_raw = p.get("b", 0.0)
    b: float | tuple[float, ...]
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
    sides = list(domain.parts) if isinstance(domain, geometry.Domain) else [s for axis in SIDES[:dim] for s in axis]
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
            suggestion = nearest_key(side, sides)
            hint = f"did you mean {suggestion!r}? " if suggestion else ""
            where = f"sides in {dim}D" if box else "the domain's parts"
            raise UnknownKeyError(f"{key}: {what} {side!r} {why}; {hint}{where}: {', '.join(sides)}", key, suggestion)
        cond = _table(cond, key)
        if len(cond) == 1 and next(iter(cond)) not in CONDITION_KINDS:
            kind = next(iter(cond))
            raise unknown_key(f"{key}.{kind}", kind, CONDITION_KINDS, "unknown condition")
        if len(cond) != 1:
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
    """The method's tables (particles, kernel, operator, solver), read by the scene keys of the
    :class:`Method` fields (:func:`sphkit.pipeline.scene_keys`) and checked by the field
    checks; what a scene adds is checked here: the particle count, the keys that only a layout
    or a domain uses, ``operator.laplacian`` naming a degree, ``particles.refine``."""
    dim = problem.dim
    tables = {t: _table(data.get(t, {}), t) for t in METHOD_TABLES}
    for t, keys in _SCHEMA.items():
        if t in tables:
            for old, new in RENAMED_KEYS.items():
                table, _, name = old.partition(".")
                if table == t and name in tables[t]:
                    raise ValueError(f"{old}: is now {new} ({RENAMED_WHY[old]})")
            _unknown(tables[t], keys, f"{t}.")
    parts = tables["particles"]
    if given:
        for k in parts:
            raise ValueError(f"particles.{k}: the particles come from the mesh file (problem.domain.path)")
    values = {}
    for name, key in SCENE_KEYS.items():
        table, _, entry = key.partition(".")
        if entry in tables[table]:
            values[name] = tables[table][entry]
    layout = values.get("layout", "auto")
    region = problem.geometry
    generated = region is not None or layout == "front"
    if "spacing" in parts and not generated:
        raise ValueError("particles.spacing: only for a geometry domain or layout = 'front'; on a box lattice give n")
    if not given and "n" not in parts and not ("spacing" in parts and generated):
        raise ValueError("particles.n: missing required key" + (" (or give particles.spacing)" if generated else ""))
    for k in ("jitter", "seed"):
        if k in parts and layout not in ("jittered", "front") and not (k == "seed" and layout == "auto" and generated):
            raise ValueError(
                f"particles.{k}: only used with layout = 'jittered'{' or front' if k == 'seed' else ''} (layout is {layout!r})"
            )
    if "form" in values:
        lap = values["form"]
        try:
            form, named = parse_form_label(lap) if isinstance(lap, str) else (None, None)
        except ValueError:
            form, named = None, None
        if form is None:
            raise ValueError(
                f"operator.laplacian: must be one of {', '.join(LAPLACIAN_FORMS)} or corrected<degree>, got {lap!r}"
            )
        values["form"] = form
        if named is not None:
            if "degree" in values and values["degree"] != named:
                raise ValueError(f"operator.degree: {values['degree']!r} contradicts laplacian = {lap!r}")
            values["degree"] = named
        if "degree" in tables["operator"] and form != "corrected":
            raise ValueError(f"operator.degree: only used with laplacian = 'corrected' (laplacian is {lap!r})")
    try:
        method = Method(**values)
    except (FieldError, FieldTypeError) as exc:
        kind = ValueError if isinstance(exc, FieldError) else TypeError
        if exc.field == "degree" and "degree" not in tables["operator"]:  # the degree came from corrected<degree>
            lap = tables["operator"]["laplacian"]
            raise kind(
                f"operator.laplacian: {lap!r} names degree {values['degree']}; the degree {exc.reason}"
            ) from None
        raise kind(f"{SCENE_KEYS[exc.field]}: {exc.reason}") from None
    if "refine" in parts:
        spacing = _parse_refine(_table(parts["refine"], "particles.refine"), _length(method.spacing), dim)
        method = replace(method, spacing=spacing)
    n = method.n if method.n is not None else DEFAULT_N
    if not given and not generated and n**dim > MAX_PARTICLES:
        raise ValueError(f"particles.n: {n} per axis in {dim}D is {n**dim} particles (limit {MAX_PARTICLES:.0e})")
    if generated and not given:
        _check_count(region, problem, n, method.spacing)
    try:
        make_kernel(method.kernel, dim, **method.kernel_options)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"kernel.options: {exc}") from None
    return method


def _length(spacing) -> float | None:
    """A scene's spacing: a length (or None); a scene writes no functions."""
    return None if spacing is None or callable(spacing) else float(spacing)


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
    measure = region.measure
    if measure == 0:
        try:
            check_not_empty(region)
        except ValueError as exc:
            raise ValueError(f"problem.{exc}") from None
    # in float64: a spacing of 1e-200 makes finest^d underflow to 0 (and 1e200 overflow) without raising
    with np.errstate(over="ignore", under="ignore", divide="ignore"):
        estimate = float(np.float64(measure) / np.float64(finest) ** problem.dim)
    if estimate > MAX_PARTICLES:
        key = "particles.n" if spacing is None else "particles.spacing"
        about = f"about {estimate:.3g}" if math.isfinite(estimate) else "more than a float counts of"
        raise ValueError(f"{key}: {about} particles at the finest spacing {finest:.3g} (limit {MAX_PARTICLES:.0e})")


def scene_from_dict(data: dict, *, folder: Path | None = None, allow_outside_paths: bool = False) -> Scene:
    """Validate a scene dict (the TOML layout) and build its :class:`Scene`; a mesh file's
    relative path starts from `folder` (the scene file's, under :func:`load_scene`; the current
    folder when None), and the file must lie in that folder unless `allow_outside_paths`."""
    try:
        return _scene_from_dict(data, folder, allow_outside_paths)
    except RecursionError:
        raise ValueError("scene: nested too deeply to be a scene (lists or tables within each other)") from None


def _scene_from_dict(data, folder: Path | None, allow_outside_paths: bool) -> Scene:
    data = _table(data, "scene")
    _unknown(data, _SCHEMA, "")
    for k in ("title", "description"):
        if k in data and not isinstance(data[k], str):
            raise TypeError(f"{k}: expected a string, got {type(data[k]).__name__}")
    if "problem" not in data:
        raise ValueError("problem: missing required table")
    time = _parse_time(_table(data["time"], "time")) if "time" in data else None
    problem, given = _parse_problem(_table(data["problem"], "problem"), folder, time is not None, allow_outside_paths)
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


def run_scene(scene: Scene, *, progress=None) -> dict:
    """Solve `scene`; return the report: n (None where the particles came from a spacing or a
    mesh file), n_particles, dim, kernel, errors (with an exact solution; at
    t_end for a time-dependent scene), times, warnings and built, the records of what was
    built, and for a boundary value problem backward_error, condition (None after an
    iterative solve), the linear solver and its iterations, for a time-dependent one the
    integrator, dt, steps, the output times and the spectrum's summary (JSON-ready:
    non-finite numbers become None). ``progress``: as :func:`sphkit.evolve` takes it, for a
    time-dependent scene."""
    if not isinstance(scene, Scene):
        raise TypeError(f"run_scene takes a Scene, got {type(scene).__name__}")
    return scene_report(scene, solve_scene(scene, progress=progress))


def solve_scene(scene: Scene, *, progress=None):
    """The :class:`~sphkit.bvp.BvpResult` of `scene`, or its
    :class:`~sphkit.evolution.EvolveResult` when it has a ``[time]`` table (``progress`` as
    :func:`sphkit.evolve` takes it).

    Started under an MPI launcher, a scene is solved over the ranks (:mod:`sphkit.distributed`)
    and gathered on rank 0; the scenes the distributed path does not take
    (``solver.tolerance``, ghosts, a serial-only solver) run serially on rank 0. The other
    ranks get None."""
    comm, _ = resolve_communicator(None)
    distributed = scene.tolerance is None and distributed_takes(scene.method)
    if comm is not None and distributed:
        if scene.time is None:
            res = solve_bvp(scene.problem, scene.method, particles=scene.particles, comm=comm)
        else:
            res = _evolve_scene(scene, progress, comm)
        return res.gather() if isinstance(res, DistributedBvpResult | DistributedEvolveResult) else res
    if comm is not None and comm.Get_rank() != 0:
        return None
    if scene.time is None:
        if scene.tolerance is not None:
            return solve_bvp(scene.problem, scene.method, tolerance=scene.tolerance, comm=False)
        return solve_bvp(scene.problem, scene.method, particles=scene.particles, comm=False)
    return _evolve_scene(scene, progress, False)


def _evolve_scene(scene: Scene, progress, comm):
    t = scene.time
    assert t is not None  # a time-dependent scene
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
        progress=progress,
        comm=comm,
    )


def scene_report(scene: Scene, res) -> dict:
    """The report of :func:`run_scene` from a solve of `scene` already made (`res`, from
    :func:`solve_scene`): ``n`` is the particles per axis where n placed them (None where a
    spacing or a mesh file did), ``n_particles`` the particles placed."""
    # what was solved, from the plan's record: with solver.tolerance it is not the scene's method
    plan = res.built[0].details
    placed = next(r.details for r in res.built if r.stage == "particles")
    n = next((a["n"] for a in getattr(res, "attempts", ()) if a.get("answer")), scene.method.n) or DEFAULT_N
    # n places the particles of a lattice, and sets the spacing of a generated set given none;
    # a spacing or a mesh file places them without it
    unused = scene.particles is not None or ("generator" in placed and scene.method.spacing is not None)
    out = {
        "title": scene.title,
        "n": None if unused and not getattr(res, "attempts", ()) else n,
        "spacing": float(plan["h"] / plan["hdx"]),
        "particles": _particles_text(res.built, n),
        "dim": scene.problem.dim,
        "n_particles": int(placed["count"]),
        "n_unknowns": len(res.points),
        "kernel": plan["kernel"],
        "hdx": plan["hdx"],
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
                    "algorithm": spec.algorithm,
                    "rightmost": [spec.rightmost.real, spec.rightmost.imag],
                    "radius": spec.radius,
                    "growing": len(spec.growing),
                }
            )
    else:
        out["backward_error"] = _finite_or_none(res.backward_error)
        out["condition"] = _finite_or_none(res.condition)
        out["solver"] = res.solver
        out["iterations"] = int(res.iterations)
        if res.attempts:
            out["attempts"] = _json_ready(res.attempts)
    out["warnings"] = list(res.warnings)
    out["built"] = [_json_ready(r.as_dict()) for r in res.built]
    if not np.all(np.isfinite(res.u)):  # pragma: no cover - solve_bvp raises first
        raise ValueError("solution is not finite")
    return out
