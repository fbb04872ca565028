"""``groundrun map``: options, one-line errors, and a killed run resumed to the same dataset."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline import cli
from pipeline.scan import load_scan, scan_metadata

REPO = Path(__file__).resolve().parents[2]


def settings_file(tmp_path, chunk_points):
    path = tmp_path / "settings.toml"
    path.write_text(f"[scan]\nchunk_points = {chunk_points}\n")
    return str(path)


def test_map_writes_the_grid_it_was_given(tmp_path, capsys):
    out = tmp_path / "m.nc"
    status = cli.main(
        [
            "map",
            "--evaluator",
            "admissible",
            "--k-hat-range",
            "2",
            "8",
            "--phi0-range",
            "50",
            "70",
            "--energy-range",
            "2",
            "12",
            "--n",
            "4",
            "--n-energy",
            "6",
            "--out",
            str(out),
            "--quiet",
            "--settings",
            settings_file(tmp_path, 10),
        ]
    )
    assert status == 0
    ds = load_scan(out)
    assert dict(ds.sizes) == {"k_hat": 4, "phi0_deg": 4, "energy_hat": 6}
    np.testing.assert_array_equal(ds["phi0_deg"].values, np.linspace(50, 70, 4))
    assert (out.parent / "m.nc.chunks" / "manifest.json").is_file()
    assert scan_metadata(ds)["chunk_points"] == 10
    assert capsys.readouterr().err == ""


def test_attack_policy_needs_its_own_angle_range(tmp_path, capsys):
    out = str(tmp_path / "m.nc")
    assert cli.main(["map", "--evaluator", "admissible", "--policy", "attack", "--out", out]) == 2
    assert "--alpha0-range" in capsys.readouterr().err
    assert (
        cli.main(
            [
                "map",
                "--evaluator",
                "admissible",
                "--phi0-range",
                "40",
                "60",
                "--policy",
                "attack",
                "--alpha0-range",
                "50",
                "80",
                "--out",
                out,
            ]
        )
        == 2
    )
    status = cli.main(
        [
            "map",
            "--evaluator",
            "admissible",
            "--policy",
            "attack",
            "--alpha0-range",
            "50",
            "80",
            "--n",
            "3",
            "--out",
            out,
            "--quiet",
        ]
    )
    assert status == 0 and "alpha0_deg" in load_scan(out).dims


def test_changed_arguments_on_an_existing_scan_dir_are_one_line_errors(tmp_path, capsys):
    args = [
        "map",
        "--evaluator",
        "admissible",
        "--n",
        "3",
        "--out",
        str(tmp_path / "m.nc"),
        "--quiet",
    ]
    assert cli.main(args) == 0
    assert cli.main([*args, "--n-energy", "4"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "manifest.json" in err and "grid.axes[2].count" in err


def test_an_evaluator_that_cannot_be_imported_is_a_one_line_error(tmp_path, capsys):
    assert (
        cli.main(
            [
                "map",
                "--n",
                "2",
                "--evaluator",
                "no_such_package.module:evaluate_chunk",
                "--out",
                str(tmp_path / "m.nc"),
            ]
        )
        == 1
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no_such_package.module" in err
    assert not (tmp_path / "m.nc.chunks").exists()


def run_map(tmp_path, name, extra=()):
    return [
        sys.executable,
        "-m",
        "pipeline",
        "map",
        "--evaluator",
        "tests.scan.toy_evaluators:slow",
        "--n",
        "4",
        "--out",
        str(tmp_path / name),
        "--settings",
        settings_file(tmp_path, 4),
        "--quiet",
        *extra,
    ]


def test_a_killed_map_resumed_gives_the_same_dataset_as_an_uninterrupted_one(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    # 64 points in 16 chunks of 0.2 s: kill the whole process group (pool workers too) mid-way.
    process = subprocess.Popen(
        run_map(tmp_path, "killed.nc"),
        cwd=REPO,
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    chunk_dir = tmp_path / "killed.nc.chunks"
    deadline = time.monotonic() + 60
    while (
        len(list(chunk_dir.glob("chunk_*.npz"))) < 3
        and time.monotonic() < deadline
        and process.poll() is None
    ):
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    n_before = len(list(chunk_dir.glob("chunk_*.npz")))
    assert process.returncode == -signal.SIGKILL and 3 <= n_before < 16
    assert not (tmp_path / "killed.nc").exists()

    resumed = subprocess.run(
        run_map(tmp_path, "killed.nc")[:-1],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"({16 - n_before} computed, {n_before} reused)" in resumed.stderr
    whole = subprocess.run(
        run_map(tmp_path, "whole.nc"),
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert whole.returncode == 0, whole.stderr
    assert load_scan(tmp_path / "killed.nc").identical(load_scan(tmp_path / "whole.nc"))


@pytest.mark.cluster
def test_workers_option_runs_on_a_local_cluster(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    on_cluster = subprocess.run(
        run_map(tmp_path, "c.nc", ["--workers", "2"]),
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert on_cluster.returncode == 0, on_cluster.stderr
    on_pool = subprocess.run(
        run_map(tmp_path, "p.nc"), cwd=REPO, env=env, capture_output=True, text=True, timeout=120
    )
    assert on_pool.returncode == 0, on_pool.stderr
    assert load_scan(tmp_path / "c.nc").identical(load_scan(tmp_path / "p.nc"))


def test_a_typo_sized_grid_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "map.nc"
    assert cli.main(["map", "--n", "100000", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "1e+15 points" in err and "--force" in err
    assert not any(tmp_path.iterdir())


def test_outputs_that_cannot_be_written_are_refused_before_the_scan(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    argv = ["map", "--n", "2", "--out", str(blocker / "m.nc"), "--evaluator", "admissible"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot write" in err


def test_an_existing_file_that_is_not_a_scan_is_not_replaced_without_force(tmp_path, capsys):
    out = tmp_path / "notes.nc"
    out.write_text("my notes")
    argv = ["map", "--n", "2", "--out", str(out), "--evaluator", "admissible", "--quiet"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "not a scan groundrun wrote" in err and "--force" in err
    assert out.read_text() == "my notes"
    assert cli.main([*argv, "--force"]) == 0
    assert cli.main(argv) == 0  # a scan groundrun wrote is replaced by a rerun


def test_workers_without_the_cluster_extra_is_a_one_line_usage_error(tmp_path, capsys, monkeypatch):
    # an environment installed without groundrun[cluster]: `import distributed` fails
    monkeypatch.setitem(sys.modules, "distributed", None)
    args = ["map", "--evaluator", "admissible", "--n", "2", "--out", str(tmp_path / "m.nc")]
    assert cli.main([*args, "--quiet", "--workers", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "--workers" in err and "pip install 'groundrun[cluster]'" in err
    assert cli.main([*args, "--quiet", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "--scheduler" in capsys.readouterr().err
    # the local pool needs no Dask
    assert cli.main([*args, "--quiet"]) == 0


def test_curves_without_plots_or_a_bad_curves_file_is_refused_before_the_scan(tmp_path, capsys):
    out = tmp_path / "map.nc"
    curves = tmp_path / "c.csv"
    curves.write_text("kind,k_hat\nfold,5\n")
    assert cli.main(["map", "--n", "2", "--out", str(out), "--curves", str(curves)]) == 2
    assert "--plots" in capsys.readouterr().err
    argv = ["map", "--n", "2", "--out", str(out), "--plots", str(tmp_path / "p"), "--curves", str(curves)]  # fmt: skip
    assert cli.main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(curves) in err and "missing column" in err
    assert not out.exists()


def test_a_map_another_scan_is_writing_is_refused_and_the_lock_is_gone_after_a_scan(
    tmp_path, capsys
):
    from pipeline.fileio import hold_output_lock

    out = tmp_path / "m.nc"
    argv = ["map", "--n", "2", "--out", str(out), "--evaluator", "admissible", "--quiet"]
    with hold_output_lock(tmp_path / ".m.nc.lock", command="groundrun map"):
        assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(out) in err[0] and f"PID {os.getpid()}, groundrun map" in err[0]
    assert not out.exists() and not (tmp_path / "m.nc.chunks").exists()
    assert cli.main(argv) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.nc", "m.nc.chunks"]
