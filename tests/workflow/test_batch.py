"""``pipeline.workflow.batch``: check figures drawn in the batch's workers; a trial whose worker died is a failed trial."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import shutil
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pandas as pd

from pipeline.settings import load_settings
from pipeline.workflow import batch
from pipeline.workflow.batch import process_trials
from pipeline.workflow.figures import trial_check_figure, write_figures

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
