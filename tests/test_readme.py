"""The README's two set-up commands are what CI and users run."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_command(marker: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    match = re.search(rf"<!-- {marker} -->\s*```[^\n]*\n\s*(.+?)\n\s*```", text)
    assert match, f"no code block after <!-- {marker} --> in README.md"
    return match.group(1).strip()


def test_ci_runs_the_readme_test_command_exactly():
    result = subprocess.run(
        ["bash", str(ROOT / ".ci" / "run")],
        env={**os.environ, "CI_PRINT_COMMAND": "1"},
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == readme_command("test-command")


def test_both_commands_install_into_a_local_venv_from_pyproject():
    for marker in ("main-command", "test-command"):
        command = readme_command(marker)
        assert command.startswith(
            "python3 -m venv .venv && .venv/bin/pip install -q -e '.[test]' && "
        )
    assert "groundrun run examples/trials --out results" in readme_command("main-command")
    assert "pytest" in readme_command("test-command")
