"""The engine on a real dask.distributed LocalCluster (two worker processes, one per module)."""

from __future__ import annotations

import threading
import time

import pytest

from pipeline.scan import load_scan, make_grid, resolve_evaluator, run_scan

pytestmark = pytest.mark.cluster

TOY = "tests.scan.toy_evaluators"


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = distributed.Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def grid():
    return make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(6, 5, 4))


def data_only(ds):
    ds = ds.copy()
    ds.attrs = {}
    return ds


def test_local_cluster_and_local_pool_give_bit_identical_datasets(tmp_path, client):
    spec = resolve_evaluator(f"{TOY}:continuation")
    on_pool = load_scan(
        run_scan(
            grid(),
            spec,
            out=tmp_path / "pool.nc",
            backend="pool",
            workers=2,
            progress=False,
            chunk_points=7,
        ).out
    )
    report = run_scan(
        grid(), spec, out=tmp_path / "dask.nc", client=client, progress=False, chunk_points=7
    )
    assert report.n_workers == 2
    assert load_scan(report.out).identical(on_pool)


def test_a_worker_killed_mid_scan_changes_nothing(tmp_path, client):
    reference = load_scan(
        run_scan(
            grid(),
            resolve_evaluator(f"{TOY}:continuation"),
            out=tmp_path / "ref.nc",
            backend="serial",
            progress=False,
            chunk_points=7,
        ).out
    )
    marker = tmp_path / "killed"
    spec = resolve_evaluator(
        f"{TOY}:die_once", options={"kill_at_k_hat": 5.0, "marker": str(marker), "sleep_s": 0.1}
    )
    report = run_scan(
        grid(), spec, out=tmp_path / "a.nc", client=client, progress=False, chunk_points=7
    )
    assert marker.exists()  # a worker process really died (SIGKILL) during the scan
    assert data_only(load_scan(report.out)).identical(data_only(reference))
    client.wait_for_workers(2, timeout=60)  # the nanny restarts it for the next test


@pytest.mark.slow  # ~5 s warm; far more where the solver's numba cache must be (re)built
def test_real_solver_scan_is_bit_identical_on_cluster_and_pool(tmp_path, client):
    bslip = pytest.importorskip("pipeline.bslip.fixed_point")
    bslip.fixed_point(
        5.3, energy_hat=10.0, phi0_deg=65.0
    )  # fill numba's cache before the workers need it
    small = make_grid(k_hat=(3, 7), angle_deg=(55, 70), energy_hat=(5, 12), counts=(2, 2, 3))
    spec = resolve_evaluator("fixed-point")
    on_pool = load_scan(
        run_scan(
            small,
            spec,
            out=tmp_path / "pool.nc",
            backend="pool",
            workers=2,
            progress=False,
            chunk_points=3,
        ).out
    )
    on_dask = load_scan(
        run_scan(
            small, spec, out=tmp_path / "dask.nc", client=client, progress=False, chunk_points=3
        ).out
    )
    assert on_dask.identical(on_pool) and (on_pool["status"].values == "ok").any()


def test_on_an_own_local_cluster_a_killed_chunk_changes_nothing_and_a_poison_chunk_ends_the_scan(
    tmp_path,
):
    from pipeline.scan.engine import ScanFailed

    reference = load_scan(
        run_scan(
            grid(),
            resolve_evaluator(f"{TOY}:continuation"),
            out=tmp_path / "ref.nc",
            backend="serial",
            progress=False,
            chunk_points=7,
        ).out
    )
    killed_once = resolve_evaluator(
        f"{TOY}:die_once", options={"kill_at_k_hat": 5.0, "marker": str(tmp_path / "killed")}
    )
    report = run_scan(
        grid(), killed_once, out=tmp_path / "a.nc", backend="dask", workers=2, progress=False,
        chunk_points=7,
    )  # fmt: skip
    assert (tmp_path / "killed").exists() and report.n_retries >= 1
    assert data_only(load_scan(report.out)).identical(data_only(reference))

    poison = resolve_evaluator(
        f"{TOY}:die_always_at", options={"poison_first_point": grid().points(63, 64)[0].tolist()}
    )
    with pytest.raises(ScanFailed, match=r"chunk 9 \(points 63\.\.69\) failed 2 times"):
        run_scan(
            grid(), poison, out=tmp_path / "b.nc", backend="dask", workers=2, progress=False,
            chunk_points=7, max_retries=1,
        )  # fmt: skip


def test_a_chunk_that_the_scheduler_forgot_is_computed_again(tmp_path, client):
    reference = load_scan(
        run_scan(
            grid(), resolve_evaluator(f"{TOY}:continuation"), out=tmp_path / "ref.nc",
            backend="serial", progress=False, chunk_points=7,
        ).out
    )  # fmt: skip
    forgotten = resolve_evaluator(
        f"{TOY}:forgotten_once",
        options={
            "first_point": grid().points(63, 64)[0].tolist(),
            "marker": str(tmp_path / "forgotten"),
            "client_id": client.id,
        },
    )
    report = run_scan(
        grid(), forgotten, out=tmp_path / "a.nc", client=client, progress=False,
        chunk_points=7, max_retries=1, stall_seconds=2,
    )  # fmt: skip
    assert (tmp_path / "forgotten").exists() and report.n_retries == 1
    assert data_only(load_scan(report.out)).identical(data_only(reference))


def test_a_scan_on_a_cluster_left_without_workers_stops_keeping_its_chunks(tmp_path):
    from pipeline.scan.engine import ScanFailed

    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    )
    chunk_dir = tmp_path / "a.nc.chunks"

    def scale_down_once_a_chunk_is_written():
        while not list(chunk_dir.glob("chunk_*.npz")):
            time.sleep(0.05)
        cluster.scale(0)

    spec = resolve_evaluator(f"{TOY}:slow", options={"sleep_s": 0.2})
    thread = threading.Thread(target=scale_down_once_a_chunk_is_written, daemon=True)
    thread.start()
    try:
        with pytest.raises(ScanFailed, match=r"no dask worker for 3 s on dask scheduler tcp://"):
            run_scan(
                grid(), spec, out=tmp_path / "a.nc", scheduler=cluster.scheduler_address,
                progress=False, chunk_points=7, no_worker_seconds=3,
            )  # fmt: skip
    finally:
        cluster.close()
    assert list(chunk_dir.glob("chunk_*.npz"))
