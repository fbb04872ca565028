"""The command line's contract: help, exit statuses, one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from pipeline import cli


def test_help_lists_every_available_subcommand(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for name in cli._available_commands():
        assert name in out


def test_bad_usage_exits_2(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["no-such-command"])
    assert exit_info.value.code == 2


def test_unknown_settings_key_is_a_one_line_data_error(tmp_path, capsys):
    bad = tmp_path / "settings.toml"
    bad.write_text("[filter]\nforce_cutof_hz = 50\n")
    status = cli.main(["settings", "--settings", str(bad)])
    err = capsys.readouterr().err.strip()
    assert status == 1
    assert len(err.splitlines()) == 1
    assert "filter.force_cutof_hz" in err and str(bad) in err


def test_settings_command_prints_the_merged_settings(tmp_path, capsys):
    path = tmp_path / "settings.toml"
    path.write_text("[filter]\nforce_cutoff_hz = 50\n")
    assert cli.main(["settings", "--settings", str(path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["settings"]["filter"]["force_cutoff_hz"] == 50
    assert printed["source"] == str(path)


def test_python_dash_m_pipeline_runs_the_cli():
    result = subprocess.run(
        [sys.executable, "-m", "pipeline", "--version"], capture_output=True, text=True
    )
    assert result.returncode == 0
    assert result.stdout.startswith("groundrun ")


#: Libraries that take seconds to import; no command's options need them.
HEAVY = ("numba", "llvmlite", "pandas", "scipy", "xarray", "dask", "distributed", "matplotlib",
         "statsmodels", "pyarrow", "cv2")  # fmt: skip

# in a fresh interpreter: the parser is built (and its help printed), then the loaded modules listed
_MODULES_AFTER_HELP = r"""
import contextlib, io, json, sys
from pipeline import cli
with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
    cli.main(["--help"])
with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
    cli.main(["map", "--help"])
print(json.dumps(sorted(sys.modules)))
"""


def test_building_the_parser_loads_no_heavy_library():
    # `groundrun --help` (and every command's start) builds every command's options: the
    # solver, the scan engine, pandas and the plots load only when a command runs
    done = subprocess.run(
        [sys.executable, "-c", _MODULES_AFTER_HELP], capture_output=True, text=True, check=True
    )
    loaded = set(json.loads(done.stdout.strip().splitlines()[-1]))
    assert "pipeline.commands.map" in loaded and "pipeline.scan.cli_args" in loaded
    assert sorted(name for name in HEAVY if name in loaded) == []
    assert "pipeline.scan.engine" not in loaded and "pipeline.bslip" not in loaded


def _with_stdout_closed_early(*args: str, cwd=None) -> subprocess.CompletedProcess:
    # The reader goes before the command writes a byte (as `| head -1` does once it has its
    # line): the parent holds the pipe's only read end and closes it at once.
    process = subprocess.Popen(
        [sys.executable, "-m", "pipeline", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=cwd,
    )
    process.stdout.close()
    stderr = process.stderr.read().decode()
    process.stderr.close()
    return subprocess.CompletedProcess(process.args, process.wait(), stdout=None, stderr=stderr)


def test_closed_stdout_stops_quietly_with_the_sigpipe_status():
    result = _with_stdout_closed_early("settings")  # some 10 kB of JSON
    assert result.returncode == cli.STDOUT_CLOSED_STATUS == 141
    assert result.stderr == ""


def test_stats_piped_into_a_reader_that_leaves_early_stops_quietly(tmp_path):
    # `groundrun stats RESULTS | head -1` on a results folder
    from tests.workflow.written_tables import as_written

    trials = pd.DataFrame(
        {
            "trial_id": [f"T{i}" for i in range(6)],
            "animal_id": ["A", "B", "C"] * 2,
            "alpha0_deg": [55.0, 56.0, 57.0, 58.0, 59.0, 60.0],
            "phi_leg0_deg": [58.0, 59.0, 60.0, 61.0, 62.0, 63.0],
            "phi0_deg": [62.0, 63.0, 64.0, 66.0, 67.0, 68.0],
            "accepted": [True] * 6,
        }
    )
    gr = [0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 0.9, 1.1, 1.3, 1.5, 1.7, 1.9]
    steps = pd.DataFrame(
        {
            "trial_id": [t for t in trials.trial_id for _ in range(2)],
            "animal_id": [a for a in trials.animal_id for _ in range(2)],
            "step": [1, 2] * 6,
            "gr": gr,
            "k_hat": [1.2 * g + 3.2 + 0.01 * (i % 3) for i, g in enumerate(gr)],
            "psi": [0.27 * g + 0.88 - 0.01 * (i % 2) for i, g in enumerate(gr)],
        }
    )
    as_written(trials, "trials").to_csv(tmp_path / "trials.csv", index=False)
    as_written(steps, "steps").to_csv(tmp_path / "steps.csv", index=False)
    result = _with_stdout_closed_early("stats", str(tmp_path))
    assert result.stderr == ""
    assert result.returncode == 141
    assert (tmp_path / "stats" / "table2_regressions.md").is_file()  # the work was done


def test_a_broken_pipe_that_is_not_stdout_is_still_an_internal_error(tmp_path, monkeypatch, capsys):
    def broken(args, settings):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr("pipeline.commands.settings.run", broken)
    with open(tmp_path / "stdout.txt", "w") as stdout:  # open, with its reader still there
        monkeypatch.setattr(sys, "stdout", stdout)
        status = cli.main(["settings"])
    assert status == 1
    assert "internal error: BrokenPipeError" in capsys.readouterr().err


def test_blas_is_single_threaded_unless_the_user_chose_a_thread_count(monkeypatch):
    for name in cli.BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    cli.single_threaded_blas()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.delenv("OPENBLAS_NUM_THREADS")
    monkeypatch.setenv("OMP_NUM_THREADS", "3")  # OpenBLAS reads this one too
    cli.single_threaded_blas()
    assert "OPENBLAS_NUM_THREADS" not in os.environ


def test_the_command_line_module_loads_no_blas_before_it_chooses_the_thread_count():
    # OpenBLAS reads its thread count once, when NumPy loads it: after main() has set it
    done = subprocess.run(
        [sys.executable, "-c", "import sys, pipeline.cli; print('numpy' in sys.modules)"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert done.stdout.strip() == "False"
