"""A lab described once (lab.json), resolved into each trial's description (pipeline/trial/lab.py)."""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import pytest

from pipeline.fileio import sha256_of_file
from pipeline.trial import load_trial, resolve_trial, trial_problems
from pipeline.trial.lab import describe_origins

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "trials" / "S2013_T001"


def _write(path: Path, obj) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=1), encoding="utf-8")
    return path


def _v1() -> dict:
    return json.loads((EXAMPLE / "trial.json").read_text(encoding="utf-8"))


def lab_from_v1(v1: dict) -> dict:
    """A lab description holding everything of ``v1`` that is not per trial."""
    kinematics = copy.deepcopy(v1["kinematics"])
    for per_trial in ("points_2d", "dlt_coefficients"):
        kinematics.pop(per_trial)
    kinematics["undistortion"].pop("grid_images")
    return {
        "schema_version": 1,
        "lab_id": "test_lab",
        "defaults": {
            "species": v1["species"],
            "direction_of_travel": v1["direction_of_travel"],
            "kinematics": kinematics,
            "forces": {k: v for k, v in v1["forces"].items() if k != "file"},
            "plates": copy.deepcopy(v1["plates"]),
            "sync": v1["sync"],
            "landmarks": v1["landmarks"],
            "segment_table": v1["segment_table"],
        },
        "sessions": {
            "2012-05-03": {
                "kinematics": {
                    "dlt_coefficients": "calibration/2012-05-03/dlt.csv",
                    "undistortion": {
                        "grid_images": [
                            "calibration/2012-05-03/grid_cam1.png",
                            "calibration/2012-05-03/grid_cam2.png",
                        ]
                    },
                }
            },
            "2012-06-01": {"kinematics": {"dlt_coefficients": "calibration/2012-06-01/dlt.csv"}},
        },
    }


def v2_from_v1(v1: dict) -> dict:
    """The per-trial part of ``v1``, as a schema_version 2 trial.json."""
    return {
        "schema_version": 2,
        "session": "2012-05-03",
        "trial_id": v1["trial_id"],
        "animal_id": v1["animal_id"],
        "body_mass_kg": v1["body_mass_kg"],
        "date": v1["date"],
        "notes": v1["notes"],
        "kinematics": {"points_2d": v1["kinematics"]["points_2d"]},
        "forces": {"file": v1["forces"]["file"]},
    }


@pytest.fixture
def lab_folder(tmp_path: Path) -> Path:
    """trials/lab.json, trials/calibration/2012-05-03/{dlt.csv, grids}, trials/T001/ (v2 trial.json + data)."""
    root = tmp_path / "trials"
    trial = root / "T001"
    shutil.copytree(EXAMPLE / "xray", trial / "xray")
    shutil.copytree(EXAMPLE / "force", trial / "force")
    session = root / "calibration" / "2012-05-03"
    session.mkdir(parents=True)
    for name in ("dlt.csv", "grid_cam1.png", "grid_cam2.png"):
        shutil.move(trial / "xray" / name, session / name)
    v1 = _v1()
    _write(root / "lab.json", lab_from_v1(v1))
    _write(trial / "trial.json", v2_from_v1(v1))
    return root


def test_lab_and_v2_trial_resolve_to_the_complete_v1_description(lab_folder):
    resolved, problems = resolve_trial(lab_folder / "T001")
    assert problems == []
    expected = _v1()
    expected["kinematics"]["dlt_coefficients"] = "../calibration/2012-05-03/dlt.csv"
    expected["kinematics"]["undistortion"]["grid_images"] = [
        "../calibration/2012-05-03/grid_cam1.png",
        "../calibration/2012-05-03/grid_cam2.png",
    ]
    assert resolved.spec == expected
    assert resolved.session == "2012-05-03"
    assert resolved.lab_sha256 == sha256_of_file(lab_folder / "lab.json")


def test_each_key_records_the_file_and_key_it_came_from(lab_folder):
    resolved, _ = resolve_trial(lab_folder / "T001")
    lab = str((lab_folder / "lab.json").resolve())
    trial = str((lab_folder / "T001" / "trial.json").resolve())
    assert resolved.origins["body_mass_kg"] == (trial, "body_mass_kg")
    assert resolved.origins["kinematics.points_2d"] == (trial, "kinematics.points_2d")
    assert resolved.origins["kinematics.dlt_coefficients"] == (
        lab,
        "sessions.2012-05-03.kinematics.dlt_coefficients",
    )
    assert resolved.origins["plates[1].bias_window_s"] == (lab, "defaults.plates[1].bias_window_s")
    shown = describe_origins(resolved)
    assert f"body_mass_kg = 0.1856    <- {trial}: body_mass_kg" in shown


def test_trial_overrides_a_plate_by_id_and_a_nested_key(lab_folder):
    path = lab_folder / "T001" / "trial.json"
    spec = json.loads(path.read_text())
    spec["plates"] = {"2": {"bias_window_s": [0.0, 0.05]}}
    spec["sync"] = {"level_v": 2.0}
    _write(path, spec)
    resolved, problems = resolve_trial(lab_folder / "T001")
    assert problems == []
    assert resolved.spec["plates"][1]["bias_window_s"] == [0.0, 0.05]
    assert resolved.spec["plates"][0]["bias_window_s"] == [0.0, 0.08]
    assert resolved.spec["sync"]["level_v"] == 2.0
    assert resolved.spec["sync"]["trigger_channel"] == "Trigger"
    assert resolved.origins["plates[1].bias_window_s"] == (
        str(path.resolve()),
        "plates.2.bias_window_s",
    )


def test_trial_loads_with_files_from_the_lab_folder(lab_folder):
    trial = load_trial(lab_folder / "T001")
    assert trial.lab_file == (lab_folder / "lab.json").resolve()
    dlt = trial.path(trial.kinematics["dlt_coefficients"], key="kinematics.dlt_coefficients")
    assert dlt == (lab_folder / "calibration" / "2012-05-03" / "dlt.csv").resolve()


def test_lab_named_on_the_command_line_is_used_when_none_is_beside_the_trial(lab_folder, tmp_path):
    elsewhere = tmp_path / "labs" / "quail_lab.json"
    elsewhere.parent.mkdir()
    shutil.move(lab_folder / "lab.json", elsewhere)
    assert trial_problems(lab_folder / "T001")[1][0].where == "key 'session'"
    # the lab's paths are relative to its own folder: the calibration moves with it
    shutil.move(lab_folder / "calibration", elsewhere.parent / "calibration")
    resolved, problems = resolve_trial(lab_folder / "T001", lab=elsewhere)
    assert problems == [] and resolved.lab_file == elsewhere.resolve()


def test_trial_naming_its_lab_file_wins_over_the_command_line(lab_folder, tmp_path):
    path = lab_folder / "T001" / "trial.json"
    spec = json.loads(path.read_text())
    spec["lab"] = "../lab.json"
    _write(path, spec)
    other = _write(tmp_path / "other.json", {"schema_version": 1, "lab_id": "x", "defaults": {}})
    resolved, problems = resolve_trial(lab_folder / "T001", lab=other)
    assert problems == [] and resolved.lab_file == (lab_folder / "lab.json").resolve()


def test_v1_trial_is_never_merged_with_a_lab_beside_it(tmp_path):
    shutil.copytree(EXAMPLE, tmp_path / "T001")
    _write(
        tmp_path / "lab.json",
        {"schema_version": 1, "lab_id": "x", "defaults": {"species": "Gallus"}},
    )
    resolved, problems = resolve_trial(tmp_path / "T001")
    assert problems == [] and resolved.spec == _v1() and resolved.lab_file is None


# -- bad input: one line naming the file and the key --------------------------------------


def _one_problem(lab_folder: Path) -> str:
    trial, problems = trial_problems(lab_folder / "T001")
    assert trial is None and problems
    return str(problems[0])


def test_unknown_lab_key_names_the_lab_file_and_key(lab_folder):
    lab = json.loads((lab_folder / "lab.json").read_text())
    lab["defaults"]["body_mass"] = 0.2
    _write(lab_folder / "lab.json", lab)
    message = _one_problem(lab_folder)
    assert message.startswith(str((lab_folder / "lab.json").resolve()) + ": key 'defaults'")
    assert "body_mass" in message and "\n" not in message


def test_bad_value_supplied_by_the_lab_is_reported_against_the_lab_key(lab_folder):
    lab = json.loads((lab_folder / "lab.json").read_text())
    lab["defaults"]["plates"][0]["sensor_offset_h_m"] = 5
    _write(lab_folder / "lab.json", lab)
    message = _one_problem(lab_folder)
    assert message.startswith(
        str((lab_folder / "lab.json").resolve()) + ": key 'defaults.plates[0].sensor_offset_h_m'"
    )
    assert "looks like mm" in message


def test_unknown_session_is_refused_naming_the_trial_key(lab_folder):
    path = lab_folder / "T001" / "trial.json"
    spec = json.loads(path.read_text())
    spec["session"] = "2013-01-01"
    _write(path, spec)
    message = _one_problem(lab_folder)
    assert message.startswith(str(path.resolve()) + ": key 'session'")
    assert "2012-05-03, 2012-06-01" in message


def test_lab_path_leaving_the_lab_folder_is_refused(lab_folder):
    lab = json.loads((lab_folder / "lab.json").read_text())
    lab["sessions"]["2012-05-03"]["kinematics"]["dlt_coefficients"] = "../../dlt.csv"
    _write(lab_folder / "lab.json", lab)
    message = _one_problem(lab_folder)
    assert "key 'sessions.2012-05-03.kinematics.dlt_coefficients'" in message
    assert "leaves the lab file's folder" in message


def test_plate_override_by_unknown_id_is_refused(lab_folder):
    path = lab_folder / "T001" / "trial.json"
    spec = json.loads(path.read_text())
    spec["plates"] = {"3": {"leg": "left"}}
    _write(path, spec)
    message = _one_problem(lab_folder)
    assert message.startswith(str(path.resolve()) + ": key 'plates.3'") and "ids: 1, 2" in message


def test_lab_file_that_is_not_json_names_line_and_column(lab_folder):
    (lab_folder / "lab.json").write_text('{"schema_version": 1,\n "lab_id": }', encoding="utf-8")
    message = _one_problem(lab_folder)
    assert message.startswith(str((lab_folder / "lab.json").resolve()) + ": line 2, column")


def test_missing_key_in_a_v2_trial_names_the_key(lab_folder):
    path = lab_folder / "T001" / "trial.json"
    spec = json.loads(path.read_text())
    del spec["body_mass_kg"]
    _write(path, spec)
    message = _one_problem(lab_folder)
    assert message.startswith(str(path.resolve())) and "body_mass_kg" in message


def test_lab_json_with_a_byte_order_mark_is_read(lab_folder):
    text = (lab_folder / "lab.json").read_text(encoding="utf-8")
    (lab_folder / "lab.json").write_bytes("\ufeff".encode() + text.replace("\n", "\r\n").encode())
    assert trial_problems(lab_folder / "T001")[1] == []


def test_docs_lab_example_resolves_to_a_valid_description(tmp_path):
    """The worked example of docs/trial_folder.md, 'Describe your lab'."""
    from pipeline.schemas import schema_problems

    text = (Path(__file__).resolve().parents[2] / "docs" / "trial_folder.md").read_text()
    section = text.split("## Describe your lab", 1)[1]
    blocks = [b.split("```", 1)[0] for b in section.split("```json")[1:3]]
    lab, trial = (json.loads(b) for b in blocks)
    _write(tmp_path / "trials" / "lab.json", lab)
    _write(tmp_path / "trials" / "Q1_T03" / "trial.json", trial)
    resolved, problems = resolve_trial(tmp_path / "trials" / "Q1_T03")
    assert problems == []
    assert schema_problems(resolved.spec, "trial.schema.json") == []
    assert resolved.spec["plates"][1]["bias_window_s"] == [0.0, 0.05]
    assert resolved.spec["plates"][1]["calibration"]["file"] == "../calibration/nano17_2.cal"
