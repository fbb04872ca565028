"""The main job on the bundled example trials: every output written, a bad trial never stops the batch."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from pipeline import cli
from pipeline.settings import load_settings
from pipeline.workflow.run import run_batch

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"


def _example_trials() -> list[Path]:
    trials = sorted(p.parent for p in EXAMPLES.glob("*/trial.json"))
    assert trials, f"no bundled example trials in {EXAMPLES}"
    return trials


def _snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """Two example trials and one broken copy, run once for the module."""
    root = tmp_path_factory.mktemp("trials")
    chosen = _example_trials()[:2]
    for trial in chosen:
        shutil.copytree(trial, root / trial.name)
    broken = root / "broken_trial"
    shutil.copytree(chosen[0], broken)
    spec = json.loads((broken / "trial.json").read_text())
    spec["body_mass_kg"] = 210.0  # grams typed as kilograms
    (broken / "trial.json").write_text(json.dumps(spec))
    before = _snapshot(root)
    out = tmp_path_factory.mktemp("results")
    result = run_batch(root, out, settings=load_settings(), backend="serial", progress=False)
    return root, out, result, before


def test_run_writes_tables_statistics_overlay_figures_and_manifest(batch):
    _, out, _, _ = batch
    for name in (
        "steps.csv",
        "trials.csv",
        "failed.csv",
        "overlay.csv",
        "manifest.json",
        "stats/table1_correlations.md",
        "stats/table2_regressions.md",
        "stats/regressions.csv",
        "figures/overlay.png",
        "figures/grf_normalized.png",
    ):
        assert (out / name).is_file(), name
    trials = pd.read_csv(out / "trials.csv")
    assert len(trials) == 2
    assert len(list((out / "figures" / "trials").glob("*.png"))) == 2
    steps = pd.read_csv(out / "steps.csv")
    assert set(steps.trial_id) == set(trials.trial_id)
    assert (steps.k_hat > 1).all() and (steps.psi > 0).all()


def test_bad_trial_is_listed_in_failed_and_the_batch_goes_on(batch):
    _, out, _, _ = batch
    failed = pd.read_csv(out / "failed.csv")
    assert len(failed) == 1
    assert failed.trial_dir.iloc[0].endswith("broken_trial")
    assert "body_mass_kg" in failed.error.iloc[0] and "\n" not in failed.error.iloc[0]


def test_manifest_hashes_every_input_file(batch):
    _, out, _, before = batch
    manifest = json.loads((out / "manifest.json").read_text())
    hashed = {item["path"]: item["sha256"] for item in manifest["inputs"]}
    assert hashed == before
    assert manifest["settings_digest"] == load_settings().digest()
    assert manifest["n_failed"] == 1 and manifest["n_processed"] == 2


def test_raw_trial_folders_are_left_untouched(batch):
    root, _, _, before = batch
    assert _snapshot(root) == before


def test_overlay_rows_are_the_accepted_trials(batch):
    _, out, _, _ = batch
    overlay = pd.read_csv(out / "overlay.csv")
    trials = pd.read_csv(out / "trials.csv")
    assert set(overlay.trial_id) == set(trials.trial_id[trials.accepted])
    assert overlay.inside.dtype == bool


def test_results_folder_inside_a_trial_folder_is_refused(tmp_path, capsys):
    trial = tmp_path / "T"
    shutil.copytree(_example_trials()[0], trial)
    status = cli.main(["run", str(trial), "--out", str(trial / "results"), "--quiet"])
    assert status == 2  # a usage error, as for groundrun process
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "inside the trial folder" in err
    assert not (trial / "results").exists()


@pytest.mark.slow
def test_trials_on_a_process_pool_give_the_same_tables_as_in_process(batch):
    from pipeline.workflow.batch import process_trials

    root, _, serial, _ = batch
    trial_dirs = sorted(p.parent for p in root.glob("*/trial.json"))
    pooled = process_trials(
        trial_dirs, settings=load_settings(), backend="pool", workers=2, progress=False
    )
    reference = process_trials(
        trial_dirs, settings=load_settings(), backend="serial", progress=False
    )
    pd.testing.assert_frame_equal(pooled.steps, reference.steps)
    pd.testing.assert_frame_equal(pooled.trials, reference.trials)
    assert list(pooled.failed.trial_dir) == list(reference.failed.trial_dir)
    assert len(serial.process.trials) == len(pooled.trials)


def _records(frame: pd.DataFrame) -> list[dict]:
    rows = json.loads(frame.to_json(orient="records"))
    return [
        {k: ("" if v is None and k in ("stability_model", "mark") else v) for k, v in row.items()}
        for row in rows
    ]


@pytest.mark.parametrize(
    ("relative", "schema"),
    [
        ("overlay.csv", "overlay.schema.json"),
        ("stats/correlations.csv", "correlations.schema.json"),
        ("stats/regressions.csv", "regressions.schema.json"),
        ("steps.csv", "steps.schema.json"),
        ("failed.csv", "failed.schema.json"),
    ],
)
def test_every_written_table_matches_its_schema(batch, relative, schema):
    from pipeline.schemas import schema_problems

    _, out, _, _ = batch
    frame = pd.read_csv(out / relative, keep_default_na=False, na_values=[""])
    problems = [p for row in _records(frame) for p in schema_problems(row, schema)]
    assert problems == []


def test_manifest_matches_its_schema(batch):
    from pipeline.schemas import schema_problems

    _, out, _, _ = batch
    assert (
        schema_problems(json.loads((out / "manifest.json").read_text()), "manifest.schema.json")
        == []
    )


@pytest.mark.slow
def test_the_overlay_computed_in_this_process_equals_the_solver_process_one(batch, tmp_path):
    root, out, result, _ = batch
    assert result.overlay is not None and len(result.overlay)
    alone = tmp_path / "alone"
    run_batch(
        root, alone, settings=load_settings(), backend="serial", progress=False,
        background_solver=False,
    )  # fmt: skip
    stamped = {"manifest.json", "report.html"}  # they hold the run's time
    in_background = {k: v for k, v in _snapshot(out).items() if k not in stamped}
    assert in_background == {k: v for k, v in _snapshot(alone).items() if k not in stamped}
    assert "overlay.csv" in in_background and "figures/overlay.png" in in_background


def test_small_default_batches_run_in_this_process_and_requested_pools_always_run():
    from pipeline.workflow.run import SERIAL_TRIALS_AT_MOST, batch_backend

    assert batch_backend("pool", None, SERIAL_TRIALS_AT_MOST, heavy=False) == "serial"
    assert batch_backend("pool", None, SERIAL_TRIALS_AT_MOST + 1, heavy=False) == "pool"
    assert batch_backend("pool", 2, 1, heavy=False) == "pool"
    assert batch_backend("pool", None, 2, heavy=True) == "pool"
    assert batch_backend("dask", None, 2, heavy=False) == "dask"
