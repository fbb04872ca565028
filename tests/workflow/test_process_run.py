"""``groundrun process``'s record: a manifest as ``run`` writes one, idempotent reruns, stale outputs."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from pipeline.errors import UsageError
from pipeline.schemas import schema_problems
from pipeline.settings import load_settings
from pipeline.workflow.outputs import FAILED_COLUMNS, unrecorded_outputs
from pipeline.workflow.process_run import process_folders

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"


def _snapshot(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    """Two example trials processed twice into one folder, then once more without the second."""
    root = tmp_path_factory.mktemp("trials")
    first, second = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))[:2]
    for trial in (first, second):
        shutil.copytree(trial, root / trial.name)
    out = tmp_path_factory.mktemp("processed")
    settings = load_settings()

    def process():
        run = process_folders([root], settings=settings, out_dir=out, progress=False)
        return _snapshot(out), run.manifest

    runs = [process(), process()]
    (out / "series" / "mine.parquet").write_bytes(b"an analyst's file")
    second_id = json.loads((second / "trial.json").read_text())["trial_id"]
    shutil.rmtree(root / second.name)
    runs.append(process())
    return out, runs, second_id, root


def test_process_writes_a_manifest_with_every_input_and_output_hashed(processed):
    _, ((snapshot, manifest), *_), _, root = processed
    assert manifest["status"] == "finished" and manifest["command"] == "process"
    assert manifest["output_sha256"] == {k: v for k, v in snapshot.items() if k != "manifest.json"}
    assert {"steps.csv", "trials.csv", "failed.csv"} <= set(manifest["outputs"])
    assert manifest["previous_run"] is None and manifest["n_processed"] == 2
    inputs = {entry["path"]: entry["sha256"] for entry in manifest["inputs"]}
    trial_json = next(root.glob("*/trial.json"))
    assert inputs[trial_json.relative_to(root).as_posix()] == (
        hashlib.sha256(trial_json.read_bytes()).hexdigest()
    )
    assert [schema_problems(m, "manifest.schema.json") for _, m in processed[1]] == [[]] * 3


def test_processing_again_into_the_same_folder_is_idempotent_and_says_so(processed):
    _, ((before, first), (after, second), _), _, _ = processed
    assert [name for name in before if before[name] != after[name]] == ["manifest.json"]
    assert second["previous_run"] == {
        "started_utc": first["started_utc"],
        "outputs_identical": True,
        "changed": [],
        "added": [],
        "removed": [],
        "kept": [],
    }


def test_processing_without_a_trial_removes_its_outputs_and_nothing_that_is_not_groundruns(
    processed,
):
    out, (_, (before, _), (after, manifest)), second_id, _ = processed
    record = manifest["previous_run"]
    assert f"series/{second_id}.parquet" in record["removed"]
    assert f"provenance/{second_id}.json" in record["removed"]
    assert not (out / "series" / f"{second_id}.parquet").exists()
    assert set(record["removed"]) == set(before) - set(after) - {"series/mine.parquet"}
    assert (out / "series" / "mine.parquet").read_bytes() == b"an analyst's file"
    assert record["outputs_identical"] is False


def test_a_folder_of_an_earlier_groundrun_without_a_manifest_is_refused_then_cleaned_with_force(
    tmp_path,
):
    # A process folder of a groundrun older than the manifests (or of process_trials from
    # Python): nothing says which of its series are groundrun's.
    root = tmp_path / "trials"
    first, second = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))[:2]
    for trial in (first, second):
        shutil.copytree(trial, root / trial.name)
    out = tmp_path / "processed"
    settings = load_settings()
    process_folders([root], settings=settings, out_dir=out, progress=False)
    (out / "manifest.json").unlink()
    second_id = json.loads((second / "trial.json").read_text())["trial_id"]
    stale = out / "series" / f"{second_id}.parquet"
    assert stale.is_file()
    shutil.rmtree(root / second.name)
    before = _snapshot(out)

    with pytest.raises(
        UsageError, match=r"earlier groundrun that left no manifest\.json"
    ) as refused:
        process_folders([root], settings=settings, out_dir=out, progress=False)
    assert str(out) in str(refused.value) and "--force" in str(refused.value)
    assert _snapshot(out) == before  # refused before any work

    run = process_folders([root], settings=settings, out_dir=out, progress=False, overwrite=True)
    assert not stale.exists() and not (out / "provenance" / f"{second_id}.json").exists()
    assert f"series/{second_id}.parquet" in run.manifest["previous_run"]["removed"]
    assert sorted(p.name for p in (out / "series").iterdir()) == [
        f"{json.loads((first / 'trial.json').read_text())['trial_id']}.parquet"
    ]
    assert schema_problems(run.manifest, "manifest.schema.json") == []


def test_only_files_beyond_the_tables_of_a_groundrun_folder_without_a_manifest_are_unrecorded(
    tmp_path,
):
    out = tmp_path / "processed"
    out.mkdir()
    (out / "failed.csv").write_text(",".join(FAILED_COLUMNS) + "\n")
    assert unrecorded_outputs(out) is None
    (out / "series").mkdir()
    (out / "series" / "A.parquet").write_bytes(b"PAR1")
    with pytest.raises(UsageError, match=r"series/A\.parquet"):
        unrecorded_outputs(out)
    previous = unrecorded_outputs(out, overwrite=True)
    assert previous.outputs == {"failed.csv": None, "series/A.parquet": None}
    (out / "failed.csv").write_text("trial,comment\n")  # not groundrun's: its own rules apply
    assert unrecorded_outputs(out) is None
