"""The engine with the real solver: the fixed-point evaluator on the pool equals direct solver calls."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.scan import load_scan, make_grid, resolve_evaluator, run_scan
from pipeline.scan.admissible import admissible_ltp
from pipeline.settings import load_settings


@pytest.fixture(scope="module")
def fixed_point():
    bslip = pytest.importorskip("pipeline.bslip.fixed_point")
    bslip.fixed_point(
        5.3, energy_hat=10.0, phi0_deg=65.0
    )  # compile (or load numba's cache) once here
    return bslip.fixed_point


def test_fixed_point_scan_on_the_pool_equals_direct_solver_calls(tmp_path, fixed_point):
    grid = make_grid(k_hat=(3, 7), angle_deg=(55, 70), energy_hat=(5, 12), counts=(3, 2, 3))
    spec = resolve_evaluator("fixed-point", settings=load_settings())
    ds = load_scan(
        run_scan(
            grid,
            spec,
            out=tmp_path / "fp.nc",
            backend="pool",
            workers=2,
            progress=False,
            chunk_points=4,
        ).out
    )
    assert ds.attrs["evaluator_version"].startswith("1+bslip.")
    n_ok = 0
    for i, k_hat in enumerate(ds["k_hat"].values):
        for j, phi0 in enumerate(ds["phi0_deg"].values):
            for m, energy in enumerate(ds["energy_hat"].values):
                direct = fixed_point(float(k_hat), energy_hat=float(energy), phi0_deg=float(phi0))
                point = ds.isel(k_hat=i, phi0_deg=j, energy_hat=m)
                assert str(point["status"].values) == direct.status
                if direct.ok:
                    n_ok += 1
                    np.testing.assert_allclose(point["y_hat"].values, direct.y_hat, rtol=1e-12)
                    lam = sorted(direct.eigenvalues, key=lambda z: (z.real, z.imag))
                    got = sorted(
                        [
                            complex(point["lambda1_re"], point["lambda1_im"]),
                            complex(point["lambda2_re"], point["lambda2_im"]),
                        ],
                        key=lambda z: (z.real, z.imag),
                    )
                    np.testing.assert_allclose(got, lam, rtol=1e-10)
                    assert str(point["stability"].values) == direct.stability
                else:
                    assert (
                        math.isnan(float(point["y_hat"])) and int(point["newton_iterations"]) == -1
                    )
    assert n_ok >= 3  # the grid lies partly in the paper's periodic domain


def test_fixed_points_lie_in_the_admissible_range_and_conserve_energy(tmp_path, fixed_point):
    grid = make_grid(k_hat=(3, 7), angle_deg=(60, 60), energy_hat=(6, 14), counts=(3, 1, 4))
    ds = load_scan(
        run_scan(
            grid,
            resolve_evaluator("fixed-point"),
            out=tmp_path / "fp.nc",
            backend="serial",
            progress=False,
        ).out
    )
    ok = ds["status"].values == "ok"
    assert ok.sum() >= 3
    k, _, e = np.meshgrid(*grid.coords().values(), indexing="ij")
    bounds = admissible_ltp(k[ok], e[ok])
    y, x_rel, gr = ds["y_hat"].values[ok], ds["x_rel_hat"].values[ok], ds["gr"].values[ok]
    assert ((y > bounds["y_hat_min"]) & (y < bounds["y_hat_max"])).all()
    leg = np.hypot(x_rel, y)
    np.testing.assert_allclose(
        y + gr**2 / 2 + (k[ok] - leg) ** 2 / 2, e[ok], rtol=1e-10
    )  # energy at the LTP (sec. 2.3.2)
    np.testing.assert_allclose(ds["psi"].values[ok], k[ok] - leg, rtol=1e-10)
