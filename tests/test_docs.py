"""The documentation builds with warnings as errors.

Sphinx builds the guides (``docs/*.md``), the command-line reference (from the argparse parser)
and the API reference (from the numpydoc docstrings; a public function, class or method without a
docstring is a warning, see ``docs/conf.py``). The build runs on a copy of ``docs/`` so that the
generated API pages are not written into the repository.
"""

from __future__ import annotations

import html as html_text
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


def test_documentation_builds_with_warnings_as_errors(tmp_path):
    pytest.importorskip("sphinx", reason="the 'docs' extra is not installed")
    source = tmp_path / "docs"
    shutil.copytree(REPO_ROOT / "docs", source, ignore=shutil.ignore_patterns("api", "_build"))
    built = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         str(source), str(tmp_path / "html")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert built.returncode == 0, built.stderr[-6000:]
    html = tmp_path / "html"
    assert (html / "cli.html").is_file()
    cli = html_text.unescape(
        re.sub(r"<[^>]+>", "", (html / "cli.html").read_text(encoding="utf-8"))
    )
    for subcommand in ("run", "process", "validate", "fixed-point", "map", "perturb"):
        assert f"groundrun {subcommand}" in cli, subcommand
    assert (html / "api" / "pipeline.bslip.fixed_point.html").is_file()
    assert (html / "maps.html").is_file()
