"""A :class:`concurrent.futures.Executor` on a Dask client whose every future ends, whatever the cluster does.

Dask's own ``client.get_executor()`` (``distributed.cfexecutor.ClientExecutor``) hands
each task's outcome to its ``concurrent.futures`` future from a coroutine that fetches
the result and then sets it. When the worker holding a finished result dies while the
result is fetched, the client has the task computed again; when that run's worker dies
too (``KilledWorker``), the fetch raises inside the coroutine, the coroutine ends with
the error in the event loop's log, and the future it should have completed stays
pending for ever, on live workers with nothing left to run.

:class:`DaskExecutor` instead settles its futures in the caller's thread, in
:meth:`DaskExecutor.wait`, from each Dask future's status: ``finished`` (its result,
or the exception its fetch raised), ``error`` (the task's exception) or ``cancelled``
(:class:`TaskLost`). A Dask future is released as soon as its outcome is known, so
that the cluster forgets the task and its worker frees the result. And as a defence
in depth it watches the scheduler: a task that the scheduler holds in no state that
can still move on (not waiting, queued, processing or waiting for a worker) for
``stall_seconds`` while its future is not settled -- a task the scheduler forgot, or
whose end never reached the client -- ends as :class:`TaskLost`, which the callers
run again like a task whose worker died.
"""

from __future__ import annotations

import asyncio
import concurrent.futures as cf
import contextlib
import time
from collections.abc import Iterable
from typing import Any

#: A task unsettled for this long (s) while the scheduler holds it in no state that can
#: still move on is lost (:class:`TaskLost`): far above the milliseconds a task's end
#: takes to reach the client, even on a loaded machine.
STALL_SECONDS = 30.0

#: Scheduler task states that move on by themselves (the others: memory, erred,
#: released, forgotten, or a key the scheduler does not know).
MOVING_STATES = frozenset({"waiting", "queued", "no-worker", "processing"})

#: How often (s) :meth:`DaskExecutor.wait` asks the scheduler for its unsettled tasks' states.
_WATCH_SECONDS = 5.0

#: How long (s) fetching a finished task's result may take before it is tried again at the
#: next wait: a fetch whose worker died waits for the task to be computed again, which
#: must not hold up the caller's other work and watchdogs for long.
_FETCH_SECONDS = 30.0

#: How often (s) :meth:`DaskExecutor.wait` looks at its futures' statuses.
_POLL_SECONDS = 0.05


class TaskLost(Exception):
    """A task that the cluster lost: cancelled by the scheduler, or held by it in no state that moves on."""


class DaskExecutor(cf.Executor):
    """Submit calls to a ``distributed.Client``; :meth:`wait` settles their futures.

    Parameters
    ----------
    client : distributed.Client
    stall_seconds : float
        How long (s) a task may sit unsettled in a scheduler state that does not move on
        before its future ends as :class:`TaskLost` (:data:`STALL_SECONDS`).

    Notes
    -----
    Its futures are settled only inside :meth:`wait` (and :meth:`settle`), called from
    one thread: ``concurrent.futures.wait`` on them alone would wait for ever.
    """

    def __init__(self, client: Any, *, stall_seconds: float = STALL_SECONDS):
        self._client = client
        self.stall_seconds = stall_seconds
        self._tasks: dict[cf.Future, Any] = {}  # until settled: future -> distributed.Future
        self._still_since: dict[Any, float] = {}  # task key -> first seen not moving on
        self._watched = time.monotonic()
        self._shutdown = False
        self.n_lost = 0  # futures ended as TaskLost

    def submit(self, fn, /, *args, **kwargs) -> cf.Future:
        """Submit ``fn(*args, **kwargs)`` (never deduplicated: ``pure=False``); a future settled by :meth:`wait`."""
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        future: cf.Future = cf.Future()
        self._tasks[future] = self._client.submit(fn, *args, pure=False, **kwargs)
        return future

    def wait(self, futures: Iterable[cf.Future], timeout: float) -> set[cf.Future]:
        """Those of ``futures`` whose outcome is known, waiting at most ``timeout`` s for the first."""
        futures = list(futures)
        deadline = time.monotonic() + timeout
        while True:
            self.settle()
            done = {f for f in futures if f.done()}
            left = deadline - time.monotonic()
            if done or left <= 0:
                return done
            time.sleep(min(_POLL_SECONDS, left))

    def settle(self) -> None:
        """Give every future whose task ended its outcome, and end the stalled ones (:class:`TaskLost`)."""
        for future, task in list(self._tasks.items()):
            status = task.status
            if future.cancelled():  # by the caller: so is its task
                self._tasks.pop(future)
                self._still_since.pop(task.key, None)
                with contextlib.suppress(Exception):
                    task.cancel()
            elif status == "finished":
                try:
                    value = task.result(timeout=_FETCH_SECONDS)
                except TimeoutError:
                    continue  # its worker died while it was fetched: computed again, looked at later
                except asyncio.CancelledError as exc:  # the scheduler forgot it meanwhile
                    self._end(future, TaskLost(f"dask cancelled task {task.key}: {exc}"))
                except Exception as exc:  # e.g. KilledWorker: the run again lost its worker too
                    self._end(future, exc)
                else:
                    self._end(future, value=value)
            elif status == "error":
                try:
                    exc = task.exception(timeout=_FETCH_SECONDS)
                except TimeoutError:
                    continue  # run again meanwhile: looked at later
                if exc is not None:  # None: its status changed meanwhile
                    self._end(future, exc)
            elif status == "cancelled":
                self._end(future, TaskLost(f"dask cancelled task {task.key}"))
        self._watch()

    def _end(self, future: cf.Future, exc: BaseException | None = None, *, value: Any = None):
        task = self._tasks.pop(future)  # released: the cluster forgets it
        self._still_since.pop(task.key, None)
        if exc is None:
            future.set_result(value)
        else:
            # without its traceback, whose frames would keep the task alive
            future.set_exception(exc.with_traceback(None))

    def _watch(self) -> None:
        # the scheduler's view of the unsettled tasks, every _WATCH_SECONDS
        now = time.monotonic()
        if now - self._watched < _WATCH_SECONDS:
            return
        self._watched = now
        if not self._tasks:
            self._still_since.clear()
            return
        keys = [task.key for task in self._tasks.values()]

        def states_of(dask_scheduler, keys):  # nested: sent by value, also to a remote scheduler
            tasks = dask_scheduler.tasks
            return {key: tasks[key].state for key in keys if key in tasks}

        try:
            states = self._client.run_on_scheduler(states_of, keys=keys)
        except Exception:  # cannot look now (a scheduler gone is the no-worker watchdog's)
            return
        for future, task in list(self._tasks.items()):
            state = states.get(task.key, "unknown to the scheduler")
            if state in MOVING_STATES:
                self._still_since.pop(task.key, None)
                continue
            since = self._still_since.setdefault(task.key, now)
            if now - since >= self.stall_seconds and not future.done():
                with contextlib.suppress(Exception):
                    task.cancel()
                self.n_lost += 1
                self._end(
                    future,
                    TaskLost(
                        f"dask task {task.key} was {state} for {now - since:.0f} s "
                        "without its outcome reaching the client"
                    ),
                )

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """No more submissions; cancel the unsettled tasks (``cancel_futures``), or with ``wait`` settle them all."""
        self._shutdown = True
        if cancel_futures or not wait:
            tasks = list(self._tasks.values())
            with contextlib.suppress(Exception):
                self._client.cancel(tasks)
            for future in list(self._tasks):
                self._tasks.pop(future)
                future.cancel()
            return
        while self._tasks:
            self.wait(list(self._tasks), timeout=_WATCH_SECONDS)
