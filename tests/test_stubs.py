"""The type stub of the Rust extension lists exactly what the extension exports."""

import ast
from pathlib import Path

from sphkit import _native

STUB = Path(_native.__file__).with_name("_native.pyi")


def _stub_names():
    tree = ast.parse(STUB.read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
    return {n for n in top if not n.startswith("_")}, members


def test_stub_covers_every_export_and_nothing_else():
    names, _ = _stub_names()
    exported = {n for n in dir(_native) if not n.startswith("_")}
    assert names == exported


def test_stub_lists_every_public_method_of_each_class():
    _, members = _stub_names()
    for cls, stubbed in members.items():
        real = {n for n in vars(getattr(_native, cls)) if not n.startswith("_")}
        assert {n for n in stubbed if not n.startswith("_")} == real, cls
