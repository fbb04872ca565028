"""Atomic outputs: all or nothing, with ordinary file permissions; one writer per output folder."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys

import pytest

from pipeline.errors import UsageError
from pipeline.fileio import (
    LOCK_NAME,
    atomic_path,
    hold_output_lock,
    open_raw,
    write_text_atomic,
)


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


def hold_lock_in_a_subprocess(lock: os.PathLike) -> subprocess.Popen:
    """Another process holding ``lock`` (as a run in progress would), once this returns."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from pipeline.fileio import hold_output_lock\n"
            "with hold_output_lock(sys.argv[1], command='groundrun run'):\n"
            "    print('held', flush=True)\n"
            "    time.sleep(600)\n",
            os.fspath(lock),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline() == "held\n"
    return holder


def test_a_second_holder_of_an_output_lock_is_refused_with_the_first_ones_pid(tmp_path):
    with hold_output_lock(tmp_path / LOCK_NAME, command="groundrun process"):
        with pytest.raises(UsageError) as refused:
            with hold_output_lock(tmp_path / LOCK_NAME, command="groundrun run"):
                pytest.fail("two holders of one lock")
    message = str(refused.value)
    assert str(tmp_path) in message and f"PID {os.getpid()}, groundrun process" in message
    assert refused.value.exit_status == 2 and "\n" not in message


def test_an_output_lock_leaves_no_file_once_its_holder_is_done(tmp_path):
    with hold_output_lock(tmp_path / LOCK_NAME, command="groundrun run") as lock:
        assert lock.is_file()
    assert list(tmp_path.iterdir()) == []
    with hold_output_lock(tmp_path / LOCK_NAME, command="groundrun run"):  # free again
        pass


def test_the_output_lock_of_a_killed_holder_is_released_and_taken_over(tmp_path):
    holder = hold_lock_in_a_subprocess(tmp_path / LOCK_NAME)
    try:
        with pytest.raises(UsageError, match=f"PID {holder.pid}, groundrun run"):
            with hold_output_lock(tmp_path / LOCK_NAME, command="groundrun run"):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
        holder.stdout.close()
    assert (tmp_path / LOCK_NAME).is_file()  # left behind by the kill, but unlocked
    with hold_output_lock(tmp_path / LOCK_NAME, command="groundrun run") as lock:
        assert lock.read_text() == f"PID {os.getpid()}, groundrun run\n"
    assert not (tmp_path / LOCK_NAME).exists()


def test_on_a_file_system_without_flock_the_output_is_written_unlocked(tmp_path, monkeypatch):
    import errno

    import pipeline.fileio as fileio

    def no_locks(fd, operation):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fileio.fcntl, "flock", no_locks)
    with hold_output_lock(tmp_path / LOCK_NAME, command="groundrun run"):
        pass  # not refused, and no internal error
    assert not (tmp_path / LOCK_NAME).exists()
