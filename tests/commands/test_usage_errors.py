"""Bad usage exits 2 with one line on stderr before any work: out-of-range values, contradictions."""

from __future__ import annotations

import pytest

from pipeline.cli import main


def _exit_status(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        return exc.code


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["fixed-point", "--k-hat", "-5", "--phi0", "65", "--energy", "3"], "--k-hat"),
        (["fixed-point", "--k-hat", "5", "--phi0", "65", "--energy", "inf"], "--energy"),
        (["fixed-point", "--k-hat", "5", "--phi0", "nan", "--energy", "3"], "--phi0"),
        (["fixed-point", "--k-hat", "5", "--phi0", "65", "--gr", "0"], "--gr"),
        (
            ["perturb", "--k-hat", "5", "--phi0", "65", "--energy", "3", "--height", "-0.1"],
            "--height",
        ),
        (["map", "--n", "0", "--out", "never.nc"], "--n"),
        (["map", "--n-energy", "-2", "--out", "never.nc"], "--n-energy"),
        (["map", "--k-hat-range", "2", "inf", "--out", "never.nc"], "--k-hat-range"),
        (["run", "trials", "--out", "never", "--uncertainty", "1"], "--uncertainty"),
        (["run", "trials", "--out", "never", "--uncertainty", "many"], "--uncertainty"),
    ],
)
def test_out_of_range_option_values_are_usage_errors(argv, option, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _exit_status(argv) == 2
    captured = capsys.readouterr()
    assert option in captured.err and captured.out == ""
    assert "(0, inf]" not in captured.err
    assert not any(tmp_path.iterdir())  # refused before anything was written


def test_an_empty_grid_range_is_a_usage_error(capsys, tmp_path):
    argv = ["map", "--k-hat-range", "5", "5", "--n-k-hat", "3", "--out", str(tmp_path / "m.nc")]
    status = _exit_status(argv)
    err = capsys.readouterr().err
    assert status == 2, err
    assert "k_hat" in err


def test_a_gr_too_large_is_reported_by_its_own_name(capsys):
    argv = ["fixed-point", "--k-hat", "5", "--phi0", "65", "--gr", "1e308", "--json"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert '"gr_not_reached"' in out and "energy_hat'" not in out


@pytest.mark.parametrize(
    "argv",
    [
        ["fixed-point", "--k-hat", "5", "--phi0", "65", "--alpha0", "50", "--energy", "8"],
        ["fixed-point", "--k-hat", "5", "--policy", "aperture", "--alpha0", "50", "--energy", "8"],
        ["fixed-point", "--k-hat", "5", "--policy", "attack", "--phi0", "65", "--energy", "8"],
        ["perturb", "--k-hat", "5", "--phi0", "65", "--alpha0", "50", "--energy", "8"],
        ["perturb", "--k-hat", "5", "--policy", "attack", "--phi0", "65", "--energy", "8"],
    ],
)
def test_a_policy_with_the_other_policys_angle_is_refused(argv, capsys):
    assert _exit_status(argv) == 2
    err = capsys.readouterr().err
    assert "policy" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "extra",
    [["--processes", "2", "--workers", "2"], ["--processes", "2", "--scheduler", "tcp://h:8786"]],
)
def test_two_backends_at_once_are_refused(extra, capsys, tmp_path):
    argv = ["run", str(tmp_path), "--out", str(tmp_path / "never"), *extra]
    assert _exit_status(argv) == 2
    err = capsys.readouterr().err
    assert "give one backend" in err
    assert not (tmp_path / "never").exists()


def test_workers_and_scheduler_together_are_refused(capsys):
    argv = ["map", "--workers", "2", "--scheduler", "tcp://h:8786", "--out", "never.nc"]
    assert _exit_status(argv) == 2
    assert "not allowed with" in capsys.readouterr().err
