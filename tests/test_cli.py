"""The command line's contract: help, exit statuses, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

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
