"""Worker processes that exit when the process that started them dies.

A ``SIGKILL`` of ``groundrun map`` or ``run`` runs no clean-up: without a lifeline
the pool's workers (and, through them, the forkserver and the resource tracker,
which live as long as a worker holds their pipes) would be re-parented to PID 1
and keep running, each holding its share of memory. :func:`exit_with_parent`
is the local pool's initializer and is run on the workers and nannies of a
LocalCluster that groundrun started.

Two mechanisms, because a worker's parent is not always the process to watch
(a forkserver child's parent is the forkserver):

- Linux's parent-death signal (``prctl(PR_SET_PDEATHSIG, SIGKILL)``): the kernel
  kills the worker the moment its parent exits;
- a daemon thread polling the watched process (by PID) once a second; when it
  is gone (or a zombie not yet reaped) the worker leaves with ``os._exit`` (no clean-up, nothing to save:
  finished chunks are already on disk).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_POLL_SECONDS = 1.0


def exit_with_parent(parent_pid: int) -> None:
    """Make this process exit when ``parent_pid`` (the scan's main process) dies.

    Parameters
    ----------
    parent_pid : int
        The PID of the process whose death ends this one (``os.getpid()`` of the
        process that starts the pool or cluster).
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() == 1 or not _alive(parent_pid):
        os._exit(1)  # the parent died before the lifeline was in place
    thread = threading.Thread(
        target=_watch, args=(parent_pid,), name="groundrun-lifeline", daemon=True
    )
    thread.start()


def _watch(parent_pid: int) -> None:
    while _alive(parent_pid):
        time.sleep(_POLL_SECONDS)
    os._exit(1)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else: a reused PID, not ours
        return False
    # A killed process stays a zombie until its own parent reaps it, and signal 0 still
    # reaches a zombie. Its parent may be waiting for our end of a pipe it shares with
    # us (``subprocess.run(capture_output=True)``), so a zombie must count as dead.
    return not _is_zombie(pid)


def _is_zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", "rb") as stat:
            # "pid (comm) state ...": comm may hold spaces and parentheses
            state = stat.read().rsplit(b")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False  # no /proc (not Linux): signal 0 is all there is
    return state in (b"Z", b"X")
