"""A rerun into the same results folder: byte-identical outputs, a manifest that says so, no stale figures."""

from __future__ import annotations

import hashlib
import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.settings import load_settings
from pipeline.workflow.rerun import PreviousRun, compare_and_clean, read_previous_run
from pipeline.workflow.run import run_batch

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _snapshot(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): _sha(p) for p in sorted(folder.rglob("*")) if p.is_file()
    }


def _manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


@pytest.fixture(scope="module")
def reruns(tmp_path_factory):
    """Two example trials run twice into one folder, then once more without the second trial."""
    root = tmp_path_factory.mktemp("trials")
    first, second = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))[:2]
    for trial in (first, second):
        shutil.copytree(trial, root / trial.name)
    out = tmp_path_factory.mktemp("results")
    settings = load_settings()

    def run():
        run_batch(root, out, settings=settings, backend="serial", progress=False)
        return _snapshot(out), _manifest(out)

    runs = [run(), run()]
    # Files that are not groundrun's: a note in the figures folder, and a user's edit of
    # a figure the next run no longer writes.
    (out / "figures" / "trials" / "notes.txt").write_text("checked by hand")
    second_id = json.loads((second / "trial.json").read_text())["trial_id"]
    shutil.rmtree(root / second.name)
    runs.append(run())
    return out, runs, second_id


def test_a_rerun_into_the_same_folder_gives_byte_identical_outputs(reruns):
    _, (first, second, _), _ = reruns
    (before, _), (after, _) = first, second
    assert before.keys() == after.keys()
    differing = [name for name in before if before[name] != after[name]]
    # the manifest (its times) and the page made from it, which shows the run's date
    assert differing == ["manifest.json", "report.html"]


def test_the_manifests_of_two_runs_differ_only_in_time_and_the_comparison(reruns):
    _, ((_, before), (_, after), _), _ = reruns
    assert before["previous_run"] is None
    differing = {key for key in before.keys() | after.keys() if before.get(key) != after.get(key)}
    assert differing <= {"started_utc", "finished_utc", "previous_run"}
    assert after["previous_run"] == {
        "started_utc": before["started_utc"],
        "outputs_identical": True,
        "changed": [],
        "added": [],
        "removed": [],
        "kept": [],
    }


def test_the_manifest_lists_every_output_with_its_hash(reruns):
    _, runs, _ = reruns
    for snapshot, manifest in runs[:2]:
        files = {name: digest for name, digest in snapshot.items() if name != "manifest.json"}
        # every output hashed but report.html, which is made from the manifest's record
        assert manifest["output_sha256"] == {k: v for k, v in files.items() if k != "report.html"}
        assert manifest["outputs"] == sorted(files)
        assert any(name.startswith("figures/trials/") for name in manifest["outputs"])


def test_a_rerun_without_a_trial_removes_its_figure_and_series_and_nothing_else(reruns):
    out, ((first, _), _, (third, manifest)), second_id = reruns
    gone = {name for name in first if name not in third}
    assert f"figures/trials/{second_id}.png" in gone
    assert f"series/{second_id}.parquet" in gone
    # the rest of what went: the undistortion models only the removed trial used
    models = {name for name in gone if name.startswith("provenance/undistortion/")}
    assert all(second_id in name for name in gone - models), gone
    remaining = (out / "provenance").glob("*.json")
    used = {m["model_file"] for p in remaining for m in _undistortion_files(p)}
    assert models and not {name.removeprefix("provenance/") for name in models} & used
    assert (out / "figures" / "trials" / "notes.txt").read_text() == "checked by hand"
    assert manifest["previous_run"]["removed"] == sorted(gone)
    assert manifest["previous_run"]["outputs_identical"] is False
    figures = sorted(
        p.relative_to(out).as_posix() for p in (out / "figures").rglob("*.png") if p.is_file()
    )
    assert figures == [name for name in manifest["outputs"] if name.startswith("figures/")]


def _undistortion_files(provenance: Path) -> list[dict]:
    cameras = json.loads(provenance.read_text())["kinematics"]["undistortion"]
    return [c for c in cameras.values() if isinstance(c, dict) and "model_file" in c]


def test_manifests_of_reruns_match_their_schema(reruns):
    from pipeline.schemas import schema_problems

    _, runs, _ = reruns
    assert [schema_problems(manifest, "manifest.schema.json") for _, manifest in runs] == [[]] * 3


def _folder(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


def test_only_unchanged_files_the_previous_manifest_lists_are_deleted(tmp_path):
    out = _folder(
        tmp_path,
        {"figures/trials/a.png": "a", "figures/trials/b.png": "b", "figures/trials/c.png": "mine"},
    )
    previous = PreviousRun(
        started_utc="then",
        outputs={
            "figures/trials/a.png": hashlib.sha256(b"a").hexdigest(),
            "figures/trials/c.png": hashlib.sha256(b"c").hexdigest(),  # changed since
            "figures/trials/gone.png": hashlib.sha256(b"x").hexdigest(),
        },
    )
    record = compare_and_clean(out, previous, {})
    assert not (out / "figures/trials/a.png").exists()
    assert (out / "figures/trials/b.png").read_text() == "b"  # never listed: not groundrun's
    assert (out / "figures/trials/c.png").read_text() == "mine"
    assert record["removed"] == ["figures/trials/a.png", "figures/trials/gone.png"]
    assert record["kept"] == ["figures/trials/c.png"]


def test_a_changed_output_is_reported_and_hashless_manifests_compare_as_unknown(tmp_path):
    out = _folder(tmp_path, {"steps.csv": "new"})
    current = {"steps.csv": hashlib.sha256(b"new").hexdigest()}
    changed = compare_and_clean(
        out, PreviousRun("then", {"steps.csv": hashlib.sha256(b"old").hexdigest()}), current
    )
    assert changed["changed"] == ["steps.csv"] and changed["outputs_identical"] is False
    unknown = compare_and_clean(out, PreviousRun("then", {"steps.csv": None}), current)
    assert unknown["outputs_identical"] is None and unknown["changed"] == []


def _finished_manifest(outputs: list[str]) -> dict:
    """A manifest as a finished run writes it, but for its inputs and settings (none)."""
    return {
        "groundrun_version": "0",
        "python": "3",
        "platform": "linux",
        "started_utc": "then",
        "finished_utc": "then",
        "trials_root": "trials",
        "options": {},
        "inputs": [],
        "settings_source": "defaults",
        "settings_digest": "0" * 64,
        "settings": {},
        "outputs": outputs,
        "n_trials": 0,
        "n_processed": 0,
        "n_failed": 0,
    }


def test_manifest_paths_leaving_the_results_folder_are_never_followed(tmp_path):
    outside = _folder(tmp_path / "outside", {"precious.txt": "keep"})
    out = tmp_path / "results"
    out.mkdir()
    (out / "figures").mkdir()
    (out / "figures" / "link.png").symlink_to(outside / "precious.txt")
    names = ["../outside/precious.txt", str(outside / "precious.txt"), "figures/link.png"]
    (out / "manifest.json").write_text(json.dumps(_finished_manifest(names)))
    previous = read_previous_run(out)
    assert set(previous.outputs) == {"figures/link.png"}
    record = compare_and_clean(out, previous, {})
    assert (outside / "precious.txt").read_text() == "keep"
    assert (out / "figures" / "link.png").is_symlink()
    assert record["kept"] == ["figures/link.png"]


def test_a_folder_without_a_groundrun_manifest_has_no_previous_run(tmp_path):
    assert read_previous_run(tmp_path) is None
    (tmp_path / "manifest.json").write_text('{"outputs": ["steps.csv"]}')  # someone else's
    assert read_previous_run(tmp_path) is None


def test_a_stamped_output_is_listed_but_never_compared_nor_deleted(tmp_path):
    out = _folder(tmp_path, {"report.html": "run at 10:00", "steps.csv": "same"})
    same = hashlib.sha256(b"same").hexdigest()
    previous = PreviousRun("then", {"report.html": None, "steps.csv": same})
    record = compare_and_clean(out, previous, {"steps.csv": same}, stamped=["report.html"])
    assert (out / "report.html").exists()
    assert record["outputs_identical"] is True and record["removed"] == []


# ------------------------------------------------------------ a run killed before its manifest

# `groundrun` in a subprocess that kills itself (SIGKILL, as the kernel's OOM killer or
# `kill -9` would) in the middle of writing trials.csv: steps.csv is complete, trials.csv's
# temporary file half written, nothing of the statistics, figures or manifest.
KILLED_WHILE_WRITING_TRIALS_CSV = """
import os, signal, sys
import pandas as pd
from pipeline.cli import main
to_csv = pd.DataFrame.to_csv
def to_csv_then_killed(self, path=None, *args, **kwargs):
    if os.path.basename(str(path)).startswith(".trials.csv."):
        open(path, "w").write("trial_id,ani")
        os.kill(os.getpid(), signal.SIGKILL)
    return to_csv(self, path, *args, **kwargs)
pd.DataFrame.to_csv = to_csv_then_killed
sys.exit(main(sys.argv[1:]))
"""


def _groundrun(*args: str, killed: bool = False) -> subprocess.CompletedProcess:
    code = KILLED_WHILE_WRITING_TRIALS_CSV if killed else "import sys; from pipeline.cli import main; sys.exit(main(sys.argv[1:]))"  # fmt: skip
    return subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=900
    )


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory):
    """A finished run of two trials, a run of one of them killed into the same folder, a third run."""
    root = tmp_path_factory.mktemp("trials")
    first, second = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))[:2]
    for trial in (first, second):
        shutil.copytree(trial, root / trial.name)
    out = tmp_path_factory.mktemp("results")
    options = ("--out", str(out), "--quiet", "--processes", "1")
    finished = _groundrun("run", str(root), *options)
    assert finished.returncode == 0, finished.stderr
    before = _snapshot(out)
    shutil.rmtree(root / second.name)
    killed = _groundrun("run", str(root), *options, killed=True)
    after_kill = _snapshot(out)
    journal = (out / "manifest.journal").read_text()
    running = _manifest(out)
    stats = _groundrun("stats", str(out), "--out", str(tmp_path_factory.mktemp("stats")))
    page = _groundrun("report", str(out))
    rerun = _groundrun("run", str(root), *options)
    second_id = json.loads((second / "trial.json").read_text())["trial_id"]
    return {
        "out": out,
        "before": before,
        "killed": killed,
        "after_kill": after_kill,
        "journal": journal,
        "running": running,
        "stats": stats,
        "report": page,
        "rerun": rerun,
        "second_id": second_id,
    }


def test_a_killed_run_leaves_a_manifest_saying_it_is_running_and_a_journal_of_its_files(
    killed_run,
):
    assert killed_run["killed"].returncode == -signal.SIGKILL
    manifest = killed_run["running"]
    assert manifest["status"] == "running" and manifest["command"] == "run"
    # the finished run's outputs are still known as groundrun's, with their hashes
    assert manifest["known_sha256"] == {
        name: [digest]
        for name, digest in killed_run["before"].items()
        if name not in ("manifest.json", "report.html")
    } | {"report.html": [None]}
    entries = [json.loads(line) for line in killed_run["journal"].splitlines()]
    complete = {e["path"]: e["sha256"] for e in entries if "sha256" in e}
    assert complete["steps.csv"] == killed_run["after_kill"]["steps.csv"]
    assert "trials.csv" not in complete
    assert any(e["path"] == "trials.csv" and "writing" in e for e in entries)
    # its lock file is left behind, unlocked by the kernel: the next commands were not refused
    assert ".groundrun.lock" in killed_run["after_kill"]


def test_stats_and_report_refuse_the_folder_of_a_killed_run(killed_run):
    for command in ("stats", "report"):
        result = killed_run[command]
        assert result.returncode == 1, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and "manifest.json" in lines[0]
        assert "did not finish" in lines[0] and "Traceback" not in result.stderr


def test_the_next_run_says_the_killed_run_did_not_finish_and_cleans_up_after_it(killed_run):
    rerun, out = killed_run["rerun"], killed_run["out"]
    assert rerun.returncode == 0, rerun.stderr
    said = [line for line in rerun.stdout.splitlines() if "did not finish" in line]
    assert len(said) == 1 and "removed" in said[0]
    manifest = _manifest(out)
    assert manifest["status"] == "finished"
    record = manifest["previous_run"]
    assert record["finished"] is False and record["outputs_identical"] is False
    # the trial no longer in the batch: its figure (the finished run's, which the killed run
    # never got to) and its series (which the killed run had removed) are gone
    second = killed_run["second_id"]
    assert f"figures/trials/{second}.png" in record["removed"]
    assert not (out / "figures" / "trials" / f"{second}.png").exists()
    assert f"series/{second}.parquet" in record["removed"]
    # no journal, no half-written temporary file, no lock file
    assert not (out / "manifest.journal").exists()
    assert not (out / ".groundrun.lock").exists()
    assert not [p for p in out.rglob("*.tmp")]
    assert _snapshot(out).keys() - {"manifest.json"} == set(manifest["outputs"])


def test_a_manifest_cut_short_is_refused_unless_forced(tmp_path):
    from pipeline.errors import DataError

    (tmp_path / "manifest.json").write_text('{"groundrun_version": "0.1.0", "outp')
    with pytest.raises(DataError, match=r"manifest.json: line 1, column \d+: not valid JSON"):
        read_previous_run(tmp_path)
    assert read_previous_run(tmp_path, overwrite=True) is None
    (tmp_path / "manifest.json").write_text('{"groundrun_version": "0.1.0", "outputs": 3}')
    with pytest.raises(DataError, match=r"manifest.json: key '"):
        read_previous_run(tmp_path)


def test_a_killed_process_is_refused_by_stats_and_the_next_process_says_it_did_not_finish(
    tmp_path,
):
    root = tmp_path / "trials"
    trial = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))[0]
    shutil.copytree(trial, root / trial.name)
    out = tmp_path / "out"
    killed = _groundrun("process", str(root), "--out", str(out), "--quiet", killed=True)
    assert killed.returncode == -signal.SIGKILL
    assert _manifest(out)["status"] == "running"
    stats = _groundrun("stats", str(out))
    assert stats.returncode == 1 and "`groundrun process` into this folder" in stats.stderr
    again = _groundrun("process", str(root), "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert "did not finish" in again.stdout
    assert _manifest(out)["previous_run"]["finished"] is False
    assert not (out / "manifest.journal").exists() and not list(out.rglob("*.tmp"))


def test_the_journal_records_each_write_into_its_folder_only_and_finish_removes_it(tmp_path):
    from pipeline.fileio import write_text_atomic
    from pipeline.workflow.rerun import RunJournal, finish_run

    out, elsewhere = tmp_path / "results", tmp_path / "elsewhere"
    journal = RunJournal.start(out, None, started_utc="now", command="process")
    assert _manifest(out)["status"] == "running"
    write_text_atomic(out / "steps.csv", "a\n")
    write_text_atomic(elsewhere / "steps.csv", "b\n")
    entries = [json.loads(line) for line in (out / "manifest.journal").read_text().splitlines()]
    assert [e["path"] for e in entries] == ["steps.csv", "steps.csv"]
    assert entries[1]["sha256"] == hashlib.sha256(b"a\n").hexdigest()
    assert journal.written_paths() == [out / "steps.csv"]
    finish_run(out, {"groundrun_version": "0"})
    assert _manifest(out) == {"groundrun_version": "0", "command": "process", "status": "finished"}
    assert not (out / "manifest.journal").exists()
    write_text_atomic(out / "later.csv", "c\n")  # after finish: not recorded anywhere
    assert not (out / "manifest.journal").exists()


def test_a_torn_last_journal_line_is_ignored_and_a_broken_one_named(tmp_path):
    from pipeline.errors import DataError
    from pipeline.workflow.rerun import RunJournal

    RunJournal.start(tmp_path, None, started_utc="then", command="run")
    digest = hashlib.sha256(b"x").hexdigest()
    good = json.dumps({"path": "steps.csv", "sha256": digest})
    (tmp_path / "manifest.journal").write_text(good + '\n{"path": "tri')
    previous = read_previous_run(tmp_path)
    assert previous.finished is False and previous.outputs == {"steps.csv": digest}
    (tmp_path / "manifest.journal").write_text('{"path": 3}\n' + good + "\n")
    with pytest.raises(DataError, match=r"manifest\.journal: line 1: not a journal"):
        read_previous_run(tmp_path)
