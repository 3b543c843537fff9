"""Safe arithmetic expressions of the coordinates, for scene files.

:func:`compile_expression` parses a string such as ``"sin(pi*x) * exp(-y**2)"`` with
``ast.parse(mode="eval")``, checks every node against an allow-list and returns a closure that
evaluates the tree on numpy arrays. The text is never handed to ``eval`` or ``exec``.

Allowed: numbers (evaluated as float64, so ``9**9**9`` is ``inf`` and rejected, not a hang),
the names ``x``, ``y``, ``z`` (only those of the scene's dimension), the time ``t`` where the
key allows it (a time-dependent scene's ``rhs``, boundary values and ``exact``), ``pi`` and ``e``, the
operators ``+ - * / ** %`` and unary ``+``/``-``, and calls with positional arguments to
:data:`FUNCTIONS`. Anything else (attributes, subscripts, keywords, lambdas, comprehensions,
comparisons, strings) is rejected with a ``ValueError`` that names the key the text came from.
"""

from __future__ import annotations

import ast
from collections.abc import Callable

import numpy as np

#: name -> (numpy function, number of arguments)
FUNCTIONS: dict[str, tuple[Callable, int]] = {
    **{
        name: (getattr(np, name), 1)
        for name in (
            "sin",
            "cos",
            "tan",
            "exp",
            "log",
            "log10",
            "sqrt",
            "sinh",
            "cosh",
            "tanh",
            "arcsin",
            "arccos",
            "arctan",
            "abs",
            "sign",
            "floor",
            "ceil",
        )
    },
    "arctan2": (np.arctan2, 2),
    "minimum": (np.minimum, 2),
    "maximum": (np.maximum, 2),
    "heaviside": (lambda v: np.heaviside(v, 0.5), 1),
}
CONSTANTS = {"pi": float(np.pi), "e": float(np.e)}
AXES = ("x", "y", "z")
TIME = "t"
MAX_LENGTH = 2000
#: integer constants beyond float64's range (an overflow, not infinity, when converted)
MAX_INTEGER = int(np.finfo(float).max)
MAX_NODES = 500

_BINARY = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.divide,
    ast.Pow: np.power,
    ast.Mod: np.mod,
}
_UNARY = {ast.UAdd: np.positive, ast.USub: np.negative}


class Expression:
    """A compiled expression: call it with points of shape (N, d) (and the time ``t``, when
    ``uses_time``) to get N float values."""

    def __init__(self, text: str, key: str, dim: int, tree: ast.AST):
        self.text, self.key, self.dim = text, key, dim
        self.uses_time = any(isinstance(n, ast.Name) and n.id == TIME for n in ast.walk(tree))
        self._fn = _build(tree)

    def __call__(self, points, t: float = 0.0) -> np.ndarray:
        pts = np.asarray(points, dtype=float)
        if pts.ndim == 1:
            pts = pts.reshape(-1, 1)
        env = {AXES[k]: pts[:, k] for k in range(pts.shape[1])}
        env[TIME] = np.float64(t)
        with np.errstate(all="ignore"):
            v = np.broadcast_to(np.asarray(self._fn(env), dtype=float), (pts.shape[0],))
        bad = ~np.isfinite(v)
        if np.any(bad):
            where = pts[np.argmax(bad)]
            raise ValueError(f"{self.key}: {self.text!r} is not finite at {tuple(float(c) for c in where)}")
        return np.array(v)

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"

    def __reduce__(self):
        # compiled again from its text when unpickled (its compiled form is closures)
        return _recompile, (self.text, self.key, self.dim, self.uses_time)


def _recompile(text: str, key: str, dim: int, uses_time: bool) -> Expression:
    return compile_expression(text, key, dim, time=uses_time)


def compile_expression(text, key: str, dim: int = 3, *, time: bool = False) -> Expression:
    """Compile `text` (a string or a number) into an :class:`Expression` of the first `dim`
    coordinates (and of ``t`` with `time`); errors are ``ValueError``/``TypeError`` starting
    with `key`."""
    if isinstance(text, bool) or not isinstance(text, str | int | float):
        raise TypeError(f"{key}: expected an expression string or a number, got {type(text).__name__}")
    if not isinstance(text, str):
        try:
            text = repr(float(text))
        except OverflowError:
            raise ValueError(f"{key}: the number {str(text)[:20]}... is too large for float64") from None
    if len(text) > MAX_LENGTH:
        raise ValueError(f"{key}: expression longer than {MAX_LENGTH} characters")
    if not text.strip():
        raise ValueError(f"{key}: empty expression")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{key}: cannot parse {text!r}: {exc.msg}") from None
    except (RecursionError, MemoryError):
        raise ValueError(f"{key}: expression nested too deeply") from None
    count = 0
    for node in ast.walk(tree):
        count += 1
        if count > MAX_NODES:
            raise ValueError(f"{key}: expression has more than {MAX_NODES} parts")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS:
            node.func.checked_function = True  # the callee's name is checked with the call
        if not getattr(node, "checked_function", False):
            _check(node, key, dim, time)
    return Expression(text, key, dim, tree.body)


def _check(node, key, dim, time=False):
    allowed = AXES[:dim] + ((TIME,) if time else ())
    if isinstance(node, ast.Expression | ast.Load | ast.operator | ast.unaryop):
        if isinstance(node, ast.operator) and type(node) not in _BINARY:
            raise ValueError(f"{key}: operator {type(node).__name__} is not allowed")
        if isinstance(node, ast.unaryop) and type(node) not in _UNARY:
            raise ValueError(f"{key}: operator {type(node).__name__} is not allowed")
        return
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, int | float):
            raise ValueError(f"{key}: only real numbers are allowed as constants, got {node.value!r}")
        if isinstance(node.value, int) and abs(node.value) > MAX_INTEGER:
            raise ValueError(f"{key}: the number {str(node.value)[:20]}... is too large for float64")
        return
    if isinstance(node, ast.Name):
        if node.id in allowed or node.id in CONSTANTS:
            return
        if node.id == TIME:
            raise ValueError(f"{key}: the time t is allowed only in a time-dependent scene (one with a [time] table)")
        if node.id in AXES:
            raise ValueError(f"{key}: coordinate {node.id!r} does not exist in {dim}D (use {', '.join(allowed)})")
        if node.id in FUNCTIONS:
            raise ValueError(f"{key}: {node.id!r} is a function; call it, e.g. {node.id}(x)")
        raise ValueError(
            f"{key}: unknown name {node.id!r}; allowed: {', '.join(allowed)}, pi, e and functions {', '.join(sorted(FUNCTIONS))}"
        )
    if isinstance(node, ast.BinOp | ast.UnaryOp):
        return
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            what = node.func.id if isinstance(node.func, ast.Name) else type(node.func).__name__
            raise ValueError(f"{key}: call to {what!r} is not allowed; functions: {', '.join(sorted(FUNCTIONS))}")
        if node.keywords:
            raise ValueError(f"{key}: keyword arguments are not allowed in {node.func.id}(...)")
        nargs = FUNCTIONS[node.func.id][1]
        if len(node.args) != nargs or any(isinstance(a, ast.Starred) for a in node.args):
            raise ValueError(f"{key}: {node.func.id} takes {nargs} argument(s), got {len(node.args)}")
        return
    raise ValueError(f"{key}: {type(node).__name__} is not allowed in an expression")


def _build(node) -> Callable[[dict], np.ndarray]:
    """A closure evaluating the checked tree `node` on an environment of coordinate arrays."""
    if isinstance(node, ast.Constant):
        value = np.float64(node.value)
        return lambda env: value
    if isinstance(node, ast.Name):
        if node.id in CONSTANTS:
            value = np.float64(CONSTANTS[node.id])
            return lambda env: value
        name = node.id
        return lambda env: env[name]
    if isinstance(node, ast.BinOp):
        op, left, right = _BINARY[type(node.op)], _build(node.left), _build(node.right)
        return lambda env: op(np.asarray(left(env), dtype=float), np.asarray(right(env), dtype=float))
    if isinstance(node, ast.UnaryOp):
        op, operand = _UNARY[type(node.op)], _build(node.operand)
        return lambda env: op(operand(env))
    if isinstance(node, ast.Call):
        fn = FUNCTIONS[node.func.id][0]
        args = [_build(a) for a in node.args]
        return lambda env: fn(*[np.asarray(a(env), dtype=float) for a in args])
    raise AssertionError(f"unchecked node {type(node).__name__}")  # pragma: no cover
