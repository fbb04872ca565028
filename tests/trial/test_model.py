"""The trial-folder model: schema, units by range, paths, plates, find_trials, validate_trial."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.schemas import schema_problems
from pipeline.settings import load_settings
from pipeline.trial import find_trials, load_trial, trial_problems
from tests.physics import plate_fixtures as fx


def _write(folder, spec):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "trial.json").write_text(json.dumps(spec))
    return folder


def _problems(tmp_path, spec):
    return [str(p) for p in trial_problems(_write(tmp_path / "t", spec))[1]]


def test_the_documented_example_is_valid():
    assert schema_problems(fx.trial_spec(), "trial.schema.json") == []


def test_trial_docs_example_validates(tmp_path):
    """The complete example in docs/trial_folder.md is a valid trial.json."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "trial_folder.md").read_text()
    block = text.split("```json", 1)[1].split("```", 1)[0]
    assert schema_problems(json.loads(block), "trial.schema.json") == []


def test_load_trial_lifts_out_si_plates(tmp_path):
    trial = load_trial(fx.write_trial(tmp_path))
    assert trial.trial_id == "Q1_T03" and trial.body_mass_kg == 0.21 and not trial.mirrored
    plate = trial.plates[1]
    assert plate.id == 2 and plate.leg == "infer" and plate.bias_window_s == (0.0, 0.1)
    matrix = np.array(fx.trial_spec()["plates"][1]["calibration"]["matrix"])
    np.testing.assert_allclose(plate.calibration_matrix[:3], matrix[:3])
    np.testing.assert_allclose(plate.calibration_matrix[3:], matrix[3:] * 1e-3)  # N·mm -> N·m
    np.testing.assert_array_equal(plate.origin_m, [0.09, 0.0, 0.0])
    assert trial.path("force/plates.lvm").is_file()


def test_truth_json_and_other_files_are_ignored(tmp_path):
    folder = fx.write_trial(tmp_path)
    (folder / "truth.json").write_text("{not even json")
    (folder / "notes.txt").write_text("hello")
    assert load_trial(folder).trial_id == "Q1_T03"


def test_body_mass_in_grams_is_refused_with_a_message_saying_so(tmp_path):
    spec = fx.trial_spec()
    spec["body_mass_kg"] = 210
    (message,) = _problems(tmp_path, spec)
    assert "key 'body_mass_kg'" in message and "grams" in message and "0.21" in message


@pytest.mark.parametrize(
    ("mutate", "key"),
    [
        (lambda s: s.pop("trial_id"), "(top level)"),
        (lambda s: s.update(body_mass_kg="heavy"), "body_mass_kg"),
        (lambda s: s.update(direction_of_travel="x"), "direction_of_travel"),
        (lambda s: s["forces"].update(format="xls"), "forces.format"),
        (lambda s: s["forces"].update(sample_rate_hz=-1), "forces.sample_rate_hz"),
        (lambda s: s["plates"][1].update(sensor_offset_h_m=-0.005), "plates[1].sensor_offset_h_m"),
        (
            lambda s: s["plates"][0]["calibration"].update(matrix=[[1, 0, 0]] * 6),
            "plates[0].calibration.matrix[0]",
        ),
        (lambda s: s["plates"][0]["channels"].update(Fq="x"), "plates[0].channels"),
        (lambda s: s["landmarks"].update(hip_left="hipL"), "landmarks"),
        (lambda s: s["sync"].pop("kinematics_trigger_frame"), "sync"),
        (lambda s: s.update(unknown_key=1), "(top level)"),
        (lambda s: s["kinematics"].update(format="vicon"), "kinematics.format"),
        # the x-ray reader relies on these (it does not check them again)
        (lambda s: s["kinematics"].update(frame_rate_hz=0), "kinematics.frame_rate_hz"),
        (lambda s: s["kinematics"].update(first_frame=1.5), "kinematics.first_frame"),
        (
            lambda s: s["kinematics"]["pixel_convention"].update(origin=2),
            "kinematics.pixel_convention.origin",
        ),
        (
            lambda s: s["kinematics"]["pixel_convention"].update(distorted="no"),
            "kinematics.pixel_convention.distorted",
        ),
        (
            lambda s: s["kinematics"]["pixel_convention"].update(y_axis="left"),
            "kinematics.pixel_convention.y_axis",
        ),
        (
            lambda s: s["kinematics"].update(undistortion={"grid_spacing_px": 0}),
            "kinematics.undistortion.grid_spacing_px",
        ),
        (
            lambda s: s["kinematics"].update(lab_frame={"rotation": [[1, 0], [0, 1]]}),
            "kinematics.lab_frame.rotation",
        ),
    ],
)
def test_schema_errors_name_the_key(tmp_path, mutate, key):
    spec = fx.trial_spec()
    mutate(spec)
    problems = _problems(tmp_path, spec)
    assert problems and any(f"key '{key}'" in p for p in problems), problems
    with pytest.raises(DataError) as info:
        load_trial(tmp_path / "t")
    assert "\n" not in str(info.value) and str(info.value).startswith(
        str(tmp_path / "t" / "trial.json")
    )


def test_every_schema_problem_is_listed(tmp_path):
    spec = fx.trial_spec()
    spec["body_mass_kg"] = -1
    spec["forces"]["format"] = "xls"
    assert len(_problems(tmp_path, spec)) == 2


def test_paths_leaving_the_folder_are_refused(tmp_path):
    spec = fx.trial_spec()
    spec["forces"]["file"] = "../elsewhere/plates.lvm"
    spec["kinematics"]["points_2d"] = "xray/../../x.csv"
    problems = _problems(tmp_path, spec)
    assert any("key 'forces.file'" in p and "leaves the trial folder" in p for p in problems)
    assert any("key 'kinematics.points_2d'" in p for p in problems)


def test_symlink_out_of_the_folder_is_refused(tmp_path):
    outside = tmp_path / "outside.lvm"
    outside.write_text("x")
    folder = _write(tmp_path / "t", fx.trial_spec())
    (folder / "force").mkdir()
    (folder / "force" / "plates.lvm").symlink_to(outside)
    with pytest.raises(DataError, match="leaves the trial folder"):
        load_trial(folder)


def test_reflection_is_not_a_plate_rotation(tmp_path):
    spec = fx.trial_spec()
    spec["plates"][0]["rotation"] = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]
    spec["plates"][1]["rotation"] = [[1, 0, 0], [0, 2, 0], [0, 0, 1]]
    problems = _problems(tmp_path, spec)
    assert any("plates[0].rotation" in p and "reflection" in p for p in problems)
    assert any("plates[1].rotation" in p and "orthonormal" in p for p in problems)


def test_volts_without_a_calibration_and_duplicate_ids_are_refused(tmp_path):
    spec = fx.trial_spec()
    spec["plates"][0]["calibration"] = {"torque_unit": "N·mm"}
    spec["plates"][1]["id"] = 1
    problems = _problems(tmp_path, spec)
    assert any("plates[0].calibration" in p and "exactly one" in p for p in problems)
    assert any("plates[1].id" in p for p in problems)


def test_invalid_json_names_line_and_column(tmp_path):
    folder = tmp_path / "t"
    folder.mkdir()
    (folder / "trial.json").write_text('{"schema_version": 1,\n "trial_id": }')
    with pytest.raises(DataError, match="line 2, column"):
        load_trial(folder)


def test_find_trials_in_a_trial_folder_and_a_folder_of_them(tmp_path):
    a = fx.write_trial(tmp_path / "batch" / "a")
    b = fx.write_trial(tmp_path / "batch" / "b")
    (tmp_path / "batch" / "not_a_trial").mkdir()
    assert find_trials(tmp_path / "batch") == [a, b]
    assert find_trials(a) == [a]
    with pytest.raises(DataError, match=r"holds no trial\.json"):
        find_trials(tmp_path / "batch" / "not_a_trial")


def test_travel_frame_rotation_is_proper_and_recorded(tmp_path):
    spec = fx.trial_spec()
    spec["direction_of_travel"] = "-x"
    trial = load_trial(fx.write_trial(tmp_path, spec=spec))
    assert trial.mirrored and np.linalg.det(trial.travel_rotation) == pytest.approx(1.0)
    np.testing.assert_array_equal(
        trial.to_travel_frame(np.array([[1.0, 2.0, 3.0]])), [[-1.0, 2.0, -3.0]]
    )


def test_plate_size_and_sensor_depth_in_mm_are_refused_naming_the_key(tmp_path):
    # a plate of 90 x 80 "m" keeps every CoP inside it: criterion 1 would never fire
    spec = fx.trial_spec()
    spec["plates"][0]["size_m"] = [90, 80]
    spec["plates"][1]["sensor_offset_h_m"] = 5.0
    problems = _problems(tmp_path, spec)
    assert any("key 'plates[0].size_m[0]'" in p and "looks like mm" in p for p in problems)
    assert any("key 'plates[0].size_m[1]'" in p for p in problems)
    assert any("key 'plates[1].sensor_offset_h_m'" in p and "looks like mm" in p for p in problems)
    assert _problems(tmp_path / "ok", fx.trial_spec()) == []


def test_a_mass_in_grams_is_listed_even_beside_schema_errors(tmp_path):
    # validate lists every problem: a schema error elsewhere must not hide the grams
    spec = fx.trial_spec()
    spec["body_mass_kg"] = 210
    spec["date"] = "3 May 2012"
    problems = _problems(tmp_path, spec)
    assert any("key 'date'" in p for p in problems)
    assert any("key 'body_mass_kg'" in p and "grams" in p for p in problems)


def _corners(centre, size):
    (cx, cy, cz), (length, width) = centre, size
    return [
        [cx + length / 2, cy, cz + width / 2],
        [cx - length / 2, cy, cz + width / 2],
        [cx - length / 2, cy, cz - width / 2],
        [cx + length / 2, cy, cz - width / 2],
    ]


def test_plate_corners_instead_of_origin_give_the_same_plate_and_forces(tmp_path):
    # "each plate's geometry (size, corners or origin in the lab frame ...)"
    from pipeline.workflow.forces import load_trial_forces

    spec = fx.trial_spec()
    by_corners = json.loads(json.dumps(spec))
    for plate in by_corners["plates"]:
        plate["corners_m"] = _corners(plate.pop("origin_m"), plate.pop("size_m"))
    a = load_trial(fx.write_trial(tmp_path / "origin", spec=spec))
    b = load_trial(fx.write_trial(tmp_path / "corners", spec=by_corners))
    settings = load_settings()
    for pa, pb in zip(a.plates, b.plates):
        np.testing.assert_allclose(pb.origin_m, pa.origin_m, atol=1e-12)
        np.testing.assert_allclose(pb.size_m, pa.size_m, atol=1e-12)
    for fa, fb in zip(load_trial_forces(a, settings), load_trial_forces(b, settings)):
        np.testing.assert_allclose(fb["cop"], fa["cop"], atol=1e-12)


@pytest.mark.parametrize(
    "edit, message",
    [
        (
            lambda p: p.update(origin_m=[p["origin_m"][0] + 0.01, 0.0, 0.0]),
            "not the corners' centre",
        ),
        (lambda p: p.update(size_m=[0.08, 0.09]), "not the corners' extent"),
        (lambda p: p["corners_m"][0].__setitem__(1, 0.01), "not at one height"),
        (
            lambda p: p["corners_m"][0].__setitem__(0, p["corners_m"][0][0] + 0.02),
            "not form a rectangle",
        ),
    ],
)
def test_corners_that_disagree_or_are_not_a_level_rectangle_are_refused(tmp_path, edit, message):
    spec = fx.trial_spec()
    plate = spec["plates"][0]
    plate["corners_m"] = _corners(plate["origin_m"], plate["size_m"])
    assert _problems(tmp_path / "ok", spec) == []
    edit(plate)
    problems = _problems(tmp_path / "bad", spec)
    assert any("key 'plates[0].corners_m'" in p and message in p for p in problems), problems
