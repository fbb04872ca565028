"""Sphinx configuration of groundrun's documentation: the guides in ``docs/*.md`` (MyST), the API
reference generated from the numpydoc docstrings, and the command-line reference generated from
the argparse parser. Built with warnings as errors (``tests/test_docs.py``), so a broken
cross-reference or a public function without a docstring fails the build."""

from __future__ import annotations

import importlib.metadata
import re

project = "groundrun"
author = "groundrun developers"
release = importlib.metadata.version("groundrun")
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinxarg.ext",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_templates"]
templates_path = ["_templates"]

# API reference: one page per module, generated from the package itself, so a new module is
# documented without editing these files.
autosummary_generate = True
autosummary_imported_members = False
# A package's ``__all__`` re-exports its submodules' functions; each is documented once, where
# it is defined.
autodoc_default_options = {"members": True, "undoc-members": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types and units

numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
# GL08: the object has no docstring. Every public function, class and method must say what it is.
numpydoc_validation_checks = {"GL08"}
# Private names, numba internals and dataclass machinery are not part of the public API.
numpydoc_validation_exclude = {r"\._[^.]*$", r"\.__\w+__$"}

myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

html_theme = "alabaster"
html_title = f"groundrun {release}"
html_static_path: list[str] = []


# The docstrings write absolute values and norms as |λ| and |P(s) − s|, which reStructuredText
# would read as substitution references. Escape a bar outside inline literals and roles.
_LITERAL_OR_ROLE = re.compile(r"(``.*?``|:[\w:.-]+:`[^`]*`)")


def _escape_bars(line: str) -> str:
    parts = _LITERAL_OR_ROLE.split(line)
    return "".join(part if i % 2 else part.replace("|", r"\|") for i, part in enumerate(parts))


def _escape_bars_in_docstring(app, what, name, obj, options, lines):
    lines[:] = [_escape_bars(line) for line in lines]


def _skip_foreign_members(app, what, name, obj, skip, options):
    """Leave out what a module imported (``Iterator``, ``Callable``, …): it is not groundrun's."""
    module = getattr(obj, "__module__", None)
    if isinstance(module, str) and not module.startswith("pipeline") and what == "module":
        return True
    return None


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars_in_docstring)
    app.connect("autodoc-skip-member", _skip_foreign_members)
