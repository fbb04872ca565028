"""The overlay's solver in a process of its own, started before the trials.

The overlay (:mod:`pipeline.workflow.overlay`) runs numba kernels: compiled on the first
run after an installation (and after each change of the solver's source), loaded from
numba's on-disk cache after that. ``groundrun run`` spends its first seconds processing
trials and computing statistics, none of which needs the solver. :class:`SolverProcess`
is started as the run begins: it compiles or loads the kernels
(:func:`pipeline.maps.warmup.warm_up`: the groups of :data:`SOLVER_GROUPS`, in order) while
the trials are processed, then runs the task it is given (the overlay's computation, which may hand
results over as it goes: a task that is a generator sends each value it yields).

The process and its caller share a :class:`SharedWork`: which kernel groups are ready, a
lock per kernel group under which it is compiled (so that no group is ever compiled twice
at once) and a counter from which both take jobs in turn, so that the caller, once its own
work is done, can compile half of the search ("paper") and the margins' kernels while the
solver process compiles the other half ("roots"), and then share the margins'
continuations with it (:mod:`pipeline.workflow.background_overlay`).

The results are those of the same calls in the main process (same code, same inputs). A
task that fails in the solver process, or a solver process that dies, is run again in the
main process, so that its error (a :class:`pipeline.errors.DataError` naming a file) is
raised there as it would be without the solver process.
"""

from __future__ import annotations

import collections
import inspect
import multiprocessing
import os
import queue
import time
from collections.abc import Callable, Iterator
from typing import Any

from pipeline.scan.lifeline import exit_with_parent

#: How often (seconds) a caller waiting for a result hears that the solver is still compiling.
HEARTBEAT_SECONDS = 15.0
#: The kernel groups the solver process gets ready before its task, in order
#: (:data:`pipeline.maps.warmup.KERNELS`). Its caller may get "paper" ready meanwhile
#: (:meth:`SharedWork.prepare`); the solver process then waits for it and loads it.
SOLVER_GROUPS = ("map", "roots", "paper", "search")
#: Every kernel group :class:`SharedWork` knows about.
GROUPS = ("map", "roots", "paper", "search", "continuation")

#: In the solver process: the :class:`SharedWork` it was started with (None elsewhere).
_SHARED: SharedWork | None = None
#: In the solver process: where its replies go (None elsewhere).
_REPLIES = None


class SolverUnavailable(Exception):
    """The solver process cannot deliver (it ended, or its task or its kernels failed)."""


class SharedWork:
    """What the solver process and its caller share: ready kernel groups, compile locks, a job counter.

    Made by :class:`SolverProcess` (process-shared objects are handed over when the
    process starts, never through its queues). In the solver process a task reaches it
    through :func:`shared_work`.
    """

    def __init__(self, context):
        self._ready = {name: context.Event() for name in GROUPS}
        self._compiling = {name: context.Lock() for name in GROUPS}
        self._next_job = context.Value("q", 0)

    def is_ready(self, group: str) -> bool:
        """Whether ``group``'s kernels are compiled (in numba's cache) by one of the two processes."""
        return self._ready[group].is_set()

    def mark_ready(self, group: str) -> None:
        """Say that ``group``'s kernels are in the cache now."""
        self._ready[group].set()

    def prepare(
        self,
        group: str,
        report: Callable[[str], None] | None = None,
        *,
        keep_waiting: Callable[[], bool] = lambda: True,
        get_ready: Callable[[Callable[[str], None] | None], Any] | None = None,
        wait: bool = True,
    ) -> bool:
        """Compile ``group`` here, or load it when the other process has compiled it.

        Only one process at a time holds a group's lock, so the second one loads what
        the first compiled (numba's cache), saying nothing.

        Parameters
        ----------
        group : str
            One of :data:`GROUPS`.
        report : callable, optional
            Called with each line of progress while the group compiles here.
        keep_waiting : callable
            Called while the lock is held elsewhere (False: go on without it, e.g. when
            the holder has died).
        get_ready : callable, optional
            ``get_ready(report)`` does the work (default:
            :func:`pipeline.maps.warmup.warm_up` of ``group``).
        wait : bool
            False: when the other process holds the lock (it compiles ``group`` now),
            return at once without it.

        Returns
        -------
        bool
            Whether ``group`` was got ready here (False only with ``wait=False``).
        """
        if get_ready is None:
            from pipeline.maps.warmup import warm_up

            def get_ready(report):
                warm_up(report, groups=(group,))

        lock = self._compiling[group]
        held = lock.acquire(block=False)
        if not held and not wait:
            return False
        while not held:
            held = lock.acquire(timeout=0.5)
            if not held and not keep_waiting():
                break
        try:
            get_ready(report if not self.is_ready(group) else None)
            self.mark_ready(group)
        finally:
            if held:
                lock.release()
        return True

    def take_job(self) -> int:
        """The next job's index (0, 1, ...; each index is given to one process only)."""
        with self._next_job.get_lock():
            index = self._next_job.value
            self._next_job.value = index + 1
        return index


def shared_work() -> SharedWork | None:
    """The :class:`SharedWork` of the solver process this task runs in (None outside one)."""
    return _SHARED


def note(line: str) -> None:
    """From a task in the solver process: a line of progress for its caller (nothing elsewhere)."""
    if _REPLIES is not None:
        _REPLIES.put(("note", line))


def _prepare_solver_groups(report: Callable[[str], None]) -> None:
    for group in SOLVER_GROUPS:
        # under the group's lock: a group the caller compiles now is waited for, then loaded
        _SHARED.prepare(group, report)


def _serve(tasks, replies, parent_pid: int, prepare, shared: SharedWork) -> None:
    """The solver process: get the kernels ready, then run each task until told to stop."""
    global _SHARED, _REPLIES
    exit_with_parent(parent_pid)
    _SHARED, _REPLIES = shared, replies
    began = time.perf_counter()
    try:
        # numba loads (and compiles) here first
        (prepare or _prepare_solver_groups)(note)
    except Exception as exc:  # the main process runs the overlay itself and meets the error there
        replies.put(("unavailable", f"{type(exc).__name__}: {exc}"))
        return
    for group in SOLVER_GROUPS:
        shared.mark_ready(group)
    replies.put(("ready", time.perf_counter() - began))
    while True:
        task = tasks.get()
        if task is None:
            return
        function, args, kwargs = task
        try:
            result = function(*args, **kwargs)
            if inspect.isgenerator(result):
                while True:
                    try:
                        replies.put(("partial", next(result)))
                    except StopIteration as stop:
                        result = stop.value
                        break
        except Exception as exc:
            replies.put(("failed", f"{type(exc).__name__}: {exc}"))
        else:
            replies.put(("result", result))


class SolverProcess:
    """A process that gets the solver's kernels ready and runs the overlay's computations.

    Parameters
    ----------
    on_note : callable, optional
        Called, while a caller waits on the solver process, with each line of progress of
        the solver process (with ``kernel_notes``: each kernel group begun and ready), a
        heartbeat every :data:`HEARTBEAT_SECONDS`, and why a task is computed here after all.
    kernel_notes : bool
        Pass on the kernel groups' progress (worth reading when they compile, not when they load).
    prepare : callable, optional
        What the solver process does first, called with a function that reports a line of
        progress (picklable; default: :func:`pipeline.maps.warmup.warm_up` of
        :data:`SOLVER_GROUPS`, each marked ready in :attr:`shared` as it is).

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
        self.on_note = on_note or (lambda line: None)
        self.kernel_notes = kernel_notes
        self._started = time.monotonic()
        self._heartbeat = self._started + HEARTBEAT_SECONDS
        self._ready: float | None = None
        self._task: tuple | None = None
        self._partials: collections.deque = collections.deque()
        self._final: tuple | None = None
        self._unavailable: str | None = None
        self._closed = False
        self.shared = SharedWork(context)
        self._process = context.Process(
            target=_serve,
            args=(self._tasks, self._replies, os.getpid(), prepare, self.shared),
            name="groundrun-solver",
            daemon=True,
        )
        self._process.start()

    @property
    def ready_seconds(self) -> float | None:
        """Seconds the kernels took to get ready (None while they are not, as far as has been read)."""
        return self._ready

    def is_alive(self) -> bool:
        """Whether the solver process is still running."""
        return self._process.is_alive()

    def submit(self, function: Callable, *args: Any, **kwargs: Any) -> None:
        """Queue ``function(*args, **kwargs)`` (picklable) behind the kernels; one task at a time.

        A generator function's yielded values are handed over one by one
        (:meth:`partials`), its return value is the :meth:`result` (which also ends the task).
        """
        if self._task is not None:
            raise RuntimeError(
                "the solver process runs one task at a time; collect its result first"
            )
        self._task = (function, args, kwargs)
        self._final = None
        self._partials.clear()
        self._tasks.put(self._task)

    def result(self) -> Any:
        """The submitted task's result: from the solver process, or computed here if it could not.

        Values the task yielded and nobody read are dropped.
        """
        if self._task is None:
            raise RuntimeError("no task submitted")
        function, args, kwargs = self._task
        self._task = None
        try:
            while self._final is None:
                self._read(block=True)
        except SolverUnavailable as why:
            self.on_note(f"{why}; computing here")
            value = function(*args, **kwargs)
            if inspect.isgenerator(value):
                value = _exhaust(value)
            return value
        finally:
            self._partials.clear()
        return self._final[1]

    def partials(self, *, block: bool = True) -> Iterator[Any]:
        """The values the task has yielded so far, in order (``block``: and until it returns).

        Raises
        ------
        SolverUnavailable
            When the solver process ended, or the task or the kernels failed there.
        """
        while True:
            while self._partials:
                yield self._partials.popleft()
            if self._final is not None:
                return
            if not self._read(block=block) and not block:
                return

    def poll(self) -> None:
        """Read what the solver process has said so far, without waiting (notes, heartbeat, values).

        Raises
        ------
        SolverUnavailable
            When the solver process cannot deliver any more.
        """
        while self._read(block=False):
            pass

    def wait_until(self, condition: Callable[[], bool]) -> None:
        """Read the solver process's notes until ``condition()`` holds (values yielded meanwhile are kept).

        Raises
        ------
        SolverUnavailable
            When the solver process cannot deliver any more.
        """
        while not condition():
            self._read(block=True)

    def _read(self, *, block: bool) -> bool:
        """Read one reply (waiting up to half a second if ``block``); whether there was one."""
        if self._unavailable is not None:
            raise SolverUnavailable(self._unavailable)
        try:
            kind, value = self._replies.get(timeout=0.5) if block else self._replies.get_nowait()
        except queue.Empty:
            if not self._process.is_alive():
                # the last replies may still be on their way through the pipe
                try:
                    kind, value = self._replies.get(timeout=0.5)
                except queue.Empty:
                    self._unavailable = "the solver process ended"
                    raise SolverUnavailable(self._unavailable) from None
            else:
                if block and time.monotonic() >= self._heartbeat:
                    self._heartbeat = time.monotonic() + HEARTBEAT_SECONDS
                    waited = time.monotonic() - self._started
                    state = "computing" if self._ready is not None else "compiling"
                    self.on_note(f"still {state} ({waited:.0f} s since the run began)")
                return False
        if kind == "note":
            if self.kernel_notes:
                self.on_note(value)
        elif kind == "ready":
            self._ready = float(value)
        elif kind in ("unavailable", "failed"):
            self._unavailable = value
            raise SolverUnavailable(value)
        elif kind == "partial":
            self._partials.append(value)
        elif kind == "result":
            self._final = (kind, value)
        return True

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


def _exhaust(generator) -> Any:
    while True:
        try:
            next(generator)
        except StopIteration as stop:
            return stop.value
