"""``groundrun report RESULTS/``: the page of an existing results folder; one-line errors otherwise."""

from __future__ import annotations

import json

import pytest

from pipeline.cli import main


@pytest.fixture
def run_folder(tmp_path, capsys):
    """A results folder of `groundrun run` whose one trial failed (quick: nothing is processed)."""
    root = tmp_path / "trials"
    (root / "T1").mkdir(parents=True)
    (root / "T1" / "trial.json").write_text('{"schema_version": 1, "trial_id": "T1"}')
    out = tmp_path / "results"
    assert main(["run", str(root), "--out", str(out), "--quiet"]) == 1
    capsys.readouterr()
    return out


def test_run_writes_the_report_and_lists_it_in_the_manifest(run_folder):
    manifest = json.loads((run_folder / "manifest.json").read_text())
    assert "report.html" in manifest["outputs"]
    page = (run_folder / "report.html").read_text(encoding="utf-8")
    assert 'id="problems-failed"' in page and "T1" in page


def test_report_rewrites_the_page_of_a_results_folder(run_folder, capsys):
    (run_folder / "report.html").unlink()
    assert main(["report", str(run_folder)]) == 0
    assert "report.html" in capsys.readouterr().out
    assert 'id="problems-failed"' in (run_folder / "report.html").read_text(encoding="utf-8")


def test_a_folder_that_is_not_a_results_folder_is_one_line_naming_the_manifest(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert f"{tmp_path / 'manifest.json'}: not found" in err and "Traceback" not in err


def test_a_manifest_without_its_inputs_names_the_key(run_folder, capsys):
    manifest = json.loads((run_folder / "manifest.json").read_text())
    del manifest["inputs"]
    (run_folder / "manifest.json").write_text(json.dumps(manifest))
    assert main(["report", str(run_folder)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "manifest.json" in err and "'inputs'" in err


def test_out_naming_a_folder_is_a_usage_error(run_folder, capsys):
    assert main(["report", str(run_folder), "--out", str(run_folder)]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_a_file_groundrun_did_not_write_is_replaced_only_with_force(run_folder, tmp_path, capsys):
    notes = tmp_path / "notes.html"
    notes.write_text("<p>my notes</p>")
    assert main(["report", str(run_folder), "--out", str(notes)]) == 2
    assert "not a report groundrun wrote" in capsys.readouterr().err
    assert notes.read_text() == "<p>my notes</p>"
    assert main(["report", str(run_folder), "--out", str(notes), "--force"]) == 0
    assert "groundrun report" in notes.read_text(encoding="utf-8")


def test_missing_results_argument_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["report"])
    assert exit_info.value.code == 2
