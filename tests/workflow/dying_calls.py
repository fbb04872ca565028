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
