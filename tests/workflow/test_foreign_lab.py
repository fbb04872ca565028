"""Trials written by a tool the project did not write, described only by lab.json, run by the pipeline.

The files come from ``tests/workflow/foreign_lab.py`` (independent writers, its own cameras,
clocks and sensor frames); only the birds' motion and truth come from ``pipeline.synth``.
The bar is the project's own: k̂, ψ, GR within 2 %, α0 and φ0 within 0.5° at 0.5 px and 2 mN noise.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.settings import load_settings
from pipeline.synth.trials import SynthOptions, build_trial, trial_rngs
from tests.workflow import foreign_lab

SETTINGS = load_settings()
N_TRIALS = 3


@pytest.fixture(scope="module")
def foreign_trials(tmp_path_factory):
    root = tmp_path_factory.mktemp("foreign") / "trials"
    folders, truths = [], {}
    rngs = trial_rngs(41, N_TRIALS)
    for i, rng in enumerate(rngs):
        trial = build_trial(
            rng, trial_id=f"F{i + 1}", animal_id="F1", options=SynthOptions(), settings=SETTINGS
        )
        folder = root / f"run_{i + 1:02d}"
        truths[f"run_{i + 1:02d}"] = foreign_lab.write_foreign_trial(
            trial, folder, rng=np.random.default_rng(100 + i)
        )
        foreign_lab.write_trial_json(folder, f"run_{i + 1:02d}", trial.truth["model"]["mass_kg"])
        folders.append(folder)
    foreign_lab.write_lab(root, truths["run_01"])
    return root, folders, truths


def _validate(folder):
    from pipeline.workflow.load import validation_findings

    report = validation_findings(folder, SETTINGS)
    return [str(p) for p in report.problems], [str(w) for w in report.warnings]


@pytest.mark.slow
def test_foreign_trials_described_by_lab_json_meet_the_projects_accuracy(foreign_trials):
    from pipeline.workflow.batch import process_trials

    _root, folders, truths = foreign_trials
    result = process_trials(folders, settings=SETTINGS, progress=False)
    assert result.failed.empty, result.failed.to_dict("records")
    assert bool(result.trials["accepted"].all()), result.trials["reject_reasons"].tolist()
    assert not result.trials["warnings"].fillna("").str.len().any(), result.trials[
        "warnings"
    ].tolist()
    for trial_id, truth in truths.items():
        steps = result.steps[result.steps.trial_id == trial_id].sort_values("step")
        row = result.trials[result.trials.trial_id == trial_id].iloc[0]
        for (_, step), stance in zip(steps.iterrows(), truth["stances"]):
            for key in ("k_hat", "psi", "gr"):
                assert abs(step[key] - stance[key]) <= 0.02 * abs(stance[key]), (
                    trial_id,
                    key,
                    step[key],
                    stance[key],
                )
        for key in ("alpha0_deg", "phi0_deg"):
            assert abs(row[key] - truth["trial"][key]) <= 0.5, (
                trial_id,
                key,
                row[key],
                truth["trial"][key],
            )


def _edited(foreign_trials, tmp_path, edit):
    import shutil

    root, folders, _ = foreign_trials
    copy = tmp_path / "trials"
    shutil.copytree(root, copy)
    lab = json.loads((copy / "lab.json").read_text())
    edit(lab["defaults"])
    (copy / "lab.json").write_text(json.dumps(lab))
    return copy / folders[0].name


def test_the_foreign_description_validates_cleanly(foreign_trials):
    _root, folders, _ = foreign_trials
    assert _validate(folders[0]) == ([], [])


def test_plates_said_to_start_together_against_their_absolute_clocks_are_refused(
    foreign_trials, tmp_path
):
    def edit(d):
        d["forces"]["recordings"]["plate2"]["alignment"] = {"method": "start"}

    problems, _ = _validate(_edited(foreign_trials, tmp_path, edit))
    assert any("forces.recordings.plate2.alignment" in p and "+23.000 ms" in p for p in problems), (
        problems
    )


def test_a_run_towards_minus_x_described_as_plus_x_is_refused(foreign_trials, tmp_path):
    problems, _ = _validate(
        _edited(foreign_trials, tmp_path, lambda d: d.update(direction_of_travel="+x"))
    )
    assert any("key 'direction_of_travel'" in p for p in problems), problems


def test_a_wrong_body_mass_is_warned_with_the_mass_the_forces_suggest(foreign_trials, tmp_path):
    folder = _edited(foreign_trials, tmp_path, lambda d: None)
    spec = json.loads((folder / "trial.json").read_text())
    spec["body_mass_kg"] = 0.5
    (folder / "trial.json").write_text(json.dumps(spec))
    problems, warnings = _validate(folder)
    assert any(
        "mean vertical ground reaction" in w and "key 'body_mass_kg'" in w
        for w in problems + warnings
    ), (problems, warnings)
