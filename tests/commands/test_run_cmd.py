"""``groundrun run``: every stage after the trials is announced on stderr; --quiet hides only that."""

from __future__ import annotations

import io
import os

import pipeline.commands._execution as execution
from pipeline.cli import main


def _bad_trials(tmp_path):
    root = tmp_path / "trials"
    (root / "T1").mkdir(parents=True)
    (root / "T1" / "trial.json").write_text('{"schema_version": 1, "trial_id": "T1"}')
    return root


def test_run_announces_each_stage_on_stderr(tmp_path, capsys):
    status = main(["run", str(_bad_trials(tmp_path)), "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert status == 1
    for stage in ("writing steps.csv", "figures", "manifest"):
        assert f"{stage}" in captured.err and stage not in captured.out


def test_run_quiet_hides_stages_but_not_errors(tmp_path, capsys):
    main(["run", str(_bad_trials(tmp_path)), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert "manifest" not in err and "failed:" in err


def test_a_stage_of_a_second_or_more_reports_its_duration(monkeypatch):
    clock = iter([0.0, 2.5, 2.5, 2.7])
    monkeypatch.setattr(execution.time, "monotonic", lambda: next(clock))
    stream = io.StringIO()
    reporter = execution.StageReporter(stream=stream)
    reporter.begin("overlay")
    reporter.begin("figures")  # overlay took 2.5 s
    reporter.end()  # figures took 0.2 s: no duration line
    assert stream.getvalue().splitlines() == [
        "overlay ...",
        "overlay: done in 2.5 s",
        "figures ...",
    ]


def test_a_rerun_says_in_one_line_how_its_outputs_compare_with_the_previous_run():
    from pipeline.commands.run import _rerun_summary

    same = {"outputs_identical": True, "changed": [], "added": [], "removed": [], "kept": []}
    assert _rerun_summary(same) == "outputs byte-identical to the previous run's"
    fewer = {
        **same,
        "outputs_identical": False,
        "removed": ["figures/trials/b.png", "series/b.parquet"],
    }
    assert _rerun_summary(fewer) == (
        "outputs against the previous run's: 2 removed (manifest.json: previous_run)"
    )


def test_run_into_a_folder_another_run_is_writing_is_refused_before_any_work(tmp_path, capsys):
    from pipeline.fileio import LOCK_NAME, hold_output_lock

    out = tmp_path / "out"
    out.mkdir()
    with hold_output_lock(out / LOCK_NAME, command="groundrun run"):
        status = main(["run", str(_bad_trials(tmp_path)), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert len(err) == 1 and str(out) in err[0] and f"PID {os.getpid()}" in err[0]
    assert list(out.iterdir()) == []  # no manifest, no table: nothing was done
