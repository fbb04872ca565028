"""The new description keys: force recordings, clocks, the trigger edge rule, sample windows, known distortion.

Each bad value is a one-line error naming trial.json and the key.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from pipeline.settings import load_settings
from pipeline.trial import load_trial, trial_problems
from pipeline.trial.model import force_recordings
from pipeline.workflow.forces import force_problems, load_trial_forces
from tests.physics import plate_fixtures as fx

SETTINGS = load_settings()


def _split(spec):
    """The fixture trial with its one file described as two recordings of the same file."""
    spec = copy.deepcopy(spec)
    file = spec["forces"].pop("file")
    spec["forces"]["recordings"] = {"a": {"file": file}, "b": {"file": file}}
    spec["plates"][0]["recording"] = "a"
    spec["plates"][1]["recording"] = "b"
    return spec


def _problems(tmp_path, edit):
    spec = fx.trial_spec()
    folder = fx.write_trial(tmp_path)
    edit(spec)
    (folder / "trial.json").write_text(json.dumps(spec))
    return [str(p) for p in trial_problems(folder)[1]]


OPENCV = {"camera_matrix": [[1000, 0, 512], [0, 1000, 512], [0, 0, 1]], "k1": 0.1}


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda s: s["plates"][0].update(recording="nope"), "plates[0].recording"),
        (lambda s: s.update(_split(s)) or s["plates"][1].pop("recording"), "plates[1].recording"),
        (lambda s: s.update(_split(s)) or s["forces"].update(reference_recording="c"), "forces.reference_recording"),
        (lambda s: s["sync"].update(trigger_recording="c"), "sync.trigger_recording"),
        (lambda s: s["sync"].update(edge="up"), "sync.edge"),
        (lambda s: s["sync"].update(crossing="middle"), "sync.crossing"),
        (lambda s: s["sync"].update(kinematics_trigger_frame="final"), "sync.kinematics_trigger_frame"),
        (lambda s: s["sync"].update(clock_drift_ppm=1e6), "sync.clock_drift_ppm"),
        (lambda s: s["plates"][0].update(bias_window_samples=[0, 100]), "plates[0].bias_window_samples"),
        (lambda s: s["plates"][0].update(bias_window_s=None, bias_window_samples=[50, 10]), "plates[0].bias_window_samples"),
        (lambda s: s.update(_split(s)) or s["forces"]["recordings"]["b"].update(alignment={"method": "offset"}), "forces.recordings.b.alignment"),
        (lambda s: s["kinematics"].update(undistortion={"model": "opencv"}), "kinematics.undistortion"),
        (lambda s: s["kinematics"].update(undistortion={"model": "opencv", "cameras": [OPENCV, OPENCV]}), "kinematics.image_size_px"),
        (lambda s: s["kinematics"].update(image_size_px=[[1024, 1024]] * 2, undistortion={"model": "radial_known", "cameras": [OPENCV, OPENCV]}), "kinematics.undistortion.cameras[0]"),
        (lambda s: s["kinematics"].update(image_size_px=[[1024, 1024]] * 2, undistortion={"model": "opencv", "cameras": [{**OPENCV, "camera_matrix": [[1000, 0, 5000], [0, 1000, 512], [0, 0, 1]]}, OPENCV]}), "kinematics.undistortion.cameras[0]"),
    ],
)  # fmt: skip
def test_a_bad_new_key_is_a_one_line_error_naming_the_file_and_key(tmp_path, edit, key):
    problems = _problems(tmp_path, edit)
    assert any(f"trial.json: key '{key}'" in p and "\n" not in p for p in problems), (key, problems)


def test_a_single_file_is_one_recording_named_main():
    assert list(force_recordings(fx.trial_spec()["forces"])) == ["main"]


def test_two_recordings_of_one_file_give_the_single_files_forces(tmp_path):
    folder = fx.write_trial(tmp_path)
    single = load_trial_forces(load_trial(folder), SETTINGS)
    (folder / "trial.json").write_text(json.dumps(_split(fx.trial_spec())))
    split = load_trial_forces(load_trial(folder), SETTINGS)
    for a, b in zip(single, split):
        np.testing.assert_array_equal(a["force"], b["force"])
        np.testing.assert_array_equal(a.time, b.time)
    assert (
        split[1].info["clock"]["alignment"] == "start" and split[1].info["clock"]["offset_s"] == 0.0
    )


def test_an_offset_alignment_moves_a_recording_on_the_reference_clock(tmp_path):
    folder = fx.write_trial(tmp_path)
    spec = _split(fx.trial_spec())
    spec["forces"]["recordings"]["b"]["alignment"] = {"method": "offset", "offset_s": 0.25}
    (folder / "trial.json").write_text(json.dumps(spec))
    a, b = load_trial_forces(load_trial(folder), SETTINGS)
    assert b.time[0] == pytest.approx(a.time[0] + 0.25, abs=1e-12)


def test_windows_in_samples_equal_the_same_windows_in_seconds(tmp_path):
    folder = fx.write_trial(tmp_path)
    seconds = load_trial_forces(load_trial(folder), SETTINGS)
    spec = fx.trial_spec()
    for plate in spec["plates"]:
        start, stop = plate.pop("bias_window_s")
        plate["bias_window_samples"] = [round(start * fx.RATE_HZ), round(stop * fx.RATE_HZ) + 1]
    (folder / "trial.json").write_text(json.dumps(spec))
    samples = load_trial_forces(load_trial(folder), SETTINGS)
    for a, b in zip(seconds, samples):
        np.testing.assert_allclose(a["force"], b["force"], atol=1e-12)


def test_a_recording_that_misses_the_reference_after_alignment_is_refused(tmp_path):
    folder = fx.write_trial(tmp_path)
    spec = _split(fx.trial_spec())
    spec["forces"]["recordings"]["b"]["alignment"] = {"method": "offset", "offset_s": 100.0}
    (folder / "trial.json").write_text(json.dumps(spec))
    _, problems = force_problems(load_trial(folder), SETTINGS)
    assert any(
        "key 'forces.recordings.b.alignment'" in str(p) and "do not overlap" in str(p)
        for p in problems
    )


def test_a_recording_aligned_by_its_own_trigger_lands_on_the_reference_clock(tmp_path):
    from pipeline.fileio import write_text_atomic
    from pipeline.io.lvm import format_lvm

    folder = fx.write_trial(tmp_path)
    single = load_trial_forces(load_trial(folder), SETTINGS)
    time, channels = fx.force_channels()
    late = 100  # plate 2's DAQ started 0.1 s later and keeps its own clock from 0
    second = {k: v[late:] for k, v in channels.items() if k.endswith("2") or k == "Trigger"}
    units = {name: "Volts" for name in second}
    write_text_atomic(
        folder / "force/plate2.lvm", format_lvm(time[: time.size - late], second, units=units)
    )
    spec = _split(fx.trial_spec())
    spec["forces"]["recordings"]["b"] = {
        "file": "force/plate2.lvm",
        "alignment": {"method": "trigger", "trigger_channel": "Trigger", "level_v": 2.5},
    }
    for plate in spec["plates"]:
        plate["bias_window_s"] = [0.0, 0.05]
    (folder / "trial.json").write_text(json.dumps(spec))
    _, b = load_trial_forces(load_trial(folder), SETTINGS)
    assert b.info["clock"]["alignment"] == "trigger"
    assert b.info["clock"]["offset_s"] == pytest.approx(late / fx.RATE_HZ, abs=1e-12)
    np.testing.assert_allclose(b.time, single[1].time[late:], atol=1e-12)
