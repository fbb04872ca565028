"""Shared fixtures: the real external files in ../shared/data/external/.

Tests that use them skip with a clear reason where ../shared is absent (the
files are never copied into this repository).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
EXTERNAL_DATA = Path(
    os.environ.get("GROUNDRUN_EXTERNAL_DATA", REPO_ROOT.parent / "shared" / "data" / "external")
)


@pytest.fixture(scope="session")
def external_data() -> Path:
    """Folder of real external test files; skips the test where it is absent."""
    if not EXTERNAL_DATA.is_dir():
        pytest.skip(
            f"external test data not found at {EXTERNAL_DATA} (../shared is absent on this machine)"
        )
    return EXTERNAL_DATA


def external_file(relative: str) -> Path:
    """Path to one external file, skipping the calling test if it is missing."""
    path = EXTERNAL_DATA / relative
    if not path.is_file():
        pytest.skip(f"external test file not found: {path} (../shared is absent on this machine)")
    return path
