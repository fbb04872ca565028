"""Slice boundary curves by two-parameter continuation (pipeline/maps/curves.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.errors import DataError
from pipeline.maps.boundary import trace_slice, write_boundaries
from pipeline.maps.curves import (
    TABLE_COLUMNS,
    curve_checks,
    curves_table,
    read_curves,
    trace_curves,
    write_curves,
)
from pipeline.maps.plots import draw_boundary_curves, nearest_gr_slice
from pipeline.schemas import schema_problems

E_SLICE = 9.717391304347826  # an energy of the 24^3 map's grid


@pytest.fixture(scope="module")
def traced():
    sb = trace_slice(E_SLICE, n=12)
    result = trace_curves(sb)
    return sb, result["curves"], result["failed_seeds"]


def test_every_traced_point_lies_within_one_cell_of_a_boundary_the_grid_samples(traced):
    sb, curves, _ = traced
    checks = curve_checks(sb, curves)
    assert checks["points"] > 200
    assert checks["points_near_grid_boundary"] == checks["points"]


def test_the_curves_cross_the_grid_lines_where_the_line_continuation_located_them(traced):
    sb, curves, _ = traced
    checks = curve_checks(sb, curves)
    assert checks["crossings"] > 20 and checks["crossings_unsolved"] == 0
    assert checks["crossings_matched"] == checks["crossings"]
    assert checks["crossing_error_cells"]["max"] < 1e-3


def test_each_located_kind_becomes_one_curve_per_edge(traced):
    _, curves, failed = traced
    kinds = [c.kind for c in curves]
    assert failed == []
    # one flight-onset and one touch-down-at-apex edge; two λ = −1 curves (the corridor's edges)
    assert kinds.count("flight_onset") == 1 and kinds.count("touchdown_apex") == 1
    assert kinds.count("period_doubling") == 2
    for c in curves:
        assert np.max(c.residual) < 1e-9 and np.max(c.fixed_point_residual) < 1e-9


def test_the_curves_table_matches_its_schema_and_reads_back(traced, tmp_path):
    _, curves, _ = traced
    table = curves_table(curves, policy="aperture", energy_hat=E_SLICE)
    assert list(table.columns) == [c if c != "angle_deg" else "phi0_deg" for c in TABLE_COLUMNS]
    path = write_curves(table, tmp_path / "c.csv")
    back = read_curves(path)
    rows = back.head(50).to_dict(orient="records")
    clean = [{k: (None if isinstance(v, float) and np.isnan(v) else v) for k, v in r.items()} for r in rows]  # fmt: skip
    assert [p for r in clean for p in schema_problems(r, "boundary_curves.schema.json")] == []
    assert np.allclose(back["k_hat"], table["k_hat"]) and back["curve"].nunique() == len(curves)


def test_a_table_with_a_bad_field_is_refused_naming_line_and_column(traced, tmp_path):
    _, curves, _ = traced
    table = curves_table(curves[:1], policy="aperture", energy_hat=E_SLICE)
    table.loc[2, "kind"] = "wobble"
    path = write_curves(table, tmp_path / "bad.csv")
    with pytest.raises(DataError, match="line 4") as info:
        read_curves(path)
    assert "kind" in str(info.value)
    other = tmp_path / "other.csv"
    pd.DataFrame({"a": [1]}).to_csv(other, index=False)
    with pytest.raises(DataError, match="not a boundary-curves table"):
        read_curves(other)


def test_draw_boundary_curves_draws_one_line_per_curve_and_picks_the_nearest_gr_slice():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = []
    for curve, (gr, kind) in enumerate([(2.0, "fold"), (2.0, "flight_onset"), (3.0, "fold")]):
        for point in range(3):
            rows.append({"policy": "aperture", "slice_energy_hat": np.nan, "slice_gr": gr, "curve": curve,
                         "kind": kind, "point": point, "k_hat": 4.0 + point, "phi0_deg": 50.0 + curve,
                         "gr": gr})  # fmt: skip
    table = pd.DataFrame(rows)
    subset, level = nearest_gr_slice(table, 2.3)
    assert level == 2.0 and set(subset["curve"]) == {0, 1}
    fig, ax = plt.subplots()
    lines = draw_boundary_curves(ax, table, x="phi0_deg", y="k_hat", gr=2.3)
    assert len(lines) == 2
    assert list(lines[0].get_xdata()) == [50.0, 50.0, 50.0]  # φ0 on x, as Fig. 4B
    assert "GR 2" in lines[0].get_label()
    plt.close(fig)
    energy_only = table.assign(slice_gr=np.nan, slice_energy_hat=9.7)
    assert nearest_gr_slice(energy_only, 2.0)[0].empty


def test_the_slice_figure_writes_the_curves_beside_the_points(traced, tmp_path):
    sb, curves, _ = traced
    table = curves_table(curves, policy="aperture", energy_hat=E_SLICE)
    paths = write_boundaries(sb, tmp_path, curves=table)
    names = sorted(p.name for p in paths)
    assert names == sorted(
        [f"boundaries_E{E_SLICE:g}.{x}" for x in ("csv", "png", "svg")]
        + [f"boundaries_E{E_SLICE:g}_curves.csv"]
    )
    assert len(read_curves(tmp_path / f"boundaries_E{E_SLICE:g}_curves.csv")) == len(table)


def fixed_gr_curves_file(path, *, gr=2.0):
    """A curves table as `groundrun boundary --gr GR` writes one: two curves of three points."""
    rows = []
    for index in range(6):
        row = dict.fromkeys(TABLE_COLUMNS, 1e-9)
        row.update(policy="aperture", slice_energy_hat=float("nan"), slice_gr=gr, kind="fold",
                   curve=index // 3, point=index % 3, k_hat=5.0 + 0.123456789 * index,
                   angle_deg=60.0 + 0.987654321 * index, energy_hat=9.5, gr=2.0, y_hat=0.95,
                   turning="", status_first="bounds", status_last="bounds")  # fmt: skip
        rows.append(row)
    return write_curves(pd.DataFrame(rows).rename(columns={"angle_deg": "phi0_deg"}), path)


def test_curves_of_several_slices_written_one_after_another_read_back(tmp_path):
    first = read_curves(fixed_gr_curves_file(tmp_path / "a.csv", gr=2.0))
    second = read_curves(fixed_gr_curves_file(tmp_path / "b.csv", gr=1.5))
    both = write_curves(pd.concat([first, second], ignore_index=True), tmp_path / "both.csv")
    assert sorted(read_curves(both)["slice_gr"].unique()) == [1.5, 2.0]


def test_a_curve_missing_a_point_is_refused_naming_the_line(tmp_path):
    path = fixed_gr_curves_file(tmp_path / "c.csv")
    lines = path.read_text().split("\n")
    path.write_text("\n".join(lines[:4] + lines[5:]))  # curve 1's first point (line 5)
    with pytest.raises(DataError, match="line 5, column 'point'") as refused:
        read_curves(path)
    assert "point 1 of curve 1 where point 0 was expected" in str(refused.value)
