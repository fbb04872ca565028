"""A rerun into the same results folder: byte-identical outputs, a manifest that says so, no stale figures."""

from __future__ import annotations

import hashlib
import json
import shutil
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


def test_manifest_paths_leaving_the_results_folder_are_never_followed(tmp_path):
    outside = _folder(tmp_path / "outside", {"precious.txt": "keep"})
    out = tmp_path / "results"
    out.mkdir()
    (out / "figures").mkdir()
    (out / "figures" / "link.png").symlink_to(outside / "precious.txt")
    names = ["../outside/precious.txt", str(outside / "precious.txt"), "figures/link.png"]
    (out / "manifest.json").write_text(
        json.dumps({"groundrun_version": "0", "started_utc": "then", "outputs": names})
    )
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
    (tmp_path / "manifest.json").write_text("{cut sho")
    assert read_previous_run(tmp_path) is None


def test_a_stamped_output_is_listed_but_never_compared_nor_deleted(tmp_path):
    out = _folder(tmp_path, {"report.html": "run at 10:00", "steps.csv": "same"})
    same = hashlib.sha256(b"same").hexdigest()
    previous = PreviousRun("then", {"report.html": None, "steps.csv": same})
    record = compare_and_clean(out, previous, {"steps.csv": same}, stamped=["report.html"])
    assert (out / "report.html").exists()
    assert record["outputs_identical"] is True and record["removed"] == []
