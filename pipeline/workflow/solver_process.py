"""The overlay's solver in a process of its own, started before the trials.

The overlay (:mod:`pipeline.workflow.overlay`) runs numba kernels: compiled on the first
run after an installation (and after each change of the solver's source), loaded from
numba's on-disk cache after that. ``groundrun run`` spends its first seconds processing
trials and computing statistics, none of which needs the solver. :class:`SolverProcess`
is started as the run begins: it compiles or loads the kernels
(:func:`pipeline.maps.warmup.warm_up`) while the trials are processed, then computes the
overlay's points and slices (:func:`pipeline.workflow.overlay.overlay_layers`) while the
main process computes the statistics. The main process never calls a kernel itself, so a
kernel is never compiled twice at once.

The results are those of the same call in the main process (same code, same inputs). A
task that fails in the solver process, or a solver process that dies, is run again in the
main process, so that its error (a :class:`pipeline.errors.DataError` naming a file) is
raised there as it would be without the solver process.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import time
from collections.abc import Callable
from typing import Any

from pipeline.scan.lifeline import exit_with_parent

#: How often (seconds) a caller waiting for a result hears that the solver is still compiling.
HEARTBEAT_SECONDS = 15.0


def _serve(tasks, replies, parent_pid: int, prepare) -> None:
    """The solver process: get the kernels ready, then run each task until told to stop."""
    exit_with_parent(parent_pid)
    if prepare is None:
        # numba loads (and compiles) here, in the solver process only
        from pipeline.maps.warmup import warm_up as prepare

    began = time.perf_counter()
    try:
        prepare(lambda line: replies.put(("note", line)))
    except Exception as exc:  # the main process runs the overlay itself and meets the error there
        replies.put(("unavailable", f"{type(exc).__name__}: {exc}"))
        return
    replies.put(("ready", time.perf_counter() - began))
    while True:
        task = tasks.get()
        if task is None:
            return
        function, args, kwargs = task
        try:
            result = function(*args, **kwargs)
        except Exception as exc:
            replies.put(("failed", f"{type(exc).__name__}: {exc}"))
        else:
            replies.put(("result", result))


class SolverProcess:
    """A process that gets the solver's kernels ready and runs the overlay's computations.

    Parameters
    ----------
    on_note : callable, optional
        Called, while a caller of :meth:`result` waits, with each line of progress of the
        solver process (with ``kernel_notes``: each kernel group begun and ready), a heartbeat
        every :data:`HEARTBEAT_SECONDS`, and why a task is computed here after all.
    kernel_notes : bool
        Pass on the kernel groups' progress (worth reading when they compile, not when they load).
    prepare : callable, optional
        What the solver process does first, called with a function that reports a line of
        progress (picklable; default :func:`pipeline.maps.warmup.warm_up`).

    Examples
    --------
    >>> solver = SolverProcess()  # doctest: +SKIP
    >>> solver.submit(overlay_layers, trial_table)  # doctest: +SKIP
    >>> points, panels = solver.result()  # doctest: +SKIP
    >>> solver.close()  # doctest: +SKIP
    """

    def __init__(
        self,
        *,
        on_note: Callable[[str], None] | None = None,
        kernel_notes: bool = True,
        prepare: Callable[[Callable[[str], None]], Any] | None = None,
    ):
        # forkserver, as the trials' pool: no fork of a process that may run threads
        context = multiprocessing.get_context("forkserver")
        self._tasks = context.Queue()
        self._replies = context.Queue()
        self._on_note = on_note or (lambda line: None)
        self._kernel_notes = kernel_notes
        self._started = time.monotonic()
        self._ready: float | None = None
        self._task: tuple | None = None
        self._closed = False
        self._process = context.Process(
            target=_serve,
            args=(self._tasks, self._replies, os.getpid(), prepare),
            name="groundrun-solver",
            daemon=True,
        )
        self._process.start()

    @property
    def ready_seconds(self) -> float | None:
        """Seconds the kernels took to get ready (None while they are not, as far as has been read)."""
        return self._ready

    def submit(self, function: Callable, *args: Any, **kwargs: Any) -> None:
        """Queue ``function(*args, **kwargs)`` (picklable) behind the kernels; one task at a time."""
        if self._task is not None:
            raise RuntimeError(
                "the solver process runs one task at a time; collect its result first"
            )
        self._task = (function, args, kwargs)
        self._tasks.put(self._task)

    def result(self) -> Any:
        """The submitted task's result: from the solver process, or computed here if it could not."""
        if self._task is None:
            raise RuntimeError("no task submitted")
        function, args, kwargs = self._task
        self._task = None
        reply = self._wait_for("result")
        if reply is None:
            return function(*args, **kwargs)
        return reply

    def _wait_for(self, wanted: str):
        heartbeat = time.monotonic() + HEARTBEAT_SECONDS
        while True:
            try:
                kind, value = self._replies.get(timeout=0.5)
            except queue.Empty:
                if not self._process.is_alive():
                    self._on_note("the solver process ended; computing here")
                    return None
                if time.monotonic() >= heartbeat:
                    heartbeat += HEARTBEAT_SECONDS
                    waited = time.monotonic() - self._started
                    state = "computing" if self._ready is not None else "compiling"
                    self._on_note(f"still {state} ({waited:.0f} s since the run began)")
                continue
            if kind == "note":
                if self._kernel_notes:
                    self._on_note(value)
            elif kind == "ready":
                self._ready = float(value)
            elif kind in ("unavailable", "failed"):
                self._on_note(f"{value}; computing here")
                return None
            elif kind == wanted:
                return value

    def close(self) -> None:
        """Stop the solver process (at once, also while it compiles: numba writes its cache atomically)."""
        if self._closed:
            return
        self._closed = True
        if self._process.is_alive():
            self._process.terminate()
        self._process.join()
        for channel in (self._tasks, self._replies):
            # nothing left to deliver: a task never read must not hold this process
            channel.cancel_join_thread()
            channel.close()

    def __enter__(self) -> SolverProcess:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
