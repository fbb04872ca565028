"""Evaluators for the engine's tests (importable by name on pool and dask workers).

``continuation`` warm-starts every point from the previous one of its chunk,
so its iteration counts (and the last bits of its roots) would change if the
engine evaluated a chunk's points in another order or cut the grid otherwise.
``slow`` and ``die_once`` let tests interrupt a scan or lose a worker mid-way.
"""

from __future__ import annotations

import os
import signal
import time
from typing import Any

import numpy as np

from pipeline.scan.admissible import admissible_ltp

VERSION = "toy-1"

VARIABLES = {"root": {"units": "1", "long_name": "real root of y^3 + k y - E"}}


def continuation(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """Newton on y³ + k̂·y·sin(angle) − Ê = 0, each point started from the previous root."""
    tolerance = options.get("tolerance", 1e-6)
    roots = np.empty(len(points))
    iterations = np.empty(len(points), dtype=np.int64)
    status = np.empty(len(points), dtype=object)
    y = 1.0
    for i, (k_hat, angle, energy) in enumerate(points):
        slope = k_hat * np.sin(angle)
        count = 0
        while count < 99:
            count += 1
            step = (y**3 + slope * y - energy) / (3 * y**2 + slope)
            y -= step
            if abs(step) < tolerance:
                break
        roots[i], iterations[i] = y, count
        status[i] = "converged" if abs(step) < tolerance else "max_iterations"
    return {
        "root": roots,
        "iterations": iterations,
        "status": status,
        "flag": iterations > 3,
        "policy_code": np.full(len(points), 1 if policy == "attack" else 0, dtype=np.int32),
    }


def slow(points: np.ndarray, *, policy: str, options: dict[str, Any]) -> dict[str, np.ndarray]:
    """The admissible evaluator, sleeping ``options["sleep_s"]`` (default 0.2 s) per chunk."""
    time.sleep(options.get("sleep_s", 0.2))
    return admissible_ltp(points[:, 0], points[:, 2])


def die_once(points: np.ndarray, *, policy: str, options: dict[str, Any]) -> dict[str, np.ndarray]:
    """``continuation``, but the first worker to reach ``kill_at_k_hat`` kills itself (SIGKILL).

    The file ``options["marker"]`` (created exclusively) makes it happen once per scan.
    """
    time.sleep(options.get("sleep_s", 0.0))
    if points[0, 0] >= options["kill_at_k_hat"]:
        try:
            fd = os.open(options["marker"], os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)
    return continuation(points, policy=policy, options={})


def wrong_length(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """Breaks the contract: one value too few."""
    return {"x": np.zeros(len(points) - 1)}


def labels(points: np.ndarray, *, policy: str, options: dict[str, Any]) -> dict[str, np.ndarray]:
    """Strings of varying length, empty ones and non-ASCII ones."""
    choices = np.array(
        ["", "ok", "ψ > 1.05, φ0", "a much longer status string than the others"], dtype=object
    )
    index = (np.arange(len(points)) + np.round(points[:, 2]).astype(int)) % len(choices)
    return {"label": choices[index]}


def bad_option(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """Refuses its options the way stages do: a one-line DataError."""
    from pipeline.validation import check_option

    check_option(options.get("mode"), ("fast", "slow"), name="mode", source="evaluator options")
    return {"x": np.zeros(len(points))}


_chunks_in_this_process = 0


def die_on_second_chunk(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """``continuation``; a worker kills itself (SIGKILL) on its second chunk, ``kills`` times per scan.

    So each pool breaks only after it finished a chunk. The chunk starting at
    ``slow_first_point`` sleeps ``slow_s`` and never kills: it is in flight while the pools
    break. The
    files ``options["marker"] + ".<i>"`` (created exclusively) count the kills.
    """
    global _chunks_in_this_process
    _chunks_in_this_process += 1
    if np.array_equal(points[0], options["slow_first_point"]):
        time.sleep(options["slow_s"])
    elif _chunks_in_this_process >= 2:
        for i in range(options["kills"]):
            try:
                fd = os.open(f"{options['marker']}.{i}", os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                continue
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)
    return continuation(points, policy=policy, options={})


def die_always_at(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """``continuation``, but the chunk starting at ``poison_first_point`` kills its worker every time."""
    if np.array_equal(points[0], options["poison_first_point"]):
        os.kill(os.getpid(), signal.SIGKILL)
    return continuation(points, policy=policy, options={})


def die_while_sending(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """``continuation``; the first worker to take the chunk at ``k_hat >= kill_at_k_hat`` dies half-way through sending its result.

    The pool's reader then waits for the rest of the message for ever (``options["marker"]``,
    created exclusively, makes it happen once per scan).
    """
    if points[0, 0] >= options["kill_at_k_hat"]:
        try:
            fd = os.open(options["marker"], os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.close(fd)
            from multiprocessing import connection

            send = connection.Connection._send

            def send_half_then_die(self, buf, *args):
                send(self, bytes(buf)[: len(buf) // 2], *args)
                os.kill(os.getpid(), signal.SIGKILL)

            connection.Connection._send = send_half_then_die  # the next send is the result
    return continuation(points, policy=policy, options={})


def _forget(dask_scheduler, key, client_id):
    dask_scheduler.client_releases_keys([key], client_id)


def forgotten_once(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """``continuation``; the first run of the chunk starting at ``first_point`` has the scheduler forget its task.

    As if the client ``options["client_id"]`` had released it: that client's future of the
    chunk never ends (``options["marker"]``, created exclusively, makes it happen once).
    """
    if np.array_equal(points[0], options["first_point"]):
        try:
            os.close(os.open(options["marker"], os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            pass
        else:
            from distributed import get_client, get_worker

            get_client().run_on_scheduler(
                _forget, key=get_worker().get_current_task(), client_id=options["client_id"]
            )
    return continuation(points, policy=policy, options={})
