"""How a problem is discretised and solved: :class:`Method`, declared once.

Every field carries its scene key, a one-line description and its check (``metadata`` of the
dataclass field): :class:`Method` validates with them, :mod:`sphkit.scene` reads a scene's
settings by them, and :func:`schema_rows` writes the scene schema's table from them, so the
three cannot drift apart.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

from .. import geometry
from ..boundary import TREATMENTS
from ..damping import DAMPING
from ..kernels import KERNELS
from ..linalg import PRECONDITIONERS, SOLVERS
from ..operators import LAPLACIAN_FORMS, check_degree, reach_dx_for_degree
from ..particles import LAYOUTS as BOX_LAYOUTS

#: every layout a Method accepts: "auto", the box layouts, the generated ones
LAYOUTS: tuple[str, ...] = tuple(dict.fromkeys(("auto", *BOX_LAYOUTS, *geometry.LAYOUTS)))
#: hdx where the method gives none, at degree 3 and below: the nearest ring of a lattice
NARROW_HDX = 1.3
#: old field names and the ones that replaced them
RENAMED = {"h": "hdx"}


class FieldError(ValueError):
    """A :class:`Method` field with a bad value: ``field`` names it and ``reason`` says what is
    wrong (the message is ``"<field> <reason>"``)."""

    def __init__(self, name: str, reason: str):
        super().__init__(f"{name} {reason}")
        self.field, self.reason = name, reason


class FieldTypeError(TypeError):
    """A :class:`Method` field of the wrong type (``field``, ``reason`` as for :class:`FieldError`)."""

    def __init__(self, name: str, reason: str):
        super().__init__(f"{name} {reason}")
        self.field, self.reason = name, reason


Check = Callable[[str, Any], Any]


def _choice(choices: tuple[str, ...]) -> Check:
    def check(name, value):
        if not isinstance(value, str) or value not in choices:
            raise FieldError(name, f"must be one of {choices}, got {value!r}")
        return value

    return check


def _number(name, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise FieldTypeError(name, f"must be a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise FieldError(name, f"must be finite, got {value!r}")
    return v


def _integer(name, value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise FieldTypeError(name, f"must be an integer, got {type(value).__name__} {value!r}")
    return int(value)


def _check_n(name, value):
    if value is None:
        return None
    n = _integer(name, value)
    if n < 3:
        raise FieldError(name, f"must be an integer >= 3 (particles per axis), got {n}")
    return n


def _check_jitter(name, value):
    v = _number(name, value)
    if not 0 <= v <= 1:
        raise FieldError(name, f"must be in [0, 1] (a fraction of the spacing), got {value!r}")
    return v


def _check_seed(name, value):
    v = _integer(name, value)
    if v < 0:
        raise FieldError(name, f"must be >= 0, got {v}")
    if v >= 2**64:
        raise FieldError(name, f"{str(v)[:20]}... is too large (at most {2**64 - 1})")
    return v


def _check_options(name, value):
    if not isinstance(value, dict):
        raise FieldTypeError(name, f"must be a dict of kernel options, got {type(value).__name__}")
    for k, v in value.items():
        if not isinstance(k, str) or not isinstance(v, bool | int | float | str):
            raise FieldTypeError(name, f"entry {k!r} must be a number, a boolean or a string, got {v!r}")
    return value


def _check_hdx(name, value):
    if value is None:
        return None
    v = _number(name, value)
    if not v > 0:
        raise FieldError(name, f"must be > 0 (h in particle spacings), got {value!r}")
    return v


def _check_degree(name, value):
    try:
        return check_degree(value, name=name)
    except TypeError as exc:
        raise FieldTypeError(name, str(exc).removeprefix(name).strip()) from None
    except ValueError as exc:
        raise FieldError(name, str(exc).removeprefix(name).strip()) from None


def _check_rtol(name, value):
    v = _number(name, value)
    if not 0 < v < 1:
        raise FieldError(name, f"must be a number in (0, 1), got {value!r}")
    return v


def _check_spacing(name, value):
    if value is None or callable(value):
        return value
    v = _number(name, value)
    if not v > 0:
        raise FieldError(name, f"must be > 0 (a length), or a function of the points, got {value!r}")
    return v


def _spec(scene: str, doc: str, check: Check, default=None, factory=None):
    meta = {"scene": scene, "doc": doc, "check": check}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class Method:
    """How to discretise and solve a :class:`~sphkit.pipeline.Problem`: the particles, the
    kernel and its smoothing length, the operator and the linear solver. Every field has a
    default; :func:`schema_rows` lists them with their scene keys.

    ``hdx`` is h in units of the particle spacing dx (the lattice spacing: L/(n-1) with boundary
    nodes, L/n with cell nodes; ``spacing``, or the longest side of the domain's bounding box
    over n - 1, on a geometry domain; where the spacing varies, each particle's own, so that h
    varies with it). Without it, degree 3 and below take 1.3 dx (the nearest ring of a lattice)
    and higher degrees the reach the paper sweep gives them (:func:`default_hdx`). ``damping``
    adds residual damping to the corrected Laplacian (:mod:`sphkit.damping`); ``"auto"`` damps
    where it changes the answer or the solve needs it (``docs/damping_study.md``)."""

    n: int | None = _spec(
        "particles.n", "particles per axis (100 on a box when neither n nor spacing is given)", _check_n
    )
    spacing: float | geometry.domain.SpacingField | None = _spec(
        "particles.spacing", "the spacing of generated particles: a length, or a function of the points", _check_spacing
    )
    layout: str = _spec(
        "particles.layout",
        "'auto' (a lattice on a box, the advancing front on a geometry domain), or one of the layouts",
        _choice(LAYOUTS),
        "auto",
    )
    jitter: float = _spec(
        "particles.jitter", "the jittered layout's displacement, a fraction of the spacing", _check_jitter, 0.1
    )
    seed: int = _spec("particles.seed", "the seed of the jittered and generated layouts", _check_seed, 0)
    kernel: str = _spec("kernel.name", "the kernel (sphkit.KERNELS)", _choice(KERNELS), "wendland_c4")
    kernel_options: dict = _spec(
        "kernel.options", "the kernel's options (gaussian: truncation, renormalise)", _check_options, factory=dict
    )
    hdx: float | None = _spec("kernel.hdx", "h in particle spacings (default from the degree: default_hdx)", _check_hdx)
    form: str = _spec(
        "operator.laplacian",
        "the Laplacian's form (a scene may write corrected<degree>)",
        _choice(LAPLACIAN_FORMS),
        "corrected",
    )
    degree: int = _spec(
        "operator.degree", "the corrected form's polynomial degree (2..12: order degree - 1)", _check_degree, 3
    )
    boundary: str = _spec(
        "operator.boundary",
        "'rows' (boundary rows) or 'ghost' (mirror particles on box walls)",
        _choice(TREATMENTS),
        "rows",
    )
    damping: str = _spec(
        "operator.damping",
        "residual damping of the corrected Laplacian: auto, none, residual",
        _choice(DAMPING),
        "auto",
    )
    solver: str = _spec(
        "solver.name", "the linear solver (sphkit.linalg.SOLVERS; 'auto' chooses)", _choice(SOLVERS), "auto"
    )
    preconditioner: str = _spec(
        "solver.preconditioner", "the iterative solvers' preconditioner", _choice(PRECONDITIONERS), "amg"
    )
    rtol: float = _spec("solver.rtol", "the relative residual the iterative solvers reach", _check_rtol, 1e-10)

    def __setattr__(self, name: str, value):
        """Set a field through its check, so that a field assigned after construction is checked
        as the constructor checks it."""
        check = _CHECKS.get(name)
        if check is not None:
            value = check(name, value)
            if name in ("form", "damping"):
                pair = {k: self.__dict__[k] for k in ("form", "damping") if k in self.__dict__} | {name: value}
                if len(pair) == 2:
                    _check_form_and_damping(pair["form"], pair["damping"])
        object.__setattr__(self, name, value)

    def __getattr__(self, name: str):
        if name in RENAMED:
            raise AttributeError(f"Method.{name} is now Method.{RENAMED[name]} ({_RENAME_WHY[name]})")
        raise AttributeError(f"'Method' object has no attribute {name!r}")

    def resolved_hdx(self, support: float) -> float:
        """``hdx``, or :func:`default_hdx` for the degree and a kernel of this `support`."""
        return (
            self.hdx if self.hdx is not None else default_hdx(self.degree if self.form == "corrected" else 3, support)
        )


def _check_form_and_damping(form: str, damping: str) -> None:
    if form != "corrected" and damping == "residual":
        raise FieldError("damping", f"'residual' is for form 'corrected' (its fits match the degree), not {form!r}")


#: each field's check, by field name
_CHECKS: dict[str, Check] = {f.name: f.metadata["check"] for f in fields(Method)}

_RENAME_WHY = {"h": "h in particle spacings; h is a length wherever sphkit takes one"}


def _refuse_old_names(init):
    def __init__(self, *args, **kwargs):
        for old, new in RENAMED.items():
            if old in kwargs:
                raise TypeError(f"Method({old}=...) is now Method({new}=...): {_RENAME_WHY[old]}")
        init(self, *args, **kwargs)

    __init__.__doc__, __init__.__wrapped__ = init.__doc__, init
    return __init__


Method.__init__ = _refuse_old_names(Method.__init__)  # type: ignore[method-assign]


def default_hdx(degree: int, support: float) -> float:
    """h in spacings where the method gives none: :data:`NARROW_HDX` at degree 3 and below, and
    above it the paper sweep's reach for the degree (:func:`sphkit.operators.reach_dx_for_degree`:
    7.5 spacings at degree 5, 10 at 7) over the kernel's `support`."""
    return NARROW_HDX if degree <= 3 else reach_dx_for_degree(degree) / support


def scene_keys() -> dict[str, str]:
    """Each field's scene key (``"kernel.hdx"`` for ``hdx``...)."""
    return {f.name: f.metadata["scene"] for f in fields(Method)}


def schema_rows() -> list[str]:
    """The scene schema's rows for the method (Markdown: key, default, field, meaning)."""
    rows = []
    for f in fields(Method):
        default = f.default_factory() if f.default_factory is not MISSING else f.default
        shown = "-" if default is None else repr(default)
        rows.append(f"| `{f.metadata['scene']}` | {shown} | `Method.{f.name}` | {f.metadata['doc']} |")
    return rows
