"""A batch of trials: a trial whose worker process died is a failed trial, and the batch goes on."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import shutil
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from pipeline.settings import load_settings
from pipeline.workflow import batch

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"


class _DyingWorkers(cf.Executor):
    """Runs the first trial in this process; the worker of every other trial dies."""

    def __init__(self):
        self.submitted = 0

    def submit(self, fn, /, *args, **kwargs):
        self.submitted += 1
        future = cf.Future()
        if self.submitted == 1:
            future.set_result(fn(*args, **kwargs))
        else:
            future.set_exception(BrokenProcessPool("a worker was killed"))
        return future


def test_a_trial_whose_worker_died_is_failed_and_the_others_are_kept(tmp_path, monkeypatch):
    trials = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))[:2]
    for trial in trials:
        shutil.copytree(trial, tmp_path / trial.name)
    executor = _DyingWorkers()
    monkeypatch.setattr(batch, "open_backend", lambda *a, **k: contextlib.nullcontext(executor))
    result = batch.process_trials(
        [tmp_path / t.name for t in trials], settings=load_settings(), progress=False
    )
    assert len(result.trials) == 1
    assert list(result.failed.trial_dir) == [str(tmp_path / trials[1].name)]
    error = result.failed.error.iloc[0]
    assert error.startswith("the worker process processing it died (BrokenProcessPool")
    assert "\n" not in error
