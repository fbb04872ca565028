"""``pipeline.workflow.batch``: check figures drawn in the batch's workers; calls whose worker died run again, or fail."""

from __future__ import annotations

import contextlib
import functools
import os
import random
import shutil
import signal
import sys
import threading
from pathlib import Path

import pandas as pd
import pytest

from pipeline.scan.engine import open_backend
from pipeline.settings import load_settings
from pipeline.workflow import batch
from pipeline.workflow.batch import process_trials
from pipeline.workflow.figures import trial_check_figure, write_figures
from tests.workflow import dying_calls

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"


def _copies(tmp_path, count):
    trials = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))[:count]
    for trial in trials:
        shutil.copytree(trial, tmp_path / trial.name)
    return [tmp_path / t.name for t in trials]


def test_trials_whose_pool_worker_was_killed_are_run_again_to_the_same_results(tmp_path, monkeypatch):  # fmt: skip
    trials = _copies(tmp_path, 2)
    settings = load_settings()
    undisturbed = process_trials(trials, settings=settings, progress=False)
    killer = functools.partial(
        dying_calls.process_one_killed_once, victim=trials[1].name, marker=str(tmp_path / "killed")
    )
    monkeypatch.setattr(batch, "process_one", killer)
    disturbed = process_trials(trials, settings=settings, backend="pool", workers=2, progress=False)
    assert (tmp_path / "killed").exists()  # a worker really died, breaking the pool
    assert disturbed.failed.empty
    pd.testing.assert_frame_equal(disturbed.trials, undisturbed.trials)
    pd.testing.assert_frame_equal(disturbed.steps, undisturbed.steps)


def _outcomes_with_dying_calls(runner, tmp_path, *, max_retries=1):
    options = {"poison": (2,), "killed_once": (4,), "marker_dir": str(tmp_path)}
    calls = [((i,), options) for i in range(7)]
    return batch.run_tasks(runner, dying_calls.square, calls, max_retries=max_retries)


def _expect_only_the_poison_call_failed(outcomes, *, deaths):
    assert [o for i, o in enumerate(outcomes) if i != 2] == [("ok", i * i) for i in range(7) if i != 2]  # fmt: skip
    status, error = outcomes[2]
    assert status == "failed" and "\n" not in error
    assert error.startswith(f"the worker process processing it died {deaths} times (")


def test_a_call_that_breaks_every_pool_fails_alone_and_the_others_are_run_again(tmp_path):
    with open_backend("pool", workers=2) as runner:
        outcomes = _outcomes_with_dying_calls(runner, tmp_path, max_retries=1)
    assert (tmp_path / "killed-4").exists()
    _expect_only_the_poison_call_failed(outcomes, deaths=2)


@pytest.mark.cluster
def test_on_a_local_cluster_a_poison_call_fails_and_a_killed_one_is_run_again(tmp_path):
    pytest.importorskip("distributed")
    with open_backend("dask", workers=2) as runner:
        outcomes = _outcomes_with_dying_calls(runner, tmp_path, max_retries=1)
    assert (tmp_path / "killed-4").exists()
    _expect_only_the_poison_call_failed(outcomes, deaths=2)


def _worker_processes() -> list[int]:
    # this process's children that a LocalCluster's nannies spawned
    me, found = os.getpid(), []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            command = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if int(stat[stat.rindex(")") + 2 :].split()[1]) == me and b"spawn_main" in command:
            found.append(int(entry.name))
    return found


def _in_thread(work, timeout_s):
    # the work's result, or a failure when it has not ended after timeout_s (it waits for ever)
    result = {}
    thread = threading.Thread(target=lambda: result.update(value=work()), daemon=True)
    thread.start()
    thread.join(timeout_s)
    assert not thread.is_alive(), f"still waiting after {timeout_s} s"
    return result["value"]


@pytest.mark.cluster
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_local_cluster_whose_workers_are_killed_again_and_again_finishes_every_call(tmp_path):
    # Kills every 0.3-1.5 s, starting workers included: with Dask's defaults the
    # cluster soon closes the nannies of workers that stay away and waits for ever.
    pytest.importorskip("distributed")
    rng = random.Random(0)
    stop, kills = threading.Event(), []

    def kill():
        while len(kills) < 20 and not stop.wait(rng.uniform(0.3, 1.5)):
            if workers := _worker_processes():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(rng.choice(workers), signal.SIGKILL)
                    kills.append(1)

    calls = [((i,), {"sleep_s": 0.5}) for i in range(30)]
    with open_backend("dask", workers=2) as runner:
        killer = threading.Thread(target=kill, daemon=True)
        killer.start()
        try:
            outcomes = _in_thread(
                lambda: batch.run_tasks(runner, dying_calls.square, calls, max_retries=100), 180
            )
        finally:
            stop.set()
            killer.join()
    assert len(kills) >= 10
    assert outcomes == [("ok", i * i) for i in range(30)]


@pytest.mark.cluster
def test_a_call_whose_result_is_lost_while_fetched_and_whose_rerun_is_killed_is_run_again(tmp_path):  # fmt: skip
    # Dask's ClientExecutor left this call's future pending for ever: the fetch raised
    # KilledWorker inside the coroutine that should have completed it.
    pytest.importorskip("distributed")
    calls = [((i,), {"marker_dir": str(tmp_path)}) for i in range(2)]
    with open_backend("dask", workers=1) as runner:
        outcomes = _in_thread(
            lambda: batch.run_tasks(runner, dying_calls.lost_while_fetched, calls, max_retries=2),
            120,
        )
    assert outcomes == [("ok", 0), ("ok", 1)]
    assert [(tmp_path / f"fetched-{i}-runs").read_text() for i in range(2)] == ["..."] * 2


@pytest.mark.cluster
def test_a_call_that_the_scheduler_forgot_is_run_again(tmp_path):
    pytest.importorskip("distributed")
    with open_backend("dask", workers=1, stall_seconds=2) as runner:
        options = {"marker_dir": str(tmp_path), "client_id": runner.client.id}
        calls = [((i,), options) for i in range(3)]
        outcomes = _in_thread(
            lambda: batch.run_tasks(runner, dying_calls.forgotten_once, calls, max_retries=1),
            120,
        )
        assert runner.executor.n_lost == 3
    assert outcomes == [("ok", i * i) for i in range(3)]


@pytest.mark.cluster
def test_a_local_cluster_left_without_workers_is_started_again(tmp_path):
    pytest.importorskip("distributed")
    calls = [((i,), {"sleep_s": 0.3}) for i in range(8)]
    with open_backend("dask", workers=1) as runner:
        cluster = runner.client.cluster

        def scale_down_after_the_first(index):
            if index == 0:  # its nanny closes too: nothing restarts this worker
                cluster.scale(0)

        outcomes = _in_thread(
            lambda: batch.run_tasks(
                runner, dying_calls.square, calls, max_retries=1, no_worker_seconds=3,
                on_outcome=scale_down_after_the_first,
            ),
            240,
        )  # fmt: skip
    assert outcomes == [("ok", i * i) for i in range(8)]


@pytest.mark.cluster
def test_calls_left_on_a_cluster_without_workers_fail_with_one_line_each(tmp_path):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    )
    try:
        calls = [((i,), {"sleep_s": 0.3}) for i in range(8)]
        with open_backend("dask", scheduler=cluster.scheduler_address) as runner:

            def scale_down_after_the_first(index):
                if index == 0:
                    cluster.scale(0)

            outcomes = _in_thread(
                lambda: batch.run_tasks(
                    runner, dying_calls.square, calls, max_retries=1, no_worker_seconds=3,
                    on_outcome=scale_down_after_the_first,
                ),
                120,
            )  # fmt: skip
    finally:
        cluster.close()
    assert outcomes[0] == ("ok", 0)
    failed = [error for status, error in outcomes if status == "failed"]
    assert failed and all(
        e.startswith("not processed: no dask worker for 3 s on dask scheduler tcp://") for e in failed
    )  # fmt: skip


def test_worker_drawn_check_figure_is_the_one_drawn_from_the_batch_tables(tmp_path):
    trial_dirs = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))[:2]
    settings = load_settings()
    drawn = process_trials(trial_dirs, settings=settings, backend="pool", workers=2, progress=False, check_figures=True)  # fmt: skip
    assert set(drawn.check_figures) == set(drawn.trials["trial_id"])
    gravity = float(settings["com"]["gravity_m_s2"])
    for trial in drawn.trials.itertuples(index=False):
        row = pd.Series(trial._asdict())
        steps = drawn.steps[drawn.steps["trial_id"] == row["trial_id"]]
        path = trial_check_figure(row, steps, drawn.series[row["trial_id"]], tmp_path / "main.png", gravity_m_s2=gravity)  # fmt: skip
        assert drawn.check_figures[row["trial_id"]] == path.read_bytes()
    # write_figures writes the worker's PNG as it is
    written = write_figures(drawn, tmp_path / "figures", gravity_m_s2=gravity)
    first = drawn.trials["trial_id"].iloc[0]
    mine = next(p for p in written if p.stem == first)
    assert mine.read_bytes() == drawn.check_figures[first]


def test_without_check_figures_the_workers_draw_nothing():
    trial_dirs = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))[:1]
    result = process_trials(trial_dirs, settings=load_settings(), backend="serial", progress=False)
    assert result.check_figures == {} and len(result.trials) == 1
