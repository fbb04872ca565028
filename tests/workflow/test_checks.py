"""Plausibility checks ([checks] settings): warn, error or off, each with its measured value and threshold."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from pipeline.errors import CheckFinding, DataError
from pipeline.settings import load_settings
from pipeline.timeseries import TimeSeries
from pipeline.trial import load_trial
from pipeline.workflow.load import kinematics_problems, validation_findings
from pipeline.workflow.process import process_trial
from tests.trial.test_lab import EXAMPLE

DEFAULTS = load_settings()


def _copy(tmp_path, **changes):
    folder = tmp_path / EXAMPLE.name
    shutil.copytree(EXAMPLE, folder)
    spec = json.loads((folder / "trial.json").read_text())
    spec.update(changes)
    (folder / "trial.json").write_text(json.dumps(spec))
    return folder


def _checks(**values):
    return DEFAULTS.with_overrides({"checks": values})


def test_hip_height_below_its_threshold_is_a_warning_with_value_and_threshold(tmp_path):
    folder = _copy(tmp_path)
    settings = DEFAULTS.with_overrides({"kinematics": {"min_hip_height_leg_lengths": 0.99}})
    found = validation_findings(folder, settings)
    assert found.problems == []
    hips = [w for w in found.warnings if isinstance(w, CheckFinding) and w.check == "hip_above_toe"]
    assert len(hips) == 2  # one per leg
    assert "min_hip_height_leg_lengths = 0.99" in str(hips[0]) and "leg lengths of" in str(hips[0])


@pytest.mark.parametrize(("action", "problems", "warnings"), [("error", 2, 0), ("off", 0, 0)])
def test_hip_check_can_be_made_an_error_or_switched_off(tmp_path, action, problems, warnings):
    folder = _copy(tmp_path)
    settings = DEFAULTS.with_overrides(
        {"kinematics": {"min_hip_height_leg_lengths": 0.99}, "checks": {"hip_above_toe": action}}
    )
    found = validation_findings(folder, settings)
    assert len(found.problems) == problems and len(found.warnings) == warnings


def _landmarks(hip_height_m: float) -> TimeSeries:
    # hips moving +x; toes 0.1 m behind and hip_height_m below them (negative: above)
    n = 200
    x = np.linspace(0.0, 0.4, n)
    data = {}
    for side in ("l", "r"):
        data[f"hip_{side}"] = np.column_stack([x, np.full(n, 0.1), np.zeros(n)])
        data[f"toe_tip_{side}"] = np.column_stack(
            [x - 0.1, np.full(n, 0.1 - hip_height_m), np.zeros(n)]
        )
    return TimeSeries(np.arange(n) / 1000.0, data)


def test_zero_minimum_hip_height_lets_a_toe_above_the_hip_through(tmp_path):
    trial = load_trial(_copy(tmp_path))
    raised_toe = _landmarks(-0.02)  # the toe 2 cm above the hip, the median over the trial
    strict = DEFAULTS.with_overrides({"checks": {"hip_above_toe": "error"}})
    assert [p.check for p in kinematics_problems(trial, raised_toe, settings=strict)] == [
        "hip_above_toe",
        "hip_above_toe",
    ]
    zero = strict.with_overrides({"kinematics": {"min_hip_height_leg_lengths": 0.0}})
    assert kinematics_problems(trial, raised_toe, settings=zero) == []


def test_body_mass_too_large_for_the_mean_vertical_force_is_warned_by_validate(tmp_path):
    folder = _copy(tmp_path, body_mass_kg=0.5)  # a 0.19 kg bird typed as 0.5 kg
    found = validation_findings(folder, DEFAULTS)
    assert found.problems == []
    (warning,) = [w for w in found.warnings if w.check == "mean_vertical_force"]
    message = str(warning)
    assert "key 'body_mass_kg'" in message and "expected 0.6..1.6" in message
    # the forces' own estimate of the mass is the true one within the span's bias (0.86-0.99)
    suggested = float(message.split("about ")[1].split(" kg")[0])
    assert 0.15 <= suggested <= 0.19


def test_body_mass_check_as_an_error_refuses_the_trial_in_validate_and_process(tmp_path):
    folder = _copy(tmp_path, body_mass_kg=0.5)
    strict = _checks(mean_vertical_force="error")
    found = validation_findings(folder, strict)
    assert [p.check for p in found.problems] == ["mean_vertical_force"]
    with pytest.raises(
        DataError, match=r"key 'body_mass_kg': the mean vertical ground reaction over the full"
    ):
        process_trial(folder, settings=strict)


def test_process_records_the_body_mass_warning_in_the_trial(tmp_path):
    folder = _copy(tmp_path, body_mass_kg=0.5)
    result = process_trial(folder, settings=DEFAULTS)
    assert any("full-support window" in w and "body_mass_kg" in w for w in result.warnings)


def test_a_correct_body_mass_gives_no_warning(tmp_path):
    found = validation_findings(_copy(tmp_path), DEFAULTS)
    assert found.problems == [] and found.warnings == []


def test_unknown_check_action_is_refused_naming_the_key():
    with pytest.raises(DataError, match=r"key 'checks.hip_above_toe'"):
        _checks(hip_above_toe="sometimes")
