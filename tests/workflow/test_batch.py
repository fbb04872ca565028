"""``pipeline.workflow.batch``: check figures drawn in the batch's workers."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from pipeline.settings import load_settings
from pipeline.workflow.batch import process_trials
from pipeline.workflow.figures import trial_check_figure, write_figures

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"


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
