"""Overlay: a bird's point is inside exactly when the solver has a periodic solution there."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.bslip import fixed_point, fixed_point_at_gr
from pipeline.workflow import overlay


def test_point_on_a_known_orbit_is_inside_and_model_psi_matches_the_orbit():
    orbit = fixed_point(5.3, energy_hat=6.0, phi0_deg=65.0)
    assert orbit.status == "ok"
    table = pd.DataFrame(
        {
            "trial_id": ["on_orbit", "outside"],
            "animal_id": ["A", "A"],
            "k_hat": [5.3, 2.0],
            "phi0_deg": [65.0, 45.0],
            "gr": [orbit.gr, 1.0],
            "psi": [orbit.psi + 0.01, 1.3],
        }
    )
    points = overlay.overlay_points(table).set_index("trial_id")
    assert bool(points.loc["on_orbit", "inside"])
    # Solving for Ê at the orbit's GR must land on the same orbit.
    assert points.loc["on_orbit", "energy_hat_model"] == pytest.approx(6.0, abs=1e-6)
    assert points.loc["on_orbit", "psi_model"] == pytest.approx(orbit.psi, abs=1e-6)
    assert points.loc["on_orbit", "psi_difference"] == pytest.approx(-0.01, abs=1e-6)
    # A soft, steep-legged corner of the domain without periodic grounded running
    # (cross-checked with the energy-parametrized solver below).
    assert not bool(points.loc["outside", "inside"])
    assert np.isnan(points.loc["outside", "psi_model"])
    assert points.loc["outside", "model_status"] != "ok"
    assert fixed_point_at_gr(2.0, gr=1.0, phi0_deg=45.0).status != "ok"


def test_slice_marks_the_known_orbit_as_periodic(tmp_path):
    orbit = fixed_point(5.3, energy_hat=6.0, phi0_deg=65.0)
    background = overlay.map_slice_at_gr(orbit.gr, k_hat=[5.3], phi0_deg=[65.0])
    assert background.periodic[0, 0]
    assert background.psi[0, 0] == pytest.approx(orbit.psi, abs=1e-6)
    points = overlay.overlay_points(
        pd.DataFrame(
            {
                "trial_id": ["t"],
                "animal_id": ["A"],
                "k_hat": [5.3],
                "phi0_deg": [65.0],
                "gr": [orbit.gr],
                "psi": [1.3],
            }
        )
    )
    out = tmp_path / "overlay.png"
    overlay.overlay_figure(
        points,
        overlay.map_slice_at_gr(
            orbit.gr, k_hat=np.linspace(4.5, 6, 3), phi0_deg=[60.0, 65.0, 70.0]
        ),
        out,
    )
    assert out.stat().st_size > 10_000


def test_overlay_figure_draws_the_traced_curves_of_the_nearest_gr_slice(tmp_path, monkeypatch):
    from pipeline.maps import plots

    drawn = {}

    def spy(ax, curves, **kw):
        drawn["gr"] = kw.get("gr")
        drawn["axes"] = (kw.get("x"), kw.get("y"))
        return plots.draw_boundary_curves(ax, curves, **kw)

    monkeypatch.setattr(overlay, "draw_boundary_curves", spy)
    curves = pd.DataFrame(
        {"policy": "aperture", "slice_energy_hat": np.nan, "slice_gr": 2.0, "curve": 0,
         "kind": "flight_onset", "point": [0, 1, 2], "k_hat": [5.0, 5.5, 6.0],
         "phi0_deg": [60.0, 65.0, 70.0], "gr": 2.0}
    )  # fmt: skip
    points = pd.DataFrame(
        {"trial_id": ["t"], "animal_id": ["A"], "k_hat": [5.3], "phi0_deg": [65.0], "inside": [True],
         "psi_measured": [1.3], "psi_model": [1.31]}
    )  # fmt: skip
    background = overlay.MapSlice(
        np.array([4.5, 6.0]), np.array([60.0, 70.0]), 2.1, np.full((2, 2), 1.3), "test"
    )
    out = tmp_path / "overlay.png"
    overlay.overlay_figure(points, background, out, curves=curves)
    assert out.stat().st_size > 10_000
    assert drawn == {"gr": 2.1, "axes": ("phi0_deg", "k_hat")}


def test_overlay_rows_carry_the_margin_of_safety_of_inside_points():
    from pipeline.maps.boundary import MARGIN_COLUMNS

    table = pd.DataFrame(
        {
            "trial_id": ["inside", "outside"],
            "animal_id": ["A", "A"],
            "k_hat": [5.3, 2.0],
            "phi0_deg": [65.0, 45.0],
            "gr": [3.0, 1.0],
            "psi": [1.3, 1.3],
        }
    )
    points = overlay.overlay_points(table).set_index("trial_id")
    assert set(MARGIN_COLUMNS) <= set(points.columns)
    row = points.loc["inside"]
    assert row["margin_nearest_edge"] == "k_hat+ flight_onset"
    # the edge is where the fixed-GR search stops finding the orbit
    dk = row["margin_k_hat_plus"]
    assert fixed_point_at_gr(5.3 + dk - 1e-3, gr=3.0, phi0_deg=65.0).ok
    assert not fixed_point_at_gr(5.3 + dk + 1e-3, gr=3.0, phi0_deg=65.0).ok
    assert row["margin_nearest_fraction"] == pytest.approx(dk / 8.0)
    assert np.isnan(row["margin_k_hat_minus"])  # no edge down to k_hat = 2 at this phi0, GR
    out = points.loc["outside"]
    assert out["margin_nearest_edge"] == "" and np.isnan(out["margin_k_hat_plus"])
