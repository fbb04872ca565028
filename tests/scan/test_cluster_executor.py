"""The Dask executor's futures, on a stand-in client (the real cluster: test_cluster.py, tests/workflow/test_batch.py)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from pipeline.scan import cluster
from pipeline.scan.cluster import DaskExecutor, TaskLost
from pipeline.scan.engine import lost_its_worker


class Task:
    """A ``distributed.Future`` stand-in: its status, and what fetching its result does."""

    def __init__(self, key):
        self.key = key
        self.status = "pending"
        self.fetch = lambda: "value"
        self.error = None
        self.cancelled = False

    def result(self, timeout=None):
        return self.fetch()

    def exception(self, timeout=None):
        return self.error

    def cancel(self):
        self.cancelled = True


class Client:
    """Hands out :class:`Task` s; ``states`` is what the scheduler says of each key."""

    def __init__(self):
        self.tasks, self.states = [], {}

    def submit(self, fn, *args, pure=True, **kwargs):
        assert pure is False  # every call runs, also two alike
        self.tasks.append(Task(f"task-{len(self.tasks)}"))
        return self.tasks[-1]

    def run_on_scheduler(self, function, **kwargs):
        scheduler = SimpleNamespace(
            tasks={k: SimpleNamespace(state=s) for k, s in self.states.items()}
        )
        return function(scheduler, **kwargs)

    def cancel(self, tasks):
        for task in tasks:
            task.cancel()


def test_a_finished_task_whose_fetch_raises_killed_worker_ends_with_it():
    # the result's worker died while it was fetched, and so did the worker of its run again
    killed_worker = pytest.importorskip("distributed.scheduler").KilledWorker
    client = Client()
    executor = DaskExecutor(client)
    future = executor.submit(print)
    task = client.tasks[0]
    assert executor.wait([future], timeout=0.1) == set()

    def fetch():
        raise killed_worker(task=task.key, last_worker=None, allowed_failures=0)

    task.status, task.fetch = "finished", fetch
    assert executor.wait([future], timeout=1.0) == {future}
    assert isinstance(future.exception(), killed_worker) and lost_its_worker(future.exception())


def test_finished_errored_and_cancelled_tasks_end_their_futures():
    client = Client()
    executor = DaskExecutor(client)
    futures = [executor.submit(print) for _ in range(3)]
    finished, errored, cancelled = client.tasks
    finished.status = "finished"
    errored.status, errored.error = "error", ValueError("bad input")
    cancelled.status = "cancelled"
    assert executor.wait(futures, timeout=1.0) == set(futures)
    assert futures[0].result() == "value"
    assert str(futures[1].exception()) == "bad input"
    assert isinstance(futures[2].exception(), TaskLost)


def test_a_fetch_that_times_out_is_tried_again_later():
    client = Client()
    executor = DaskExecutor(client)
    future = executor.submit(print)
    task = client.tasks[0]

    def too_slow():
        raise TimeoutError

    task.status, task.fetch = "finished", too_slow
    assert executor.wait([future], timeout=0.1) == set()
    task.fetch = lambda: "value"
    assert executor.wait([future], timeout=1.0) == {future} and future.result() == "value"


@pytest.mark.parametrize("state", ["erred", "memory", "released", None])
def test_a_task_the_scheduler_holds_still_ends_as_lost_once_it_stalled(monkeypatch, state):
    monkeypatch.setattr(cluster, "_WATCH_SECONDS", 0.0)
    client = Client()
    executor = DaskExecutor(client, stall_seconds=1.0)
    stalled, running = executor.submit(print), executor.submit(print)
    if state is not None:  # None: the scheduler does not know the key
        client.states[client.tasks[0].key] = state
    client.states[client.tasks[1].key] = "processing"
    assert executor.wait([stalled, running], timeout=0.05) == set()
    assert executor.wait([stalled, running], timeout=5.0) == {stalled}
    assert isinstance(stalled.exception(), TaskLost) and lost_its_worker(stalled.exception())
    assert client.tasks[0].cancelled and not client.tasks[1].cancelled
    assert executor.n_lost == 1


def test_a_task_that_moves_on_again_is_not_lost(monkeypatch):
    monkeypatch.setattr(cluster, "_WATCH_SECONDS", 0.0)
    client = Client()
    executor = DaskExecutor(client, stall_seconds=2.0)
    future = executor.submit(print)
    key = client.tasks[0].key
    for state in ["released", "waiting", "released", "queued", "released"]:
        client.states[key] = state  # never still for stall_seconds on end
        assert executor.wait([future], timeout=0.2) == set()
    assert executor.n_lost == 0


def test_a_future_cancelled_by_the_caller_cancels_its_task():
    client = Client()
    executor = DaskExecutor(client)
    future = executor.submit(print)
    future.cancel()
    client.tasks[0].status = "finished"
    assert executor.wait([future], timeout=0.1) == {future}
    assert client.tasks[0].cancelled


def test_shutdown_cancels_the_unsettled_tasks_and_refuses_new_ones():
    client = Client()
    executor = DaskExecutor(client)
    future = executor.submit(print)
    executor.shutdown(wait=True, cancel_futures=True)
    assert future.cancelled() and client.tasks[0].cancelled
    with pytest.raises(RuntimeError, match="after shutdown"):
        executor.submit(print)
