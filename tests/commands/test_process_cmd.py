"""``groundrun process``: tables written, exit 1 when any trial failed, --quiet."""

from __future__ import annotations

import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.workflow.outputs import FAILED_COLUMNS, STEP_COLUMNS, TRIAL_COLUMNS
from tests.workflow.test_process import GAIT, _readers_available, write_trial_folder

needs_readers = pytest.mark.skipif(
    not _readers_available(), reason="trial/force/kinematics readers not present"
)


def _settings_file(tmp_path):
    path = tmp_path / "settings.toml"
    path.write_text(
        "[events]\nforce_threshold_n = 0.02\nhysteresis_n = 0.01\ntoe_contact_height_m = 0.0015\n"
    )
    return path


@needs_readers
def test_folder_of_good_trials_exits_0_and_writes_every_table(tmp_path, capsys):
    root = tmp_path / "trials"
    write_trial_folder(root / "SIM_T01", GAIT)
    out = tmp_path / "out"
    status = main(
        [
            "process",
            str(root),
            "--out",
            str(out),
            "--settings",
            str(_settings_file(tmp_path)),
            "--quiet",
        ]
    )
    assert status == 0
    assert capsys.readouterr().out == ""
    assert list(pd.read_csv(out / "steps.csv").columns) == STEP_COLUMNS
    trials = pd.read_csv(out / "trials.csv")
    assert list(trials.columns) == TRIAL_COLUMNS and len(trials) == 1
    failed = pd.read_csv(out / "failed.csv")
    assert list(failed.columns) == FAILED_COLUMNS and failed.empty
    assert (out / "series" / "SIM_T01.parquet").is_file()


@needs_readers
def test_a_bad_trial_is_listed_the_others_processed_and_the_exit_status_is_1(tmp_path, capsys):
    root = tmp_path / "trials"
    write_trial_folder(root / "SIM_T01", GAIT)
    (root / "BAD").mkdir()
    (root / "BAD" / "trial.json").write_text('{"schema_version": 1, "trial_id": "BAD"}')
    out = tmp_path / "out"
    status = main(
        ["process", str(root), "--out", str(out), "--settings", str(_settings_file(tmp_path))]
    )
    captured = capsys.readouterr()
    assert status == 1
    assert "1 trial(s) processed" in captured.out and "1 failed" in captured.out
    assert "failed:" in captured.err and "BAD" in captured.err
    failed = pd.read_csv(out / "failed.csv")
    assert failed["trial_id"].tolist() == ["BAD"]
    assert len(pd.read_csv(out / "trials.csv")) == 1


def test_path_that_is_no_trial_folder_is_a_failure_not_a_crash(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "out"
    status = main(["process", str(empty), "--out", str(out), "--quiet"])
    assert status == 1
    failed = pd.read_csv(out / "failed.csv")
    assert "holds no trial.json" in failed["error"].iloc[0]


def test_missing_out_option_is_a_usage_error(tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["process", str(tmp_path)])
    assert info.value.code == 2


@pytest.mark.parametrize("inside", ["out", "."])
def test_an_output_folder_inside_a_trial_folder_is_refused_before_anything_is_written(
    tmp_path, capsys, inside
):
    trial = tmp_path / "Q1_T03"
    trial.mkdir()
    (trial / "trial.json").write_text('{"schema_version": 1, "trial_id": "Q1_T03"}')
    before = sorted(p.name for p in trial.rglob("*"))
    status = main(["process", str(trial), "--out", str(trial / inside), "--quiet"])
    captured = capsys.readouterr()
    assert status == 2
    assert "inside the trial folder" in captured.err and len(captured.err.strip().splitlines()) == 1
    assert "Traceback" not in captured.err
    assert sorted(p.name for p in trial.rglob("*")) == before  # nothing beside the raw data


def test_trial_warnings_and_failures_are_printed_on_stderr_one_line_each():
    import io

    from pipeline.commands._execution import print_trial_diagnostics

    trials = pd.DataFrame(
        {
            "trial_id": ["T1", "T2"],
            "warnings": ["plate 2: touch-down 9 ms early; cop outside", ""],
            "diagnostic_warnings": ["", "plate 1: grf_leg_angle_rms_deg = 12.5 > 8"],
        }
    )
    failed = pd.DataFrame(
        [
            {"trial_dir": "lab/T3", "trial_id": "T3", "error": "lab/T3/trial.json: not found"},
            {"trial_dir": "lab/T4", "trial_id": "T4", "error": "worker died"},
        ]
    )
    stream = io.StringIO()
    print_trial_diagnostics(trials, failed, stream=stream)
    assert stream.getvalue().splitlines() == [
        "warning: T1: plate 2: touch-down 9 ms early",
        "warning: T1: cop outside",
        "warning: T2: plate 1: grf_leg_angle_rms_deg = 12.5 > 8",
        "failed: lab/T3/trial.json: not found",
        "failed: lab/T4: worker died",
    ]


@needs_readers
def test_process_quiet_prints_nothing_on_stdout_but_still_the_failures_on_stderr(tmp_path, capsys):
    root = tmp_path / "trials"
    (root / "BAD").mkdir(parents=True)
    (root / "BAD" / "trial.json").write_text('{"schema_version": 1, "trial_id": "BAD"}')
    status = main(["process", str(root), "--out", str(tmp_path / "out"), "--quiet"])
    captured = capsys.readouterr()
    assert status == 1 and captured.out == ""
    assert [line.split(": ")[0] for line in captured.err.splitlines()] == ["failed"]


@needs_readers
def test_a_folder_locked_by_another_process_is_refused_and_usable_once_that_process_is_killed(
    tmp_path, capsys
):
    import json
    import signal

    from pipeline.fileio import LOCK_NAME
    from tests.test_fileio import hold_lock_in_a_subprocess

    root = tmp_path / "trials"
    write_trial_folder(root / "SIM_T01", GAIT)
    out = tmp_path / "out"
    out.mkdir()
    command = ["process", str(root), "--out", str(out), "--settings", str(_settings_file(tmp_path))]
    holder = hold_lock_in_a_subprocess(out / LOCK_NAME)
    try:
        assert main([*command, "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and str(out) in err[0] and f"PID {holder.pid}" in err[0]
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing written
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
        holder.stdout.close()
    assert main([*command, "--quiet"]) == 0
    assert not (out / LOCK_NAME).exists()
    assert (out / "series" / "SIM_T01.parquet").is_file()
    # a lock file left by a killed run is neither an output nor someone else's file
    (out / LOCK_NAME).write_text("PID 999999, groundrun process\n")
    assert main([*command, "--quiet"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert LOCK_NAME not in manifest["outputs"]
    assert manifest["previous_run"]["outputs_identical"] is True
    assert not (out / LOCK_NAME).exists()
