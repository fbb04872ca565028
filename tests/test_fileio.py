"""Atomic outputs: all or nothing, with ordinary file permissions."""

from __future__ import annotations

import os
import stat

import pytest

from pipeline.fileio import atomic_path, open_raw, write_text_atomic


def test_atomic_output_gets_the_permissions_of_a_new_file(tmp_path):
    mask = os.umask(0o022)
    try:
        path = write_text_atomic(tmp_path / "table.csv", "a,b\n")
    finally:
        os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_failed_write_leaves_neither_the_file_nor_a_temporary(tmp_path):
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "out.txt") as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []


def test_raw_files_open_read_only(tmp_path):
    raw = tmp_path / "raw.lvm"
    raw.write_text("x")
    with pytest.raises(ValueError, match="read-only"):
        open_raw(raw, "w")
    with open_raw(raw) as handle:
        assert handle.read() == "x"
