"""The one load-and-sync path (validate and process): landmark checks, problems listed, trigger sync."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.settings import load_settings
from pipeline.timeseries import TimeSeries
from pipeline.trial import load_trial, trial_problems
from pipeline.workflow.forces import load_trial_forces
from pipeline.workflow.load import (
    kinematics_problems,
    load_synchronized,
    synchronize_trial,
    validate_trial,
    validation_report,
)
from tests.physics import plate_fixtures as fx

SETTINGS = load_settings()


def _write(folder, spec):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "trial.json").write_text(json.dumps(spec))
    return folder


def _problems(tmp_path, spec):
    return [str(p) for p in trial_problems(_write(tmp_path / "t", spec))[1]]


def _kinematics(n, rate):
    time = np.arange(n) / rate
    return TimeSeries(time, {"hip_r": np.zeros((n, 3))}, units={"hip_r": "m"})


def test_validate_trial_lists_problems_from_every_part(tmp_path):
    spec = fx.trial_spec()
    spec["forces"]["sample_rate_hz"] = 500.0
    folder = fx.write_trial(tmp_path, spec=spec)
    (folder / "xray" / "dlt.csv").unlink()
    problems = [str(p) for p in validate_trial(folder, load_settings())]
    assert any("kinematics.dlt_coefficients" in p and "not found" in p for p in problems)
    assert any("forces.sample_rate_hz" in p for p in problems)


def _walking_landmarks(scale=1.0, towards=+1.0, n=200):
    """Hips 0.08 m above toes, moving 0.7 m/s along ``towards`` x (lab frame, metres * scale)."""
    t = np.arange(n) / 1000.0
    hip = np.column_stack([towards * 0.7 * t, np.full(n, 0.08), np.zeros(n)]) * scale
    toe = hip - np.array([0.0, 0.08, 0.0]) * scale
    data = {"hip_l": hip, "hip_r": hip.copy(), "toe_tip_l": toe, "toe_tip_r": toe.copy()}
    return TimeSeries(t, data)


@pytest.mark.parametrize("direction, towards", [("+x", +1.0), ("-x", -1.0)])
def test_landmarks_consistent_with_trial_json_have_no_problems(tmp_path, direction, towards):
    spec = fx.trial_spec()
    spec["direction_of_travel"] = direction
    trial = load_trial(fx.write_trial(tmp_path, spec=spec))
    assert kinematics_problems(trial, _walking_landmarks(towards=towards)) == []


@pytest.mark.parametrize("direction, towards", [("+x", -1.0), ("-x", +1.0)])
def test_a_run_labelled_with_the_wrong_direction_is_refused_naming_the_key(
    tmp_path, direction, towards
):
    # Mirroring a run that was not towards -x (or not mirroring one that was) makes
    # every angle supplementary and every aperture negative: refuse, do not compute.
    spec = fx.trial_spec()
    spec["direction_of_travel"] = direction
    trial = load_trial(fx.write_trial(tmp_path, spec=spec))
    problems = [str(p) for p in kinematics_problems(trial, _walking_landmarks(towards=towards))]
    assert len(problems) == 1 and "key 'direction_of_travel'" in problems[0], problems


@pytest.mark.parametrize("scale", [1000.0, 1e-3])
def test_landmarks_in_the_wrong_length_unit_are_refused_naming_the_key(tmp_path, scale):
    trial = load_trial(fx.write_trial(tmp_path))
    problems = [str(p) for p in kinematics_problems(trial, _walking_landmarks(scale=scale))]
    assert len(problems) == 2  # one per leg
    assert all("key 'kinematics.length_unit'" in p for p in problems), problems


def test_a_missing_kinematics_file_is_listed_once(tmp_path):
    folder = fx.write_trial(tmp_path)
    (folder / "xray" / "dlt.csv").unlink()
    problems, notes = validation_report(folder, load_settings())
    named = [str(p) for p in problems if "dlt.csv" in str(p)]
    assert len(named) == 1 and "kinematics.dlt_coefficients" in named[0], named
    assert any("kinematics not read" in n for n in notes)


def test_a_nan_only_landmark_is_refused_naming_its_role(tmp_path):
    # before: validate said OK and process failed with "CoM fusion failed: the
    # kinematic CoM is not finite at the window's start"
    trial = load_trial(fx.write_trial(tmp_path))
    kinematics = _walking_landmarks()
    kinematics = kinematics.with_data({"hip_l": np.full_like(kinematics["hip_l"], np.nan)})
    problems = [str(p) for p in kinematics_problems(trial, kinematics)]
    assert (
        len(problems) == 1 and "key 'landmarks.hip_l'" in problems[0] and "NaN-only" in problems[0]
    )


@pytest.mark.parametrize(
    "axes, what",
    [((0, 2, 1), "is not above"), ((2, 1, 0), "along lab z"), ((0, 1, 2), None)],
)
def test_a_lab_frame_whose_y_is_not_up_or_x_not_travel_is_refused(tmp_path, axes, what):
    # e.g. a DLT calibration with z up and no kinematics.lab_frame rotation
    trial = load_trial(fx.write_trial(tmp_path))
    walking = _walking_landmarks()
    permuted = walking.with_data({k: v[:, list(axes)] for k, v in walking.data.items()})
    problems = [str(p) for p in kinematics_problems(trial, permuted)]
    if what is None:
        assert problems == []
    else:
        assert problems and all("key 'kinematics.lab_frame'" in p for p in problems), problems
        assert any(what in p for p in problems), problems


def test_synchronize_trial_finds_the_trigger_offset_of_a_synthetic_trial(tmp_path):
    folder = fx.write_trial(tmp_path)
    trial = load_trial(folder)
    plates = load_trial_forces(trial, SETTINGS)
    kin = _kinematics(1500, 1000.0)
    # Trigger set at 0.2503 s: the first 5 V sample is 0.251 s (the default rule's edge), the
    # 2.5 V crossing half-way (0.2505 s); frame 251 with first_frame 1 is kinematic t = 0.25 s.
    first_sample = synchronize_trial(trial, kin, plates, SETTINGS)
    assert first_sample.trigger_time_s == pytest.approx(0.251, abs=1e-12)
    assert first_sample.force_offset_s == pytest.approx(0.001, abs=1e-12)
    assert first_sample.resampling == "shift"
    spec = json.loads((folder / "trial.json").read_text())
    spec["sync"]["crossing"] = "interpolated"
    (folder / "trial.json").write_text(json.dumps(spec))
    trial = load_trial(folder)
    plates = load_trial_forces(trial, SETTINGS)
    result = synchronize_trial(trial, kin, plates, SETTINGS)
    assert result.trigger_time_s == pytest.approx(0.2505)
    assert result.force_offset_s == pytest.approx(0.0005)
    assert result.method == "trigger" and result.resampling == "linear"
    truth = fx.truth(kin.time + 0.0005)
    for plate, expected in zip(result.forces, truth):
        # Linear interpolation at the half sample: error f'' dt^2 / 8 = 3.1 N (pi/0.4 s)^2 1e-6 s^2 / 8 = 2.4e-5 N,
        # plus the file's 1e-6 V rounding.
        np.testing.assert_allclose(plate["force"], expected["force"], atol=4e-5)
        loaded = expected["force"][:, 1] > 0.3
        np.testing.assert_allclose(plate["cop"][loaded], expected["cop"][loaded], atol=5e-5)


def test_process_and_validate_stop_at_the_same_first_problem(tmp_path, monkeypatch):
    # One path: what load_synchronized raises is the first problem validation_report lists
    # (here a trigger channel missing from the force file, found before any x-ray file is read).
    folder = fx.write_trial(tmp_path)
    spec = json.loads((folder / "trial.json").read_text())
    spec["sync"]["trigger_channel"] = "no_such_channel"
    (folder / "trial.json").write_text(json.dumps(spec))
    problems, _ = validation_report(folder, SETTINGS)
    with pytest.raises(DataError) as raised:
        load_synchronized(load_trial(folder), SETTINGS)
    assert problems and str(raised.value) == str(problems[0])
    assert "no_such_channel" in str(problems[0])
