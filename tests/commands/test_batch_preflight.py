"""``run``/``process``/``validate``: output folders, scheduler and --map checked before any trial; streams."""

from __future__ import annotations

import json
import os

import pytest

import pipeline.workflow.batch as batch
import pipeline.workflow.run as run_module
from pipeline.cli import main


def _exit_status(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.fixture
def trials(tmp_path):
    """A folder with one trial folder whose trial.json is not valid (never processed here)."""
    root = tmp_path / "trials"
    (root / "T1").mkdir(parents=True)
    (root / "T1" / "trial.json").write_text('{"schema_version": 1, "trial_id": "T1"}')
    return root


@pytest.fixture
def no_processing(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a trial was processed before the options were checked")

    monkeypatch.setattr(run_module, "process_trials", refuse)
    monkeypatch.setattr(batch, "process_trials", refuse)


def _one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "internal error" not in lines[0] and "Traceback" not in captured.err
    return lines[0]


@pytest.mark.parametrize("command", ["run", "process"])
def test_out_naming_a_file_is_refused_before_any_trial(
    command, trials, tmp_path, capsys, no_processing
):
    target = tmp_path / "results.txt"
    target.write_text("not a folder")
    assert _exit_status([command, str(trials), "--out", str(target)]) == 2
    assert "is a file" in _one_error_line(capsys)
    assert target.read_text() == "not a folder"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
@pytest.mark.parametrize("command", ["run", "process"])
def test_read_only_out_is_refused_before_any_trial(
    command, trials, tmp_path, capsys, no_processing
):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert _exit_status([command, str(trials), "--out", str(locked / "results")]) == 2
        assert "cannot write" in _one_error_line(capsys)
    finally:
        locked.chmod(0o755)


@pytest.mark.parametrize("command", ["run", "process"])
def test_empty_out_is_refused(command, trials, tmp_path, capsys, no_processing, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert _exit_status([command, str(trials), "--out", ""]) == 2
    assert "empty folder name" in _one_error_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("command", ["run", "process"])
def test_out_equal_to_the_trials_folder_is_refused(command, trials, capsys, no_processing):
    assert _exit_status([command, str(trials), "--out", str(trials)]) == 2
    assert "is the trials folder" in _one_error_line(capsys)
    assert sorted(p.name for p in trials.iterdir()) == ["T1"]


@pytest.mark.parametrize("command", ["run", "process"])
def test_a_scheduler_that_is_no_address_is_a_usage_error(
    command, trials, tmp_path, capsys, no_processing
):
    argv = [command, str(trials), "--out", str(tmp_path / "out"), "--scheduler", "nonsense"]
    assert _exit_status(argv) == 2
    assert "not a scheduler address" in _one_error_line(capsys)


def test_run_map_given_a_summary_json_is_refused_before_any_trial(
    trials, tmp_path, capsys, no_processing
):
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"bins": []}))
    argv = ["run", str(trials), "--out", str(tmp_path / "out"), "--map", str(summary)]
    assert _exit_status(argv) == 1
    assert str(summary) in _one_error_line(capsys)


def test_run_map_given_a_perturbation_dataset_is_refused_before_any_trial(
    trials, tmp_path, capsys, no_processing
):
    pytest.importorskip("xarray")
    import numpy as np
    import xarray as xr

    from pipeline.scan.store import FORMAT

    path = tmp_path / "perturb.nc"
    xr.Dataset(
        {"steps_to_fall": (("k_hat", "phi0_deg", "energy_hat"), np.zeros((2, 2, 2)))},
        coords={"k_hat": [2.0, 3.0], "phi0_deg": [60.0, 70.0], "energy_hat": [5.0, 6.0]},
        attrs={"groundrun_scan_format": FORMAT + "/1"},
    ).to_netcdf(path, engine="h5netcdf")
    argv = ["run", str(trials), "--out", str(tmp_path / "out"), "--map", str(path)]
    assert _exit_status(argv) == 1
    line = _one_error_line(capsys)
    assert str(path) in line and "'gr'" in line


def test_process_quiet_still_prints_errors_on_stderr(tmp_path, capsys):
    status = main(["process", str(tmp_path / "typo"), "--out", str(tmp_path / "q"), "--quiet"])
    captured = capsys.readouterr()
    assert status == 1
    assert "typo" in captured.err and captured.out == ""


def test_run_prints_failed_trials_on_stderr(trials, tmp_path, capsys):
    status = main(["run", str(trials), "--out", str(tmp_path / "out"), "--quiet"])
    captured = capsys.readouterr()
    assert status == 1
    assert "failed:" in captured.err and "failed:" not in captured.out


def test_validate_prints_errors_on_stderr_and_ends_with_a_summary(trials, tmp_path, capsys):
    status = main(["validate", str(trials), str(tmp_path / "typo")])
    captured = capsys.readouterr()
    assert status == 1
    assert "error:" in captured.err and "error:" not in captured.out
    last = captured.out.strip().splitlines()[-1]
    assert last.startswith("validate: 1 trial(s) checked, 0 OK, 1 with")
    assert "1 folder(s) without trials" in last


def test_the_same_folder_twice_is_processed_once(trials, tmp_path, capsys):
    out = tmp_path / "out"
    main(["process", str(trials / "T1"), str(trials / "T1"), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert "duplicate" not in err and "already used" not in err
    assert err.count("failed:") == 1


@pytest.mark.parametrize("command", ["run", "process"])
def test_out_that_cannot_be_created_is_refused_before_any_trial(
    command, trials, tmp_path, capsys, no_processing
):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert _exit_status([command, str(trials), "--out", str(blocker / "results")]) == 2
    assert "cannot write" in _one_error_line(capsys)


@pytest.mark.parametrize("command", ["run", "process"])
def test_a_folder_with_someone_elses_steps_csv_is_not_overwritten(
    command, trials, tmp_path, capsys, no_processing
):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "steps.csv").write_text("my own table\n")
    assert _exit_status([command, str(trials), "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert "steps.csv" in line and "--force" in line
    assert (out / "steps.csv").read_text() == "my own table\n"


def test_force_writes_into_a_folder_with_someone_elses_files(trials, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "steps.csv").write_text("my own table\n")
    main(["process", str(trials), "--out", str(out), "--quiet", "--force"])
    assert (out / "steps.csv").read_text().startswith("trial_id,")


def test_a_folder_groundrun_wrote_is_updated_without_force(trials, tmp_path, capsys):
    out = tmp_path / "out"
    main(["process", str(trials), "--out", str(out), "--quiet"])
    capsys.readouterr()
    main(["process", str(trials), "--out", str(out), "--quiet"])
    assert "--force" not in capsys.readouterr().err


def test_run_curves_without_fixed_gr_curves_is_refused_before_any_trial(
    trials, tmp_path, capsys, no_processing
):
    import pandas as pd

    from pipeline.maps.curves import TABLE_COLUMNS

    row = {c: 0 for c in TABLE_COLUMNS}
    row.update(policy="aperture", slice_energy_hat=9.7, slice_gr=float("nan"), kind="fold",
               turning="", status_first="bounds", status_last="bounds")  # fmt: skip
    path = tmp_path / "boundaries_E9.7_curves.csv"
    pd.DataFrame([row]).rename(columns={"angle_deg": "phi0_deg"}).to_csv(path, index=False)
    argv = ["run", str(trials), "--out", str(tmp_path / "out"), "--curves", str(path)]
    assert _exit_status(argv) == 1
    line = _one_error_line(capsys)
    assert str(path) in line and "fixed GR" in line


def test_run_curves_given_another_table_is_refused_naming_the_file(
    trials, tmp_path, capsys, no_processing
):
    path = tmp_path / "steps.csv"
    path.write_text("trial_id,k_hat\nt,5\n")
    argv = ["run", str(trials), "--out", str(tmp_path / "out"), "--curves", str(path)]
    assert _exit_status(argv) == 1
    line = _one_error_line(capsys)
    assert str(path) in line and "not a boundary-curves table" in line


def _cut_mid_row(data: bytes) -> bytes:
    return data[: data.rindex(b"\n", 0, len(data) - 1) + 12]  # into the last row's k_hat


def _row_deleted(data: bytes) -> bytes:
    lines = data.split(b"\n")
    return b"\n".join(lines[:2] + lines[3:])  # curve 0's point 1


def _not_utf8(data: bytes) -> bytes:
    return data[:60] + b"\xff\xfe" + data[62:]


def _nan_text(data: bytes) -> bytes:
    return data.replace(b"5.123456789", b"NaN", 1)


def _row_repeated(data: bytes) -> bytes:
    lines = data.split(b"\n")
    return b"\n".join([*lines[:3], lines[2], *lines[3:]])


def _empty(data: bytes) -> bytes:
    return b""


@pytest.mark.parametrize(
    "corrupt",
    [_cut_mid_row, _row_deleted, _row_repeated, _not_utf8, _nan_text, _empty],
    ids=lambda f: f.__name__,
)
def test_run_curves_given_a_corrupted_curves_file_is_refused_in_one_line_naming_it(
    corrupt, trials, tmp_path, capsys, no_processing
):
    from pipeline.workflow.run import overlay_curves
    from tests.maps.test_curves import fixed_gr_curves_file

    path = fixed_gr_curves_file(tmp_path / "boundaries_GR2_curves.csv")
    assert len(overlay_curves(path)) == 6  # whole, it is read
    path.write_bytes(corrupt(path.read_bytes()))
    argv = ["run", str(trials), "--out", str(tmp_path / "out"), "--curves", str(path)]
    assert _exit_status(argv) == 1
    line = _one_error_line(capsys)
    assert line.startswith(f"groundrun run: error: {path}: ")
    assert not (tmp_path / "out" / "manifest.json").exists()


def test_run_map_whose_values_were_damaged_is_refused_before_any_trial(
    trials, tmp_path, capsys, no_processing
):
    import numpy as np
    import xarray as xr

    from pipeline.scan.store import DIGEST_ATTR, FORMAT, variable_digest
    from tests.scan.test_store import flip_a_byte_of_a_value

    dims = ("k_hat", "phi0_deg", "energy_hat")
    values = {
        name: np.linspace(0.5, 2.5, 8).reshape(2, 2, 2) * scale
        for name, scale in (("gr", 1.0), ("psi", 0.3))
    }
    path = tmp_path / "map.nc"
    xr.Dataset(
        {name: (dims, v, {DIGEST_ATTR: variable_digest(v)}) for name, v in values.items()},
        coords={"k_hat": [2.0, 3.0], "phi0_deg": [60.0, 70.0], "energy_hat": [5.0, 6.0]},
        attrs={"groundrun_scan_format": FORMAT + "/1"},
    ).to_netcdf(path, engine="h5netcdf")
    from pipeline.workflow.overlay import check_overlay_map

    check_overlay_map(path)  # as written, it is a map the overlay can use
    flip_a_byte_of_a_value(path, "gr")
    argv = ["run", str(trials), "--out", str(tmp_path / "out"), "--map", str(path)]
    assert _exit_status(argv) == 1
    line = _one_error_line(capsys)
    assert str(path) in line and "variable 'gr'" in line and "SHA-256" in line


@pytest.mark.parametrize("command", ["run", "process"])
def test_a_folder_of_an_earlier_groundrun_without_a_manifest_is_refused_before_any_trial(
    command, trials, tmp_path, capsys, no_processing
):
    from pipeline.workflow.outputs import FAILED_COLUMNS

    out = tmp_path / "old_results"
    (out / "series").mkdir(parents=True)
    (out / "failed.csv").write_text(",".join(FAILED_COLUMNS) + "\n")
    (out / "series" / "GONE_T01.parquet").write_bytes(b"PAR1")
    assert _exit_status([command, str(trials), "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert str(out) in line and "series/GONE_T01.parquet" in line and "--force" in line
    assert sorted(p.name for p in out.iterdir()) == ["failed.csv", "series"]
