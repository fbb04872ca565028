"""``groundrun validate``: every problem one line, exit 1 if any, an OK line per clean trial."""

from __future__ import annotations

import numpy as np
import pytest

import pipeline.workflow.kinematics
from pipeline import cli
from pipeline.errors import DataError
from pipeline.timeseries import TimeSeries
from tests.physics import plate_fixtures as fx


def _fake_kinematics(n_frames):
    def load(trial_dir, kinematics_spec, landmarks, *, settings):
        rate = kinematics_spec["frame_rate_hz"]
        frames = np.arange(n_frames) + 1
        return TimeSeries(
            (frames - 1) / rate, {"hip_r": np.zeros((n_frames, 3))}, info={"frames": frames}
        )

    return load


@pytest.fixture
def kinematics_1500_frames(monkeypatch):
    monkeypatch.setattr(
        pipeline.workflow.kinematics, "load_trial_kinematics", _fake_kinematics(1500), raising=False
    )


def _run(capsys, *paths):
    """Exit status; the error lines (stderr) then the report lines (stdout) but the summary; stderr."""
    status = cli.main(["validate", *map(str, paths)])
    captured = capsys.readouterr()
    out = captured.out.strip().splitlines()
    assert out[-1].startswith("validate: ")  # the summary line ends every report
    return status, captured.err.strip().splitlines() + out[:-1], captured.err


def test_a_clean_trial_prints_ok_and_exits_0(tmp_path, capsys, kinematics_1500_frames):
    folder = fx.write_trial(tmp_path / "Q1_T03")
    status, lines, err = _run(capsys, folder)
    assert status == 0, lines
    assert lines == [f"OK {folder.resolve()}"] or lines == [f"OK {folder}"]
    assert err == ""


def test_every_problem_is_listed_one_line_each(tmp_path, capsys, kinematics_1500_frames):
    spec = fx.trial_spec()
    spec["forces"]["sample_rate_hz"] = 1200.0
    spec["plates"][1]["channels"]["Mz"] = "Mz9"
    time, channels = fx.force_channels()
    channels = dict(channels, Fx1=channels["Fx1"] * 1000.0, My2=np.full_like(time, np.nan))
    folder = fx.write_trial(tmp_path / "bad", spec=spec, channels=channels, time=time)
    status, lines, _ = _run(capsys, folder)
    assert status == 1
    errors = [line for line in lines if line.startswith("error: ")]
    assert any("forces.sample_rate_hz" in e for e in errors)
    assert any("plates[1].channels.Mz" in e for e in errors)
    assert any("column 'Fx1'" in e and "mV" in e for e in errors)
    assert any("column 'My2'" in e and "NaN-only" in e for e in errors)
    assert lines[-1].startswith("FAILED") and f"{len(errors)} problem(s)" in lines[-1]


def test_a_folder_of_trials_reports_each(tmp_path, capsys, kinematics_1500_frames):
    good = fx.write_trial(tmp_path / "batch" / "a_good")
    spec = fx.trial_spec()
    spec["body_mass_kg"] = 210.0
    bad = fx.write_trial(tmp_path / "batch" / "b_grams", spec=spec)
    status, lines, _ = _run(capsys, tmp_path / "batch")
    assert status == 1
    assert any(line.startswith("OK") and line.endswith("a_good") for line in lines)
    assert any("body_mass_kg" in line and "grams" in line for line in lines)
    assert any(
        line.startswith("FAILED") and line.split(":")[0].endswith("b_grams") for line in lines
    )
    assert good.exists() and bad.exists()


def test_a_trigger_that_never_fires(tmp_path, capsys, kinematics_1500_frames):
    time, channels = fx.force_channels()
    channels = dict(channels, Trigger=np.zeros_like(time))
    status, lines, _ = _run(capsys, fx.write_trial(tmp_path / "t", channels=channels, time=time))
    assert status == 1
    assert any("channel 'Trigger'" in line and "never fires" in line for line in lines)


def test_kinematics_longer_than_the_force_record(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(
        pipeline.workflow.kinematics, "load_trial_kinematics", _fake_kinematics(2100), raising=False
    )
    status, lines, _ = _run(capsys, fx.write_trial(tmp_path / "t"))
    assert status == 1
    assert any("mismatched stream lengths" in line for line in lines)


def test_kinematics_problems_are_listed(tmp_path, capsys, monkeypatch):
    def broken(trial_dir, kinematics_spec, landmarks, *, settings):
        raise DataError("xray/points2d.csv", "marker 'hipL' not found", where="line 1")

    monkeypatch.setattr(
        pipeline.workflow.kinematics, "load_trial_kinematics", broken, raising=False
    )
    status, lines, _ = _run(capsys, fx.write_trial(tmp_path / "t"))
    assert status == 1
    assert "error: xray/points2d.csv: line 1: marker 'hipL' not found" in lines


def test_schema_failure_names_the_key(tmp_path, capsys):
    spec = fx.trial_spec()
    spec["plates"][0]["leg"] = "both"
    status, lines, _ = _run(capsys, fx.write_trial(tmp_path / "t", spec=spec))
    assert status == 1
    assert any("key 'plates[0].leg'" in line for line in lines)


def test_not_a_trial_folder(tmp_path, capsys):
    status, lines, _ = _run(capsys, tmp_path / "missing")
    assert status == 1 and "is not a folder" in lines[0]


def test_nothing_is_written_into_the_trial_folder(tmp_path, capsys, kinematics_1500_frames):
    folder = fx.write_trial(tmp_path / "t")
    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    _run(capsys, folder)
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before


def test_two_folders_with_one_trial_id_are_reported(tmp_path, capsys, kinematics_1500_frames):
    # groundrun process would keep only the first; validate says so beforehand
    first = fx.write_trial(tmp_path / "trials" / "a")
    second = fx.write_trial(tmp_path / "trials" / "b")  # the same trial.json, copied
    status, lines, _ = _run(capsys, tmp_path / "trials")
    assert status == 1
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1 and "key 'trial_id'" in errors[0] and str(second.resolve()) in errors[0]
    assert str(first.resolve()) in errors[0].split("already used by ")[1]
    assert any(line.startswith("OK ") and line.endswith("a") for line in lines)


def test_warnings_and_notes_go_to_stderr_and_only_the_verdicts_to_stdout(
    tmp_path, capsys, monkeypatch
):
    from types import SimpleNamespace

    import pipeline.workflow.validate as validate

    folder = fx.write_trial(tmp_path / "Q1_T03")
    warning = DataError(folder / "trial.json", "hip below the toe tip", where="key 'kinematics'")
    monkeypatch.setattr(
        validate,
        "validation_findings",
        lambda *a, **k: SimpleNamespace(
            problems=[], notes=["kinematics not read"], warnings=[warning]
        ),
    )
    assert cli.main(["validate", str(folder)]) == 0
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [
        f"warning: {warning}",
        f"note: {folder}: kinematics not read",
    ]
    out = captured.out.splitlines()
    assert len(out) == 2 and out[0] == f"OK {folder}"
    assert out[1].startswith("validate: 1 trial(s) checked")
