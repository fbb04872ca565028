"""Traced slice boundaries against the grid method (pipeline/maps/boundary.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.maps.boundary import (
    chain_curves,
    coverage,
    grid_changes,
    trace_slice,
    write_boundaries,
)

E_SLICE = 9.717391304347826  # an energy of the 24^3 map's grid


@pytest.fixture(scope="module")
def slice_12():
    return trace_slice(E_SLICE, n=12)


def test_every_changing_grid_cell_lies_within_one_cell_of_a_traced_boundary(slice_12):
    cov = coverage(slice_12)
    assert cov["changed_cells"] > 10  # the slice has a domain edge and a saddle band
    assert cov["changed_cells_near_curve"] == cov["changed_cells"]


def test_every_traced_point_separates_cells_of_different_status(slice_12):
    cov = coverage(slice_12)
    assert cov["traced_points"] > 20
    assert cov["traced_points_separating"] == cov["traced_points"]


def test_the_slice_has_the_domain_edges_and_stability_boundaries(slice_12):
    kinds = set(slice_12.points["kind"])
    assert {"flight_onset", "touchdown_apex", "spiral_node"} <= kinds
    # flight begins at stiff legs: every flight-onset point is to the right of the domain's
    # touch-down edge on its phi0 line
    pts = slice_12.points
    for phi0, line in pts[pts["line"] == "phi0"].groupby("phi0_deg"):
        fl = line[line["kind"] == "flight_onset"]["k_hat"]
        td = line[line["kind"] == "touchdown_apex"]["k_hat"]
        if len(fl) and len(td):
            assert fl.min() > td.max(), phi0


def test_grid_changes_marks_both_cells_of_a_differing_pair():
    grid = {
        "status": np.array([["ok", "ok"], ["ok", "no_sign_change"]]),
        "stability": np.array([["saddle", "saddle"], ["saddle", ""]]),
    }
    assert grid_changes(grid).tolist() == [[False, True], [True, True]]


def test_curves_chain_neighbouring_points_and_split_distant_ones():
    pts = pd.DataFrame(
        {
            "kind": ["fold"] * 5,
            "k_hat": [1.0, 1.0, 1.0, 9.0, 5.0],
            "phi0_deg": [1.0, 2.0, 3.0, 4.0, 5.0],
            "y_hat": 0.0,
            "line": "phi0",
        }
    )
    curves = chain_curves(pts, np.arange(11.0), np.arange(11.0))
    # k 1,1,1 on neighbouring phi0 lines: one curve; k 9 and 5 are too far from it
    assert curves["curve"].nunique() == 3
    first = curves[curves["k_hat"] == 1.0]
    assert first["curve"].nunique() == 1 and len(first) == 3


def test_boundaries_written_as_csv_png_svg(slice_12, tmp_path):
    paths = write_boundaries(slice_12, tmp_path)
    assert {p.suffix for p in paths} == {".csv", ".png", ".svg"}
    assert all(p.stat().st_size > 0 for p in paths)
    table = pd.read_csv(paths[0])
    assert {"kind", "k_hat", "phi0_deg", "y_hat", "curve", "energy_hat"} <= set(table.columns)
    assert len(table) == len(slice_12.points)


def test_process_pool_gives_the_same_boundary_points(slice_12):
    pooled = trace_slice(E_SLICE, n=12, workers=2)
    pd.testing.assert_frame_equal(pooled.points, slice_12.points)


def test_margin_of_safety_is_the_distance_to_where_the_orbit_stops_existing():
    from pipeline.bslip import fixed_point_at_gr
    from pipeline.maps.boundary import margin_of_safety

    m = margin_of_safety(5.3, 65.0, 3.0)
    assert m["status"] == "ok"
    # along k_hat and phi0 at the bird's GR: the fixed-GR searches either side of the edge
    dk = m["k_hat"]["plus"]
    assert m["k_hat"]["kind_plus"] == "flight_onset" and 0.5 < dk < 5.0
    assert fixed_point_at_gr(5.3 + dk - 1e-3, gr=3.0, phi0_deg=65.0).ok
    assert not fixed_point_at_gr(5.3 + dk + 1e-3, gr=3.0, phi0_deg=65.0).ok
    dphi = m["phi0_deg"]["minus"]
    assert m["phi0_deg"]["kind_minus"] == "touchdown_apex"
    assert fixed_point_at_gr(5.3, gr=3.0, phi0_deg=65.0 - dphi + 1e-3).ok
    assert not fixed_point_at_gr(5.3, gr=3.0, phi0_deg=65.0 - dphi - 1e-3).ok
    assert m["gr"]["kind_minus"] in ("fold", "touchdown_apex", "flight_onset", "branch_end")
    fractions = [dk / 8.0, dphi / 35.0, m["nearest"]["fraction_of_range"]]
    assert m["nearest"]["fraction_of_range"] == min(fractions)


def test_margin_of_safety_outside_the_domain_is_a_status():
    from pipeline.maps.boundary import margin_of_safety

    m = margin_of_safety(9.5, 79.0, 3.0)
    assert set(m) == {"status"} and m["status"] != "ok"


def test_fixed_gr_slice_keeps_the_speed_at_every_boundary_point():
    from pipeline.bslip import ltp_speed

    sb = trace_slice(None, gr=2.0, n=8)
    assert sb.gr == 2.0 and len(sb.points) > 5
    for row in sb.points.itertuples():
        assert abs(ltp_speed(0.0, row.y_hat, row.energy_hat, row.k_hat) - 2.0) < 1e-8
    cov = coverage(sb)
    assert cov["changed_cells_near_curve"] == cov["changed_cells"]


def test_attack_slice_is_traced_with_its_own_angle_column(tmp_path):
    sb = trace_slice(9.717391304347826, n=8, phi0_range=(24.0, 66.0), policy="attack")
    assert "alpha0_deg" in sb.points.columns and "phi0_deg" not in sb.points.columns
    cov = coverage(sb)
    assert cov["changed_cells"] > 0 and cov["changed_cells_near_curve"] == cov["changed_cells"]
    paths = write_boundaries(sb, tmp_path)
    assert paths[0].name.endswith("_attack.csv")
