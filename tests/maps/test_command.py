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
