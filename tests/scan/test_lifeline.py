"""After a SIGKILL of ``groundrun map`` no process it started survives (local pool and LocalCluster)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _children_of() -> dict[int, int]:
    """``{pid: parent pid}`` of every live (non-zombie) process."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if fields[0] != "Z":
            parents[int(entry.name)] = int(fields[1])
    return parents


def _descendants(pid: int) -> set[int]:
    parents = _children_of()
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pids: set[int]) -> set[int]:
    live = _children_of()
    return {pid for pid in pids if pid in live}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("backend", [[], ["--workers", "2"]], ids=["pool", "local-cluster"])
def test_no_process_survives_a_sigkill_of_map(tmp_path, backend):
    if backend:
        pytest.importorskip("distributed")
    (tmp_path / "settings.toml").write_text("[scan]\nchunk_points = 4\n")
    argv = [
        sys.executable,
        "-m",
        "pipeline",
        "map",
        "--evaluator",
        "tests.scan.toy_evaluators:slow",
        "--n",
        "12",  # 432 chunks of 0.2 s: far from done when killed
        "--out",
        str(tmp_path / "killed.nc"),
        "--settings",
        str(tmp_path / "settings.toml"),
        "--quiet",
        *backend,
    ]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    process = subprocess.Popen(
        argv, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    started = set()
    try:
        deadline = time.monotonic() + 120
        chunk_dir = tmp_path / "killed.nc.chunks"
        while time.monotonic() < deadline and process.poll() is None:
            if chunk_dir.is_dir() and len(list(chunk_dir.glob("*chunk*"))) >= 2:
                break
            time.sleep(0.2)
        assert process.poll() is None, "the map ended before it could be killed"
        started = _descendants(process.pid)
        assert len(started) >= 2, "no workers were started"
        process.send_signal(signal.SIGKILL)
        process.wait()
        deadline = time.monotonic() + 15
        while _alive(started) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _alive(started), (
            f"still running after the main process was killed: {_alive(started)}"
        )
    finally:
        for pid in _alive(started):  # leave nothing behind even when the test fails
            os.kill(pid, signal.SIGKILL)
        if process.poll() is None:
            process.kill()


# A child that starts a grandchild on the lifeline, sharing its stdout, and then kills
# itself; the caller captures the output, as a test or a wrapper script does.
KILLED_PARENT_WITH_A_LIFELINE_CHILD = """
import multiprocessing, os, signal, sys, time
from pipeline.scan.lifeline import exit_with_parent

def grandchild(parent):
    exit_with_parent(parent)
    time.sleep(600)

if __name__ == "__main__":
    multiprocessing.set_start_method("forkserver")
    process = multiprocessing.Process(target=grandchild, args=(os.getpid(),))
    process.start()
    time.sleep(2)  # the lifeline is in place
    print("started", flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="zombies are read from /proc")
def test_a_killed_parent_not_yet_reaped_counts_as_dead():
    from pipeline.scan.lifeline import _alive as watched_is_alive

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # exited, not reaped: a zombie
        stat = Path(f"/proc/{child.pid}/stat").read_text()
        if stat[stat.rindex(")") + 2] == "Z":
            break
        time.sleep(0.05)
    try:
        assert not watched_is_alive(child.pid)
        assert watched_is_alive(os.getpid())
    finally:
        child.wait()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl and /proc")
def test_a_lifeline_child_lets_go_of_the_pipes_of_a_killed_parent_still_waited_for(tmp_path):
    # the caller reaps its killed child only once every holder of the pipes has let go
    script = tmp_path / "killed_parent.py"
    script.write_text(KILLED_PARENT_WITH_A_LIFELINE_CHILD)
    began = time.monotonic()
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=REPO
    )
    assert done.returncode == -signal.SIGKILL and "started" in done.stdout
    assert time.monotonic() - began < 60  # the lifeline's poll, not the grandchild's 600 s
