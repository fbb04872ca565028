"""``groundrun map`` with the periodic evaluator: summary JSON, plots, the fixed-attack map."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline import cli
from pipeline.scan import load_scan


@pytest.mark.slow  # two process-pool scans: ~25 s on a loaded 2-core machine
def test_map_command_writes_map_attack_map_summary_and_plots(tmp_path, capsys):
    settings = tmp_path / "settings.toml"
    settings.write_text("[scan]\nchunk_points = 14\n")
    out, attack, summary, plots = (tmp_path / "m.nc", tmp_path / "a.nc", tmp_path / "s.json", tmp_path / "plots")  # fmt: skip
    status = cli.main(
        ["map", "--k-hat-range", "4", "7", "--phi0-range", "55", "70", "--energy-range", "5", "12",
         "--n", "3", "--out", str(out), "--quiet", "--settings", str(settings),
         "--summary-json", str(summary), "--plots", str(plots), "--attack-out", str(attack)]
    )  # fmt: skip
    assert status == 0
    printed = capsys.readouterr().out
    assert "fraction_periodic" in printed
    ds = load_scan(out)
    s = json.loads(summary.read_text())
    assert s["n_points"] == 27 and s["n_periodic"] == int(ds["exists"].sum()) > 0
    att = load_scan(attack)
    # the attack map's alpha0 axis covers every touch-down angle of the aperture solutions
    td = ds["td_angle_deg"].values[ds["exists"].values]
    assert att["alpha0_deg"].values.min() <= td.min() and att["alpha0_deg"].values.max() >= td.max()
    assert s["attack_map"]["n_points"] == 27 and "fixed_attack_volume_ratio" in s
    assert {p.name for p in plots.iterdir()} >= {"fig4a_psi.png", "fig4a_psi.svg", "fig4c_stability_aperture.svg", "fig4d_stability_attack.png"}  # fmt: skip
    assert np.all(ds["status"].values[ds["exists"].values] == "ok")


def test_map_options_need_the_periodic_evaluator(tmp_path, capsys):
    args = [
        "map",
        "--evaluator",
        "admissible",
        "--n",
        "2",
        "--out",
        str(tmp_path / "m.nc"),
        "--quiet",
    ]
    assert cli.main([*args, "--summary-json", str(tmp_path / "s.json")]) == 2
    assert "need --evaluator periodic" in capsys.readouterr().err


def _map_args(*extra):
    import argparse

    from pipeline.commands import map as map_command

    parser = argparse.ArgumentParser()
    map_command.add_arguments(parser)
    return parser.parse_args(["--out", "m.nc", *extra])


def test_auto_search_runs_both_searches_on_a_small_grid_and_exhaustive_on_a_large_one():
    from pipeline.maps.command import settings_for_map
    from pipeline.settings import default_settings

    settings = default_settings()
    limit = int(settings["maps"]["auto_both_max_points"])
    assert settings["maps"]["search"] == "auto"
    small, note_small = settings_for_map(_map_args(), settings, n_points=24**3)
    large, note_large = settings_for_map(_map_args(), settings, n_points=limit + 1)
    assert small["maps"]["search"] == "both" and "both" in note_small
    assert large["maps"]["search"] == "exhaustive" and "--search both" in note_large
    assert settings_for_map(_map_args(), settings, n_points=limit)[0]["maps"]["search"] == "both"


def test_an_explicit_search_is_kept_on_a_large_grid():
    from pipeline.maps.command import settings_for_map
    from pipeline.settings import default_settings

    settings, note = settings_for_map(
        _map_args("--search", "both"), default_settings(), n_points=10**6
    )
    assert settings["maps"]["search"] == "both" and note is None
