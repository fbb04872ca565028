"""Fixed-GR slices of pipeline/maps/slice.py against the solver's own fixed point at a given GR."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.bslip.fixed_point import fixed_point, fixed_point_at_gr
from pipeline.errors import DataError
from pipeline.maps.slice import periodic_at_gr, periodic_at_points


def test_slice_orbits_have_the_requested_speed_and_are_the_solver_fixed_points():
    ds = periodic_at_gr([4.0, 6.0, 8.0], [55.0, 65.0], 2.5)
    assert dict(ds.sizes) == {"k_hat": 3, "phi0_deg": 2}
    exists = ds["exists"].values
    assert exists.all()
    np.testing.assert_allclose(ds["gr"].values[exists], 2.5, atol=1e-10)
    for i, k_hat in enumerate(ds["k_hat"].values):
        for j, phi0 in enumerate(ds["phi0_deg"].values):
            # independent path: the solver's paper-seeded fixed point at the slice's energy
            ref = fixed_point(float(k_hat), energy_hat=float(ds["orbit_energy_hat"].values[i, j]), phi0_deg=float(phi0))  # fmt: skip
            assert ref.ok
            assert ref.gr == pytest.approx(2.5, abs=1e-7)
            assert ref.y_hat == pytest.approx(ds["y_hat"].values[i, j], abs=1e-7)
    # and where the solver's GR search succeeds, it gives the same energy
    ref = fixed_point_at_gr(6.0, gr=2.5, phi0_deg=65.0)
    assert ref.ok and ref.energy_hat == pytest.approx(
        float(ds["orbit_energy_hat"].values[1, 1]), abs=1e-6
    )


def test_bslip_fixed_point_at_gr_finds_the_orbit_at_the_low_energy_edge():
    ours = periodic_at_points([8.0], [65.0], [2.5])
    assert ours["exists"][0]
    direct = fixed_point(8.0, energy_hat=float(ours["orbit_energy_hat"][0]), phi0_deg=65.0)
    assert direct.ok and direct.gr == pytest.approx(2.5, abs=1e-7)
    ref = fixed_point_at_gr(8.0, gr=2.5, phi0_deg=65.0)
    assert ref.ok


def test_scattered_points_and_bad_input():
    out = periodic_at_points([6.0, 6.0], [65.0, 65.0], [2.5, 2.5])
    assert out["exists"].tolist() == [True, True]
    assert out["y_hat"][0] == out["y_hat"][1]
    with pytest.raises(DataError, match="gr"):
        periodic_at_gr([5.0], [60.0], -1.0)
    with pytest.raises(ValueError):
        periodic_at_points([5.0, 6.0], [60.0], [2.0])
