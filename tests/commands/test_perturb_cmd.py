"""``groundrun perturb``: one point as JSON, a map with summary, plots and animation, usage errors."""

from __future__ import annotations

import json

import pytest
from PIL import Image

from pipeline import cli
from pipeline.perturb.experiment import steps_to_fall


def test_single_point_json_has_the_required_keys(capsys):
    args = [
        "perturb",
        "--k-hat",
        "5.3",
        "--phi0",
        "65",
        "--energy",
        "10",
        "--order",
        "down-up",
        "--height",
        "0.1",
        "--json",
    ]
    assert cli.main(args) == 0
    record = json.loads(capsys.readouterr().out)
    expected = steps_to_fall(
        5.3, energy_hat=10.0, phi0_deg=65.0, order="down-up", height_fraction=0.1
    )
    assert record["steps"] == expected.steps
    assert record["first_flight_step"] == expected.first_flight_step
    assert record["fall_reason"] == expected.fall_reason
    assert record["policy"] == "aperture" and record["phi0_deg"] == 65.0


def test_height_reference_option_runs_the_length_unit_reading(capsys):
    from pipeline.perturb.rules import Rules

    args = ["perturb", "--k-hat", "5.3", "--phi0", "65", "--energy", "10", "--json"]
    assert cli.main([*args, "--height-reference", "length_unit"]) == 0
    record = json.loads(capsys.readouterr().out)
    expected = steps_to_fall(
        5.3,
        energy_hat=10.0,
        phi0_deg=65.0,
        height_fraction=0.1,
        rules=Rules(height_reference="length_unit"),
    )
    assert record["rules"]["height_reference"] == "length_unit"
    assert (record["steps"], record["fall_reason"]) == (expected.steps, expected.fall_reason)
    assert cli.main(args) == 0
    default = json.loads(capsys.readouterr().out)
    assert default["rules"]["height_reference"] == "leg_rest_length"
    assert default["steps"] != record["steps"]  # 40 (0.53 step) vs 50 (0.1 step) at this point


def test_unperturbed_point_prints_null_fall_reason_and_flight(capsys):
    args = [
        "perturb",
        "--k-hat",
        "5.3",
        "--phi0",
        "65",
        "--energy",
        "10",
        "--height",
        "0",
        "--json",
    ]
    assert cli.main(args) == 0
    record = json.loads(capsys.readouterr().out)
    assert (record["steps"], record["fall_reason"], record["first_flight_step"]) == (50, None, None)


def test_attack_policy_from_alpha0_alone(capsys):
    args = [
        "perturb",
        "--k-hat",
        "5.3",
        "--alpha0",
        "49.85",
        "--energy",
        "10",
        "--order",
        "down-up",
        "--json",
    ]
    assert cli.main(args) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["policy"] == "attack" and record["alpha0_deg"] == 49.85
    assert record["fall_reason"] == "touchdown_impossible" and record["steps"] == 0


def test_settings_file_changes_a_rule(tmp_path, capsys):
    settings = tmp_path / "s.toml"
    settings.write_text("[perturb]\nallow_flight = false\n")
    args = [
        "perturb",
        "--k-hat",
        "5.3",
        "--phi0",
        "65",
        "--energy",
        "10",
        "--json",
        "--settings",
        str(settings),
    ]
    assert cli.main(args) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["fall_reason"] == "flight_not_allowed"
    assert record["rules"]["allow_flight"] is False


@pytest.mark.parametrize(
    "args",
    [
        ["perturb", "--k-hat", "5.3", "--energy", "10"],  # no angle
        ["perturb", "--k-hat", "5.3", "--phi0", "65"],  # no energy
        ["perturb", "--k-hat", "5.3", "--phi0", "65", "--energy", "10", "--order", "both"],
        ["perturb", "--k-hat", "5.3", "--phi0", "65", "--energy", "10", "--summary-json", "s.json"],
        ["perturb", "--map", "m.nc"],  # no --out
        ["perturb", "--k-hat", "5.3", "--phi0", "65", "--energy", "10", "--animation", "a.mp4"],
    ],
)
def test_usage_errors_exit_2_with_one_line(args, capsys):
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1


def test_bad_height_is_a_usage_error_naming_the_option(capsys):
    args = ["perturb", "--k-hat", "5.3", "--phi0", "65", "--energy", "10", "--height", "-0.1"]
    with pytest.raises(SystemExit) as exit_:
        cli.main(args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "--height" in err.splitlines()[-1]


def test_missing_map_file_is_a_one_line_data_error(tmp_path, capsys):
    args = [
        "perturb",
        "--map",
        str(tmp_path / "none.nc"),
        "--out",
        str(tmp_path / "p.nc"),
        "--quiet",
    ]
    assert cli.main(args) == 1
    assert "scan file not found" in capsys.readouterr().err


def test_map_run_writes_summary_plots_and_animation(tmp_path, capsys):
    map_file = tmp_path / "map.nc"
    settings = tmp_path / "s.toml"
    settings.write_text("[perturb]\nanimation_steps = 1\nanimation_fps = 5\n")
    grid = [
        "--k-hat-range",
        "4",
        "7",
        "--phi0-range",
        "55",
        "70",
        "--energy-range",
        "6",
        "12",
        "--n",
        "2",
    ]
    assert (
        cli.main(["map", "--evaluator", "fixed-point", *grid, "--out", str(map_file), "--quiet"])
        == 0
    )
    summary_file = tmp_path / "summary.json"
    gif = tmp_path / "run.gif"
    args = [
        "perturb", "--map", str(map_file), "--out", str(tmp_path / "p.nc"), "--summary-json", str(summary_file),
        "--plots", str(tmp_path / "plots"), "--animation", str(gif), "--quiet", "--settings", str(settings),
    ]  # fmt: skip
    assert cli.main(args) == 0
    out = capsys.readouterr().out
    assert "50 steps" in out and "(paper 87 %)" in out
    summary = json.loads(summary_file.read_text())
    assert set(summary["orders"]) == {"down-up", "up-down"}
    assert set(summary["orders"]["down-up"]["bins"]) == {"50", "25-49", "15-24", "1-14", "0"}
    assert summary["paper"]["bins"]["50"] == 0.87
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == sorted(
        f"{stem}_{order}.{ext}"
        for stem in ("fig5a_steps_to_fall", "fig5b_first_flight")
        for order in ("down_up", "up_down")
        for ext in ("png", "svg")
    )
    with Image.open(gif) as image:
        assert image.n_frames >= 2
    assert summary["animation"]["frames"] >= 2


def test_a_map_without_fixed_points_is_a_one_line_data_error(tmp_path, capsys):
    map_file = tmp_path / "adm.nc"
    assert (
        cli.main(
            ["map", "--evaluator", "admissible", "--n", "2", "--out", str(map_file), "--quiet"]
        )
        == 0
    )
    assert (
        cli.main(["perturb", "--map", str(map_file), "--out", str(tmp_path / "p.nc"), "--quiet"])
        == 1
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no fixed-point variables" in err
