"""Trials of a described lab (lab.json + schema_version 2 trial.json) through validate, process and run."""

from __future__ import annotations

import shutil

import pandas as pd

from pipeline.cli import main
from pipeline.fileio import sha256_of_file
from pipeline.settings import load_settings
from pipeline.workflow.load import validation_report
from pipeline.workflow.process import process_trial
from pipeline.workflow.run import lab_files
from tests.trial.test_lab import EXAMPLE, lab_folder  # noqa: F401  (the fixture)


def test_lab_trial_validates_cleanly(lab_folder):  # noqa: F811
    problems, _ = validation_report(lab_folder / "T001", load_settings())
    assert problems == []


def test_lab_trial_gives_the_same_steps_as_its_complete_trial_json(lab_folder, tmp_path):  # noqa: F811
    settings = load_settings()
    v1 = tmp_path / "v1" / "T001"
    shutil.copytree(EXAMPLE, v1)
    expected = process_trial(v1, settings=settings)
    got = process_trial(lab_folder / "T001", settings=settings)
    pd.testing.assert_frame_equal(pd.DataFrame(got.steps), pd.DataFrame(expected.steps))
    assert got.trial == expected.trial
    pd.testing.assert_frame_equal(got.series, expected.series)


def test_manifest_lists_the_lab_file_with_its_hash(lab_folder):  # noqa: F811
    labs = lab_files([lab_folder / "T001"])
    lab = (lab_folder / "lab.json").resolve()
    assert labs == [
        {"path": str(lab), "sha256": sha256_of_file(lab), "trial_dirs": [str(lab_folder / "T001")]}
    ]


def test_validate_show_prints_every_key_with_its_origin(lab_folder, capsys):  # noqa: F811
    status = main(["validate", "--show", str(lab_folder / "T001")])
    out = capsys.readouterr().out
    assert status == 0
    lab = (lab_folder / "lab.json").resolve()
    assert (
        f'kinematics.dlt_coefficients = "../calibration/2012-05-03/dlt.csv"    <- {lab}: '
        "sessions.2012-05-03.kinematics.dlt_coefficients"
    ) in out
    assert "# session 2012-05-03" in out


def test_validate_with_a_lab_option_that_does_not_exist_is_one_line(lab_folder, capsys):  # noqa: F811
    (lab_folder / "lab.json").unlink()
    status = main(["validate", "--lab", str(lab_folder / "nope.json"), str(lab_folder / "T001")])
    err = capsys.readouterr().err  # errors go to stderr
    assert status == 1
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "nope.json: lab file not found (--lab)" in errors[0]
