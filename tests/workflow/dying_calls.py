"""Units of work whose worker process dies (SIGKILL), importable by name on pool and Dask workers."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any


def _first_time(marker: str) -> bool:
    # created exclusively: true for one process only, across workers and restarts
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    return True


def square(
    i: int, *, poison: tuple[int, ...] = (), killed_once: tuple[int, ...] = (), marker_dir: str = "", sleep_s: float = 0.1
) -> tuple[str, Any]:  # fmt: skip
    """``("ok", i * i)``; call ``i`` kills its worker every time (``poison``) or the first time (``killed_once``)."""
    time.sleep(sleep_s)
    if i in poison or (i in killed_once and _first_time(f"{marker_dir}/killed-{i}")):
        os.kill(os.getpid(), signal.SIGKILL)
    return "ok", i * i


def process_one_killed_once(trial_dir: str, *args, victim: str, marker: str, **kwargs):
    """:func:`pipeline.workflow.batch.process_one`, but the first worker to take ``victim`` dies."""
    from pipeline.workflow.batch import process_one

    if Path(trial_dir).name == victim and _first_time(marker):
        time.sleep(0.5)  # the other worker is busy too: the whole pool breaks mid-trial
        os.kill(os.getpid(), signal.SIGKILL)
    return process_one(trial_dir, *args, **kwargs)


def _runs(marker_dir: str, name: str) -> int:
    # this call's runs so far, this one included, across workers and restarts
    path = Path(marker_dir) / f"{name}-runs"
    with open(path, "a") as file:
        file.write(".")
    return path.stat().st_size


class KillsItsProcessWhenPickled(str):
    """A string whose pickling (a worker sending it on) SIGKILLs the process pickling it."""

    def __reduce__(self):
        os.kill(os.getpid(), signal.SIGKILL)


def lost_while_fetched(i: int, *, marker_dir: str) -> tuple[str, Any]:
    """``("ok", i * i)``, the third time: first its worker dies while its result is fetched, then while it runs again.

    The first run finishes with a result whose sending kills the worker holding it, so the
    client has the call run again; that run kills its worker (a ``KilledWorker`` where no
    retry is allowed), and a third run returns.
    """
    runs = _runs(marker_dir, f"fetched-{i}")
    if runs == 1:
        return "ok", KillsItsProcessWhenPickled(i * i)
    if runs == 2:
        time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGKILL)
    return "ok", i * i


def _forget(dask_scheduler, key, client_id):
    dask_scheduler.client_releases_keys([key], client_id)


def forgotten_once(i: int, *, marker_dir: str, client_id: str) -> tuple[str, Any]:
    """``("ok", i * i)``; the first run has the scheduler forget the task, as if the client ``client_id`` had released it."""
    if _first_time(f"{marker_dir}/forgotten-{i}"):
        from distributed import get_client, get_worker

        get_client().run_on_scheduler(
            _forget, key=get_worker().get_current_task(), client_id=client_id
        )
    return "ok", i * i
