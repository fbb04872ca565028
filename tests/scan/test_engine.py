"""The engine on the local pool and in-process: same dataset whatever the workers, resumable, strict."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.scan import (
    EvaluatorError,
    EvaluatorSpec,
    chunks,
    load_scan,
    make_grid,
    resolve_evaluator,
    run_scan,
    scan_metadata,
)
from pipeline.scan.store import chunk_path
from pipeline.settings import load_settings
from tests.scan import toy_evaluators

TOY = "tests.scan.toy_evaluators"


def small_grid(policy="aperture"):
    return make_grid(
        k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(5, 4, 6), policy=policy
    )


def data_only(ds):
    ds = ds.copy()
    ds.attrs = {}
    return ds


def test_admissible_scan_matches_direct_evaluation(tmp_path):
    grid = small_grid()
    report = run_scan(
        grid,
        resolve_evaluator("admissible"),
        out=tmp_path / "a.nc",
        backend="serial",
        progress=False,
        chunk_points=7,
    )
    ds = load_scan(report.out)
    assert report.n_chunks == 18 and report.n_computed == 18
    k, _, e = np.meshgrid(*grid.coords().values(), indexing="ij")
    discriminant = 2 * e - 2 * k + 1
    np.testing.assert_array_equal(ds["admissible"].values, (discriminant > 0) & (k > 1))
    np.testing.assert_array_equal(ds["y_hat_max"].values, np.where(discriminant > 0, k - 1, np.nan))
    assert ds["status"].values.dtype.kind in "UO" and set(
        np.unique(ds["status"].values.astype(str))
    ) <= {
        "admissible",
        "no_kinetic_energy",
    }


def test_pool_and_serial_give_identical_datasets_for_any_worker_count(tmp_path):
    grid = small_grid()
    spec = resolve_evaluator(f"{TOY}:continuation")
    outs = []
    for name, backend, workers in [
        ("serial", "serial", None),
        ("pool1", "pool", 1),
        ("pool2", "pool", 2),
    ]:
        report = run_scan(
            grid,
            spec,
            out=tmp_path / f"{name}.nc",
            backend=backend,
            workers=workers,
            progress=False,
            chunk_points=16,
        )
        outs.append(load_scan(report.out))
    for other in outs[1:]:
        assert other.identical(outs[0])
    # the chunks are the evaluator's own calls on the chunk's points, in order (warm starts included)
    for chunk in chunks(grid, 16):
        direct = toy_evaluators.continuation(
            grid.points(chunk.start, chunk.stop), policy="aperture", options={}
        )
        flat = outs[0]["iterations"].values.ravel()[chunk.start : chunk.stop]
        np.testing.assert_array_equal(flat, direct["iterations"])
    assert outs[0]["iterations"].dtype == np.int64 and outs[0]["flag"].dtype == bool
    assert outs[0]["root"].attrs["long_name"].startswith("real root")


def test_chunk_size_changes_warm_started_results_but_not_the_grid(tmp_path):
    # Sanity of the test evaluator: its results do depend on where chunks start,
    # so the identity above is a real check of fixed chunking.
    grid = small_grid()
    spec = resolve_evaluator(f"{TOY}:continuation")
    a = load_scan(
        run_scan(
            grid, spec, out=tmp_path / "a.nc", backend="serial", progress=False, chunk_points=16
        ).out
    )
    b = load_scan(
        run_scan(
            grid, spec, out=tmp_path / "b.nc", backend="serial", progress=False, chunk_points=5
        ).out
    )
    assert not np.array_equal(a["iterations"].values, b["iterations"].values)


def test_resume_computes_only_missing_chunks_and_gives_the_same_dataset(tmp_path):
    grid = small_grid()
    spec = resolve_evaluator(f"{TOY}:continuation")
    first = run_scan(
        grid, spec, out=tmp_path / "a.nc", backend="serial", progress=False, chunk_points=9
    )
    reference = load_scan(first.out)
    for index in (0, 3, 7):
        chunk_path(first.scan_dir, index).unlink()
    (tmp_path / "a.nc").unlink()
    again = run_scan(
        grid, spec, out=tmp_path / "a.nc", backend="pool", workers=2, progress=False, chunk_points=9
    )
    assert (again.n_computed, again.n_reused) == (3, first.n_chunks - 3)
    assert load_scan(again.out).identical(reference)
    nothing = run_scan(
        grid, spec, out=tmp_path / "a.nc", backend="pool", progress=False, chunk_points=9
    )
    assert nothing.n_computed == 0 and nothing.n_workers == 0
    assert load_scan(nothing.out).identical(reference)


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (
            {
                "grid": make_grid(
                    k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(5, 4, 7)
                )
            },
            "grid.axes[2].count",
        ),
        (
            {
                "grid": make_grid(
                    k_hat=(2, 10),
                    angle_deg=(45, 80),
                    energy_hat=(1.5, 15),
                    counts=(5, 4, 6),
                    policy="attack",
                )
            },
            "grid.axes[1].name",
        ),
        ({"spec": EvaluatorSpec(f"{TOY}:continuation", "toy-2")}, "evaluator_version"),
        (
            {"spec": EvaluatorSpec(f"{TOY}:continuation", "toy-1", {"tolerance": 1e-9})},
            "options.tolerance",
        ),
        ({"spec": EvaluatorSpec("pipeline.scan.admissible:evaluate_chunk", "1")}, "evaluator"),
        ({"chunk_points": 10}, "chunk_points"),
        (
            {"settings": load_settings().with_overrides({"solver": {"newton_tolerance": 1e-10}})},
            "settings_digest",
        ),
    ],
)
def test_a_different_manifest_is_refused_naming_the_difference(tmp_path, change, key):
    base = {
        "grid": small_grid(),
        "spec": resolve_evaluator(f"{TOY}:continuation"),
        "chunk_points": 9,
        "settings": load_settings(),
    }
    run_scan(
        base["grid"],
        base["spec"],
        out=tmp_path / "a.nc",
        backend="serial",
        progress=False,
        chunk_points=9,
    )
    merged = {**base, **change}
    with pytest.raises(DataError) as info:
        run_scan(
            merged["grid"],
            merged["spec"],
            out=tmp_path / "a.nc",
            backend="serial",
            progress=False,
            chunk_points=merged["chunk_points"],
            settings=merged["settings"],
        )
    message = str(info.value)
    assert "\n" not in message and f"key '{key}'" in message and "manifest.json" in message


def test_a_foreign_chunk_file_is_refused(tmp_path):
    grid = small_grid()
    spec = resolve_evaluator("admissible")
    first = run_scan(
        grid, spec, out=tmp_path / "a.nc", backend="serial", progress=False, chunk_points=40
    )
    other = run_scan(
        grid,
        spec,
        out=tmp_path / "b.nc",
        backend="serial",
        progress=False,
        chunk_points=40,
        settings=load_settings().with_overrides({"perturb": {"max_steps": 10}}),
    )
    chunk_path(first.scan_dir, 1).write_bytes(chunk_path(other.scan_dir, 1).read_bytes())
    with pytest.raises(DataError, match="__fingerprint__"):
        run_scan(
            grid, spec, out=tmp_path / "a.nc", backend="serial", progress=False, chunk_points=40
        )


def _serial_reference(grid, tmp_path):
    # The toy evaluator's scan in this process, in chunks of 8: what a disturbed scan must give.
    spec = resolve_evaluator(f"{TOY}:continuation")
    out = tmp_path / "ref.nc"
    return load_scan(
        run_scan(grid, spec, out=out, backend="serial", progress=False, chunk_points=8).out
    )


def test_a_killed_pool_worker_is_replaced_and_changes_nothing(tmp_path):
    grid = small_grid()
    reference = _serial_reference(grid, tmp_path)
    spec = resolve_evaluator(
        f"{TOY}:die_once",
        options={"kill_at_k_hat": 6.0, "marker": str(tmp_path / "killed"), "sleep_s": 0.05},
    )
    report = run_scan(
        grid, spec, out=tmp_path / "a.nc", backend="pool", workers=2, progress=False, chunk_points=8
    )
    assert (tmp_path / "killed").exists() and report.n_retries >= 1
    assert data_only(load_scan(report.out)).identical(data_only(reference))


def test_a_pool_worker_killed_while_sending_its_result_is_replaced_and_changes_nothing(tmp_path):
    # CPython's pool then waits for the rest of the message for ever, blind to the death
    grid = small_grid()
    reference = _serial_reference(grid, tmp_path)
    spec = resolve_evaluator(
        f"{TOY}:die_while_sending",
        options={"kill_at_k_hat": 6.0, "marker": str(tmp_path / "killed")},
    )
    result = {}

    def scan():
        result["report"] = run_scan(
            grid, spec, out=tmp_path / "a.nc", backend="pool", workers=2, progress=False,
            chunk_points=8,
        )  # fmt: skip

    thread = threading.Thread(target=scan, daemon=True)
    thread.start()
    thread.join(120)
    assert not thread.is_alive(), "the scan still waits after 120 s"
    assert (tmp_path / "killed").exists() and result["report"].n_retries >= 1
    assert data_only(load_scan(result["report"].out)).identical(data_only(reference))


def test_pools_killed_after_progress_never_fail_a_long_chunk(tmp_path):
    # Three pool breaks with max_retries 1: the slow first chunk is in flight in each.
    # Every break comes after its pool finished a chunk, so none counts against it.
    grid = small_grid()
    reference = _serial_reference(grid, tmp_path)
    options = {
        "slow_first_point": grid.points(0, 1)[0].tolist(),
        "slow_s": 1.0,
        "kills": 3,
        "marker": str(tmp_path / "killed"),
    }
    report = run_scan(
        grid,
        resolve_evaluator(f"{TOY}:die_on_second_chunk", options=options),
        out=tmp_path / "a.nc",
        backend="pool",
        workers=2,
        progress=False,
        chunk_points=8,
        max_retries=1,
    )
    assert len(list(tmp_path.glob("killed.*"))) == 3 and report.n_retries >= 3
    assert data_only(load_scan(report.out)).identical(data_only(reference))


def test_a_chunk_that_kills_every_worker_ends_the_scan_keeping_the_others(tmp_path):
    from pipeline.scan.engine import ScanFailed

    grid = small_grid()
    poison = grid.points(48, 49)[0].tolist()  # the first point of chunk 6 (of 15)
    spec = resolve_evaluator(f"{TOY}:die_always_at", options={"poison_first_point": poison})
    # (the chunk named may be one that shared the poisoned pools: the engine cannot tell)
    with pytest.raises(ScanFailed, match=r"chunk \d+ \(points \d+\.\.\d+\) failed 2 times"):
        run_scan(
            grid,
            spec,
            out=tmp_path / "a.nc",
            backend="pool",
            workers=2,
            progress=False,
            chunk_points=8,
            max_retries=1,
        )
    kept = list((tmp_path / "a.nc.chunks").glob("chunk_*.npz"))
    assert kept and not chunk_path(tmp_path / "a.nc.chunks", 6).exists()


def test_contract_violations_fail_at_once_without_retries(tmp_path):
    spec = resolve_evaluator(f"{TOY}:wrong_length")
    with pytest.raises(EvaluatorError, match="shape"):
        run_scan(
            small_grid(), spec, out=tmp_path / "a.nc", backend="pool", workers=1, progress=False
        )
    with pytest.raises(EvaluatorError, match="VERSION"):
        resolve_evaluator("pipeline.scan.grid:make_grid")
    with pytest.raises(EvaluatorError, match="module:function"):
        resolve_evaluator("pipeline.scan.admissible")


def test_dataset_carries_its_provenance(tmp_path):
    settings = load_settings()
    grid = small_grid("attack")
    spec = resolve_evaluator(f"{TOY}:continuation", options={"tolerance": 1e-8})
    ds = load_scan(
        run_scan(
            grid, spec, out=tmp_path / "a.nc", settings=settings, backend="serial", progress=False
        ).out
    )
    meta = scan_metadata(ds)
    assert meta["grid"] == grid and meta["policy"] == "attack"
    assert (
        meta["evaluator"] == f"{TOY}:continuation"
        and meta["evaluator_version"] == toy_evaluators.VERSION
    )
    assert meta["options"] == {"tolerance": 1e-8}
    assert (
        meta["settings"] == json.loads(json.dumps(settings.as_dict()))
        and meta["settings_digest"] == settings.digest()
    )
    assert meta["package_version"] == "0.1.0"
    assert ds["alpha0_deg"].attrs["units"] == "deg"
    assert (ds["policy_code"].values == 1).all()


def test_load_scan_refuses_files_that_are_not_scans(tmp_path):
    import xarray as xr

    xr.Dataset({"x": ("a", [1.0])}).to_netcdf(tmp_path / "x.nc", engine="h5netcdf")
    with pytest.raises(DataError, match="not a groundrun scan"):
        load_scan(tmp_path / "x.nc")
    with pytest.raises(DataError, match="not found"):
        load_scan(tmp_path / "missing.nc")


def test_strings_of_any_length_and_empty_ones_survive_the_file(tmp_path):
    grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(3, 2, 5))
    spec = resolve_evaluator(f"{TOY}:labels")
    ds = load_scan(
        run_scan(
            grid, spec, out=tmp_path / "a.nc", backend="serial", progress=False, chunk_points=4
        ).out
    )
    direct = toy_evaluators.labels(grid.points(), policy="aperture", options={})
    assert ds["label"].values.ravel().astype(str).tolist() == direct["label"].tolist()
    assert "" in direct["label"].tolist() and "ψ > 1.05, φ0" in direct["label"].tolist()


def test_chunks_with_other_variables_are_refused_at_assembly(tmp_path):
    import numpy as np

    from pipeline.scan.store import write_chunk

    grid = small_grid()
    spec = resolve_evaluator("admissible")
    first = run_scan(
        grid, spec, out=tmp_path / "a.nc", backend="serial", progress=False, chunk_points=40
    )
    fingerprint = json.loads((first.scan_dir / "manifest.json").read_text())["fingerprint"]
    chunk = chunks(grid, 40)[2]
    results = dict(np.load(chunk_path(first.scan_dir, 2)))
    results = {k: v for k, v in results.items() if not k.startswith("__")}
    results["extra"] = np.zeros(chunk.n_points)
    write_chunk(first.scan_dir, chunk, results, fingerprint=fingerprint)
    with pytest.raises(DataError, match="other variables than chunk 0"):
        run_scan(
            grid, spec, out=tmp_path / "a.nc", backend="serial", progress=False, chunk_points=40
        )


def test_a_data_error_in_a_worker_reaches_the_caller_intact_and_is_not_retried(tmp_path):
    spec = resolve_evaluator(f"{TOY}:bad_option", options={"mode": "turbo"})
    with pytest.raises(DataError) as info:
        run_scan(
            small_grid(), spec, out=tmp_path / "a.nc", backend="pool", workers=1, progress=False
        )
    assert (
        str(info.value)
        == "evaluator options: key 'mode': must be one of 'fast', 'slow'; got 'turbo'"
    )


def test_progress_bar_counts_points_and_chunks(tmp_path, capsys):
    grid = small_grid()  # 120 points
    run_scan(
        grid,
        resolve_evaluator("admissible"),
        out=tmp_path / "a.nc",
        backend="serial",
        chunk_points=50,
    )
    err = capsys.readouterr().err
    assert "120/120" in err and "chunks 3/3" in err


def test_resuming_from_any_subset_of_chunks_gives_the_same_dataset(tmp_path):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    grid = small_grid()
    spec = resolve_evaluator(f"{TOY}:continuation")
    reference = load_scan(
        run_scan(
            grid, spec, out=tmp_path / "ref.nc", backend="serial", progress=False, chunk_points=11
        ).out
    )
    n_chunks = len(chunks(grid, 11))

    @given(st.sets(st.integers(0, n_chunks - 1)))
    @settings(
        max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
    )
    def check(deleted):
        for index in deleted:
            chunk_path(tmp_path / "ref.nc.chunks", index).unlink()
        report = run_scan(
            grid, spec, out=tmp_path / "ref.nc", backend="serial", progress=False, chunk_points=11
        )
        assert report.n_computed == len(deleted)
        assert load_scan(report.out).identical(reference)

    check()
