"""``groundrun fixed-point``: JSON keys, table, policies, GR, errors."""

from __future__ import annotations

import json
import math

from pipeline.cli import main

REQUIRED = {
    "k_hat",
    "energy_hat",
    "policy",
    "status",
    "y_hat",
    "x_rel_hat",
    "psi",
    "gr",
    "eigenvalues",
    "stability",
}


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_json_output_has_the_issue_keys(capsys):
    d = _json(capsys, ["fixed-point", "--k-hat", "5.3", "--phi0", "65", "--energy", "10", "--json"])
    assert REQUIRED <= set(d) and "phi0_deg" in d
    assert d["status"] == "ok" and d["stability"] == "unstable_spiral"
    assert all(len(pair) == 2 for pair in d["eigenvalues"])
    assert {"period", "contact_time", "double_support_time", "td_angle_deg"} <= set(d)
    assert d["gr"] <= math.sqrt(2 * d["energy_hat"])


def test_paths_agree_through_the_cli(capsys):
    base = ["fixed-point", "--k-hat", "5.3", "--phi0", "65", "--energy", "10", "--json"]
    fast = _json(capsys, base)
    ref = _json(capsys, [*base, "--path", "reference"])
    assert abs(fast["y_hat"] - ref["y_hat"]) < 1e-8 and ref["path"] == "reference"


def test_attack_policy_and_table(capsys):
    assert main(["fixed-point", "--k-hat", "5.3", "--alpha0", "49.8547", "--energy", "10"]) == 0
    out = capsys.readouterr().out
    assert "alpha0_deg" in out and "stability" in out and "saddle" in out


def test_gr_instead_of_energy(capsys):
    d = _json(capsys, ["fixed-point", "--k-hat", "5.3", "--phi0", "65", "--gr", "3.0", "--json"])
    assert d["status"] == "ok" and abs(d["gr"] - 3.0) < 1e-9


def test_no_fixed_point_is_a_status_not_an_error(capsys):
    d = _json(capsys, ["fixed-point", "--k-hat", "10", "--phi0", "50", "--energy", "8", "--json"])
    assert d["status"] == "no_admissible_ltp" and d["y_hat"] is None
    assert main(["fixed-point", "--k-hat", "10", "--phi0", "50", "--energy", "8"]) == 0
    assert "no_admissible_ltp" in capsys.readouterr().out


def test_usage_errors(capsys):
    assert main(["fixed-point", "--k-hat", "5.3", "--energy", "10", "--policy", "aperture"]) == 2
    assert "--phi0" in capsys.readouterr().err
    assert main(["fixed-point", "--k-hat", "5.3", "--phi0", "200", "--energy", "10"]) == 1
    assert "phi0_deg" in capsys.readouterr().err


def test_search_option_and_found_by(capsys):
    base = ["fixed-point", "--k-hat", "2.889", "--alpha0", "25", "--energy", "4.5", "--json"]
    paper = _json(capsys, [*base, "--search", "paper"])
    assert paper["status"] == "newton_diverged" and paper["found_by"] == ""
    both = _json(capsys, base)
    assert both["status"] == "ok" and both["found_by"] == "exhaustive"
    assert both["stability"] == "saddle" and both["derivatives"] == "exact"


def test_all_lists_every_fixed_point(capsys):
    argv = ["fixed-point", "--k-hat", "2.3478260869565215", "--phi0", "73.91304347826087",
            "--energy", "2.0869565217391304", "--all"]  # fmt: skip
    d = _json(capsys, [*argv, "--json"])
    assert d["status"] == "ok" and d["n_fixed_points"] == 2
    assert d["points"][0]["y_hat"] > d["points"][1]["y_hat"]
    assert main(argv) == 0
    assert "fixed point 2 of 2" in capsys.readouterr().out


def test_exact_derivatives_on_the_reference_path_is_a_usage_error(capsys):
    argv = ["fixed-point", "--k-hat", "5.3", "--phi0", "65", "--energy", "10", "--path",
            "reference", "--derivatives", "exact"]  # fmt: skip
    assert main(argv) != 0
    assert "fast" in capsys.readouterr().err
