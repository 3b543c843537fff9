"""Sphinx configuration of the sphkit API reference (``make docs``).

autodoc imports sphkit: the in-tree package (``python/sphkit``) when its native module has been
built there (``make dev``), otherwise the installed one (``pip install .``, as CI does).
"""

import re
import sys
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

_TREE = Path(__file__).resolve().parents[2] / "python"
if any((_TREE / "sphkit" / f"_native{suffix}").exists() for suffix in EXTENSION_SUFFIXES):
    sys.path.insert(0, str(_TREE))

import sphkit  # noqa: E402

project = "sphkit"
author = "the sphkit authors"
copyright = "sphkit authors"
release = version = sphkit.__version__

extensions = ["sphinx.ext.autodoc"]

# The docstrings are plain reStructuredText prose: no napoleon sections.
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
autoclass_content = "class"
# ``literals`` are code, as in the docstrings
default_role = "literal"

exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path: list[str] = []
html_show_sourcelink = False


# The top-level names (``sphkit.__all__``) are documented once, under ``sphkit.NAME`` where a
# page shows them as such, else under the submodule that defines them. Docstrings refer to
# them either way (``:func:`sphkit.spectrum```, or ``:data:`LAPLACIAN_FORMS``` inside
# ``sphkit.operators``), so a reference that misses tries the other spelling.
def _defining_module(name: str) -> str | None:
    obj = getattr(sphkit, name)
    for modname, mod in sorted(sys.modules.items()):
        if modname.startswith("sphkit.") and modname != "sphkit._native" and getattr(mod, name, None) is obj:
            if isinstance(obj, type(sys)):
                return None
            return modname
    return None


def _aliases(target: str, source: str) -> list[str]:
    found = []
    name = target.rsplit(".", 1)[-1]
    if name in sphkit.__all__:
        found.append(f"sphkit.{name}")
        module = _defining_module(name)
        if module:
            found.append(f"{module}.{name}")
    # a short name in a docstring shown under another name (``sphkit.solve`` is
    # ``sphkit.linalg.solve``): look it up beside the object the docstring belongs to
    where = re.search(r"docstring of (\S+)", source or "")
    if where and "." not in target:
        parts = where.group(1).split(".")
        found += [".".join([*parts[:k], target]) for k in range(len(parts) - 1, 0, -1)]
    return [t for t in found if t != target]


def _missing_reference(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    domain = env.get_domain("py")
    for alias in _aliases(node["reftarget"], node.source):
        ref = domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], alias, node, contnode)
        if ref is not None:
            return ref
    return None


def setup(app):
    app.connect("missing-reference", _missing_reference)
