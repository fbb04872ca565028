"""The solver side's import rules: bslip at the bottom, then scan, then maps and perturb; no deferred imports."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "pipeline"
CORE = {"pipeline", "pipeline.errors", "pipeline.validation", "pipeline.fileio", "pipeline.settings",
        "pipeline.constants", "pipeline.schemas", "pipeline.timeseries"}  # fmt: skip
#: What each folder may import of the package besides itself and the core modules.
ALLOWED = {
    "bslip": set(),
    "scan": {"bslip"},
    "maps": {"bslip", "scan"},
    "perturb": {"bslip", "scan"},
}


def imports_of(path: Path) -> list[tuple[str, bool]]:
    """(imported pipeline module, inside a function) of every import in a file."""
    tree = ast.parse(path.read_text())
    local = {
        id(node)
        for fn in ast.walk(tree)
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef))
        for node in ast.walk(fn)
    }
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        found += [(name, id(node) in local) for name in names if name.split(".")[0] == "pipeline"]
    return found


@pytest.mark.parametrize("folder", sorted(ALLOWED))
def test_a_solver_folder_imports_only_itself_the_core_and_the_layers_below(folder):
    allowed = {f"pipeline.{name}" for name in ALLOWED[folder] | {folder}}
    wrong = [
        (path.name, module)
        for path in sorted((PACKAGE / folder).glob("*.py"))
        for module, _ in imports_of(path)
        if module not in CORE
        and not any(module == a or module.startswith(a + ".") for a in allowed)
    ]
    assert wrong == []


@pytest.mark.parametrize("folder", sorted(ALLOWED))
def test_a_solver_folder_imports_the_package_at_module_level_only(folder):
    deferred = [
        (path.name, module)
        for path in sorted((PACKAGE / folder).glob("*.py"))
        for module, inside in imports_of(path)
        if inside
    ]
    assert deferred == []


def test_the_rule_checker_sees_a_deferred_import_and_a_forbidden_layer(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(
        "from pipeline.bslip import fast\n\ndef f():\n    from pipeline.maps import search\n"
    )
    assert imports_of(probe) == [("pipeline.bslip", False), ("pipeline.maps", True)]
