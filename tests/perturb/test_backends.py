"""The perturbation scan gives identical datasets on the local pool and a dask LocalCluster."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.perturb.map_scan import perturbation_scan
from pipeline.scan import load_scan, make_grid, resolve_evaluator, run_scan
from pipeline.settings import default_settings

pytestmark = [pytest.mark.cluster, pytest.mark.slow]


def test_pool_and_local_cluster_give_identical_perturbation_datasets(tmp_path):
    distributed = pytest.importorskip("distributed")
    settings = default_settings().with_overrides({"scan": {"chunk_points": 5}})
    grid = make_grid(
        k_hat=(4.0, 7.0), angle_deg=(55.0, 70.0), energy_hat=(6.0, 12.0), counts=(3, 2, 3)
    )
    spec = resolve_evaluator("fixed-point", settings=settings)
    map_file = run_scan(
        grid, spec, out=tmp_path / "map.nc", settings=settings, backend="serial", progress=False
    ).out
    on_pool = perturbation_scan(
        map_file,
        out=tmp_path / "pool.nc",
        settings=settings,
        backend="pool",
        workers=2,
        progress=False,
    )
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = distributed.Client(cluster)
    try:
        on_dask = perturbation_scan(
            map_file, out=tmp_path / "dask.nc", settings=settings, client=client, progress=False
        )
    finally:
        client.close()
        cluster.close()
    a, b = load_scan(on_pool.out), load_scan(on_dask.out)
    assert on_pool.n_chunks == on_dask.n_chunks > 1
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values)
