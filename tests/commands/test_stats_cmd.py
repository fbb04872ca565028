"""``groundrun stats``: tables from a results folder; missing input is a one-line error."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline import cli
from tests.workflow.written_tables import as_written


def test_stats_command_writes_tables_from_a_results_folder(tmp_path, capsys):
    rng = np.random.default_rng(0)
    gr = rng.uniform(0.8, 2.0, 16)
    trials = pd.DataFrame(
        {
            "trial_id": [f"T{i}" for i in range(8)],
            "animal_id": ["A", "B", "C", "D"] * 2,
            "alpha0_deg": rng.normal(57, 3, 8),
            "phi_leg0_deg": rng.normal(60, 5, 8),
            "phi0_deg": rng.normal(65, 5, 8),
            "accepted": [True] * 7 + [False],
        }
    )
    steps = pd.DataFrame(
        {
            "trial_id": np.repeat(trials.trial_id.to_numpy(), 2),
            "step": [1, 2] * 8,
            "k_hat": 1.2 * gr + 3.2 + rng.normal(0, 0.1, 16),
            "psi": 0.27 * gr + 0.88,
            "gr": gr,
        }
    )
    steps["animal_id"] = np.repeat(trials.animal_id.to_numpy(), 2)
    as_written(trials, "trials").to_csv(tmp_path / "trials.csv", index=False)
    as_written(steps, "steps").to_csv(tmp_path / "steps.csv", index=False)
    assert cli.main(["stats", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "7 trials, 14 stances, 4 animals" in out
    assert (tmp_path / "stats" / "table2_regressions.md").is_file()


def test_stats_command_without_tables_fails_with_one_line(tmp_path, capsys):
    assert cli.main(["stats", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "steps.csv" in err
