"""``groundrun boundary``: files, checks, errors."""

from __future__ import annotations

import json

from pipeline.cli import main


def test_boundary_command_writes_the_files_and_reports_the_grid_checks(capsys, tmp_path):
    argv = ["boundary", "--energy", "9.717391304347826", "--n", "8", "--out", str(tmp_path)]
    assert main([*argv, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["traced_points"] > 0 and d["changed_cells_near_curve"] == d["changed_cells"]
    assert sorted(p.rsplit(".", 1)[1] for p in d["files"]) == ["csv", "csv", "png", "svg"]
    c = d["traced_curves"]
    assert c["curves"] > 0 and c["points_near_grid_boundary"] == c["points"]
    assert any(p.endswith("_curves.csv") for p in d["files"])
    assert main([*argv, "--no-curves"]) == 0
    out = capsys.readouterr().out
    assert "within one cell of a traced point" in out and "continued" not in out


def test_bad_grid_size_is_a_usage_error(capsys, tmp_path):
    assert main(["boundary", "--energy", "6", "--n", "2", "--out", str(tmp_path)]) != 0
    assert "--n" in capsys.readouterr().err


def test_boundary_at_fixed_gr(capsys, tmp_path):
    argv = ["boundary", "--gr", "2", "--n", "8", "--out", str(tmp_path), "--json"]
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["gr"] == 2.0 and d["traced_points"] > 0
    assert any(p.endswith("boundaries_GR2.csv") for p in d["files"])


def test_out_that_is_a_file_is_a_usage_error(capsys, tmp_path):
    target = tmp_path / "file.txt"
    target.write_text("x")
    assert main(["boundary", "--energy", "6", "--n", "4", "--out", str(target)]) != 0
    assert "not a directory" in capsys.readouterr().err


def test_boundary_for_the_attack_policy(capsys, tmp_path):
    argv = ["boundary", "--energy", "9.717391304347826", "--n", "6", "--policy", "attack",
            "--out", str(tmp_path), "--json"]  # fmt: skip
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["policy"] == "attack" and d["changed_cells_near_curve"] == d["changed_cells"]
