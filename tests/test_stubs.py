"""The type stub of the Rust extension against the extension itself.

``mypy.stubtest`` (run by ``make lint`` and CI) checks names and signatures; this module
checks what stubtest cannot: that every function and method returns values of the layout its
annotation promises (tuple order, element dtypes, list and dict contents). A recipe below calls
each one with valid input; a stub entry without a recipe fails the test.
"""

from __future__ import annotations

import ast
import types
import typing
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from sphkit import _native

STUB = Path(_native.__file__).with_name("_native.pyi")


def _stub_functions() -> dict[str, ast.expr]:
    """Qualified name -> return annotation of every function and method in the stub."""
    out = {}
    for node in ast.parse(STUB.read_text()).body:
        if isinstance(node, ast.FunctionDef) and node.returns is not None:
            out[node.name] = node.returns
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and item.returns is not None and not item.name.startswith("__"):
                    out[f"{node.name}.{item.name}"] = item.returns
    return out


def _aliases() -> dict:
    """The stub's module-level names (the type aliases), evaluated."""
    ns: dict = {"np": np, "npt": npt, "Final": typing.Final, "final": typing.final, **vars(_native)}
    for node in ast.parse(STUB.read_text()).body:
        if (
            isinstance(node, ast.Assign)
            and isinstance(node.targets[0], ast.Name)
            and node.targets[0].id.startswith("_")
        ):
            ns[node.targets[0].id] = eval(compile(ast.Expression(node.value), "stub", "eval"), ns)
    return ns


def conforms(value, annotation) -> bool:
    """Whether `value` has the layout `annotation` describes."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if annotation is None or annotation is type(None):
        return value is None
    if origin in (typing.Union, types.UnionType):
        return any(conforms(value, a) for a in args)
    if origin is np.ndarray:  # NDArray[dtype]
        dtype = typing.get_args(args[1])[0]
        return isinstance(value, np.ndarray) and value.dtype == np.dtype(dtype)
    if origin is tuple:
        return isinstance(value, tuple) and len(value) == len(args) and all(map(conforms, value, args))
    if origin is list:
        return isinstance(value, list) and all(conforms(v, args[0]) for v in value)
    if origin is dict:
        return isinstance(value, dict) and all(conforms(k, args[0]) and conforms(v, args[1]) for k, v in value.items())
    if annotation is float:
        return isinstance(value, float)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, annotation)


def _recipes() -> dict:
    rng = np.random.default_rng(0)
    x = np.sort(rng.random(40)).reshape(-1, 1)
    p = _native.Particles(x, np.full(40, 1 / 40))
    k = _native.Kernel("wendland_c4", 1)
    search = _native.NeighbourSearch(p, 0.2)
    kept = search.pattern()
    assembly = _native.Assembly(p, p, k, 0.1)
    A = assembly.reproducing(3, ([1.0, 1.0, 1.0], [0.0, 0.0, 0.0], -1.0))
    n = 40
    rhs = np.ones((1, n))
    f = _native.Factorisation(n, A, "auto")
    report = _native.solve(n, A, rhs, "auto")
    iterative = _native.solve_iterative(n, A, rhs, "gmres", "ilu0")
    instances = {
        "Assembly": assembly,
        "Kernel": k,
        "Particles": p,
        "NeighbourSearch": search,
        "Pattern": kept,
        "SolveReport": report,
        "IterativeReport": iterative,
        "Factorisation": f,
    }
    return {
        "Kernel.eval": lambda: k.eval(np.linspace(0, 1, 5), 1.0, 0, np.empty(5)),
        "Kernel.gradient": lambda: k.gradient(np.ones((3, 1)), 1.0, np.empty((3, 1))),
        "NeighbourSearch.neighbours": search.neighbours,
        "NeighbourSearch.pattern": search.pattern,
        "NeighbourSearch.query": lambda: search.query(p),
        "NeighbourSearch.query_pattern": lambda: search.query_pattern(p),
        "free_cached_memory": _native.free_cached_memory,
        "Assembly.pairwise": lambda: _native.Assembly(p, p, k, 0.1, pattern=kept).pairwise("gradient"),
        "Assembly.reproducing": lambda: assembly.reproducing(2, np.ones((2, 1)), np.array([0, 5])),
        "kernel_orders": lambda: _native.kernel_orders("direct", 2),
        "weighted_gram": lambda: _native.weighted_gram(n, *A, np.ones(n)),
        "stack_rows": lambda: _native.stack_rows(n, n, [(np.array([0, n - 1]), None)], base=A),
        "diagonal_shares": lambda: _native.diagonal_shares(n, A, np.arange(n)),
        "fold_ghosts": lambda: _native.fold_ghosts(A, n, n - 1, np.array([0]), np.array([-1.0]), np.array([0.5])),
        "solve": lambda: _native.solve(
            n, A, rhs, "sparse_lu", _native.SolveOptions(lu=_native.LuOptions(ordering="colamd"), equilibrate=True)
        ),
        "solve_iterative": lambda: _native.solve_iterative(
            n, A, rhs, "bicgstab", "amg", _native.IterativeOptions(rtol=1e-8, amg=_native.AmgOptions(sweeps=2))
        ),
        "choose_method": lambda: _native.choose_method(n, *A),
        "nested_dissection": lambda: _native.nested_dissection(p, 0.2),
        "predict_sparse_lu": lambda: _native.predict_sparse_lu(n, *A, ordering="colamd"),
        "set_faer_threads": lambda: _native.set_faer_threads(0),
        "polygon_distance": lambda: _native.polygon_distance(np.zeros((3, 2)), np.eye(2), np.eye(2)[::-1].copy()),
        "thin": lambda: _native.thin(np.linspace(0, 1, 12).reshape(-1, 1), np.full(12, 0.2)),
        "advancing_front": lambda: _native.advancing_front(
            np.zeros((1, 2)),
            ([-1.0, -1.0], [1.0, 1.0]),
            ([-1.0, -1.0], 1.0, [3, 3]),
            np.full(9, 0.5),
            np.full(9, -1.0),
            _native.FrontOptions(margin=1.5, candidates=6, seed=0, max_points=100),
        ),
        "Factorisation.refactorise": lambda: f.refactorise(*A),
        "Factorisation.solve": lambda: f.solve(rhs),
        "Factorisation.backward_error": lambda: f.backward_error(f.solve(rhs), rhs),
        "Factorisation.condition": f.condition,
    }, instances


@pytest.mark.parametrize("name", sorted(_stub_functions()))
def test_every_result_has_its_annotated_layout(name):
    recipes, instances = _recipes()
    annotation = eval(compile(ast.Expression(_stub_functions()[name]), "stub", "eval"), _aliases())
    owner, _, attr = name.rpartition(".")
    if name in recipes:
        value = recipes[name]()
    else:  # a property: read it
        value = getattr(instances[owner], attr) if owner else None
        assert owner and not callable(value), f"{name}: no recipe calls it, so its layout is unchecked: add one"
    assert conforms(value, annotation), f"{name} returned {value!r:.200}, not {ast.unparse(_stub_functions()[name])}"


def test_the_layout_check_catches_a_wrong_tuple_order():
    """The check can fail: (data, indices, indptr) is not the (indptr, indices, data) layout."""
    A = _native.stack_rows(2, 2, [(np.array([0, 1]), None)])
    annotation = _aliases()["_Matrix"]
    assert conforms(A, annotation)
    assert not conforms((A[2], A[1], A[0]), annotation)
    assert not conforms(A[:2], annotation)
