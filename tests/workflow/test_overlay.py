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
    panels = overlay.overlay_panels(
        points,
        lambda gr, band: overlay.solver_slice(
            gr, band, k_hat=np.linspace(4.5, 6, 3), phi0_deg=[60.0, 65.0, 70.0]
        ),
    )
    overlay.overlay_figure(panels, points, out)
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
        {"trial_id": ["t"], "animal_id": ["A"], "k_hat": [5.3], "phi0_deg": [65.0], "gr": [2.1],
         "inside": [True], "psi_measured": [1.3], "psi_model": [1.31]}
    )  # fmt: skip
    background = overlay.MapSlice(
        np.array([4.5, 6.0]), np.array([60.0, 70.0]), 2.1, np.full((2, 2), 1.3), "test"
    )
    panels = overlay.overlay_panels(points, lambda gr, band: background)
    out = tmp_path / "overlay.png"
    overlay.overlay_figure(panels, points, out, curves=curves)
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


def _birds_far_apart_in_gr() -> pd.DataFrame:
    # Three birds of the bundled examples' kind: the fast one (GR 2.15) sits where the
    # slice at the birds' median GR has no periodic solution, but its own GR has one.
    return pd.DataFrame(
        {
            "trial_id": ["slow", "middle", "fast"],
            "animal_id": ["A", "B", "A"],
            "k_hat": [4.41, 5.03, 6.16],
            "phi0_deg": [65.0, 66.1, 72.8],
            "gr": [1.22, 1.77, 2.15],
            "psi": [1.25, 1.31, 1.60],
        }
    )


def _cell_under(mesh, x, y):
    """The drawn value of a pcolormesh under the point (x, y): (finite, masked)."""
    corners = mesh.get_coordinates()  # (n_rows + 1, n_columns + 1, 2) as (x, y)
    x_edges, y_edges = corners[0, :, 0], corners[:, 0, 1]
    j = np.searchsorted(x_edges, x, side="right") - 1
    i = np.searchsorted(y_edges, y, side="right") - 1
    values = np.ma.asarray(mesh.get_array()).reshape(len(y_edges) - 1, len(x_edges) - 1)
    return not np.ma.is_masked(values[i, j])


def test_every_bird_drawn_inside_sits_on_a_periodic_cell_of_its_own_panel():
    import matplotlib.pyplot as plt

    points = overlay.overlay_points(_birds_far_apart_in_gr())
    assert points["inside"].all()
    k_axis, phi_axis = np.linspace(3.0, 7.5, 10), np.linspace(57.0, 80.0, 10)
    # the old figure's single background, at the median GR, had the fast bird on a blank cell
    median_gr = float(points["gr"].median())
    median = overlay.solver_slice(median_gr, points, k_hat=k_axis, phi0_deg=phi_axis)
    fast = points.set_index("trial_id").loc["fast"]
    assert not median.periodic_at(fast["k_hat"], fast["phi0_deg"])[0]

    panels = overlay.overlay_panels(
        points, lambda gr, band: overlay.solver_slice(gr, band, k_hat=k_axis, phi0_deg=phi_axis)
    )
    assert [len(p.points) for p in panels] == [1, 1, 1]  # three GR bands
    for panel in panels:
        for row in panel.points.itertuples():
            assert panel.gr_low <= row.gr < panel.gr_high
    fig = overlay.overlay_figure(panels, points, None)
    try:
        checked = 0
        for ax in fig.axes:
            meshes = [c for c in ax.collections if hasattr(c, "get_coordinates")]
            birds = [c for c in ax.collections if c.get_gid() in overlay.DRAWN_AS]
            if not meshes:
                continue
            for collection in birds:
                for x, y in collection.get_offsets():
                    periodic = _cell_under(meshes[0], x, y)
                    if collection.get_gid() == "inside":
                        assert periodic
                    elif collection.get_gid() == "outside":
                        assert not periodic
                    checked += 1
        assert checked == len(points)
    finally:
        plt.close(fig)


def test_overlay_legend_colours_are_the_markers_colours_and_off_the_psi_colormap():
    import matplotlib.pyplot as plt
    from matplotlib import colormaps
    from matplotlib.colors import to_rgba

    points = overlay.overlay_points(_birds_far_apart_in_gr())
    k_axis, phi_axis = np.linspace(3.0, 7.5, 6), np.linspace(57.0, 80.0, 6)
    panels = overlay.overlay_panels(
        points, lambda gr, band: overlay.solver_slice(gr, band, k_hat=k_axis, phi0_deg=phi_axis)
    )
    # one bird drawn against a slice that disagrees with it: a marker of its own
    panels[0].points["drawn_as"] = "inside_not_in_slice"
    fig = overlay.overlay_figure(panels, points, None)
    try:
        legend = next(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)
        kind_of = {label: kind for kind, label in overlay.DRAWN_AS.items()}
        entries = {
            kind_of[t.get_text()]: h
            for t, h in zip(legend.texts, legend.legend_handles)
            if t.get_text() in kind_of
        }
        drawn = [c for ax in fig.axes for c in ax.collections if c.get_gid() in overlay.DRAWN_AS]
        assert {c.get_gid() for c in drawn} == set(entries) == {"inside", "inside_not_in_slice"}
        for collection in drawn:
            handle = entries[collection.get_gid()]
            assert tuple(collection.get_facecolor()[0]) == to_rgba(handle.get_markerfacecolor())
            assert tuple(collection.get_edgecolor()[0]) == to_rgba(handle.get_markeredgecolor())
        texts = {t.get_text() for t in legend.texts}
        assert overlay.DRAWN_AS["inside_not_in_slice"] in texts
        assert {"animal A", "animal B"} <= texts
        psi_colours = colormaps[overlay.PSI_CMAP](np.linspace(0, 1, 256))[:, :3]
        for style in overlay.DRAWN_STYLE.values():
            face = np.array(to_rgba(style["facecolor"])[:3])
            assert np.min(np.linalg.norm(psi_colours - face, axis=1)) > 0.25
    finally:
        plt.close(fig)


def test_bird_whose_own_verdict_differs_from_its_panel_gets_the_near_edge_marker_and_outline():
    import matplotlib.pyplot as plt

    axes = (np.array([4.0, 5.0, 6.0]), np.array([60.0, 65.0, 70.0]))
    nothing = overlay.MapSlice(*axes, 1.5, np.full((3, 3), np.nan), "test")
    everything = overlay.MapSlice(*axes, 1.5, np.full((3, 3), 1.3), "test")
    corner = overlay.MapSlice(*axes, 1.3, np.where(np.eye(3, dtype=bool), 1.3, np.nan), "test")
    points = pd.DataFrame(
        {
            "trial_id": ["a", "b", "c"],
            "animal_id": ["A", "A", "B"],
            "k_hat": [5.0, 5.0, 5.0],
            "phi0_deg": [65.0, 65.0, 65.0],
            "gr": [1.3, 1.4, 1.8],
            "inside": [True, False, False],
            "psi_measured": [1.3, 1.3, 1.3],
            "psi_model": [1.31, np.nan, np.nan],
        }
    )
    asked = []

    def slice_at_gr(gr, band):
        asked.append((gr, list(band["trial_id"])))
        if list(band["trial_id"]) == ["a"]:
            return corner  # bird a's own GR: periodic under it
        return nothing if gr < 1.5 else everything

    panels = overlay.overlay_panels(points, slice_at_gr)
    drawn = pd.concat([p.points for p in panels]).set_index("trial_id")["drawn_as"]
    assert drawn.to_dict() == {"a": "inside_not_in_slice", "b": "outside", "c": "outside_in_slice"}
    # each differing bird's own slice is computed at its own GR
    assert (1.3, ["a"]) in asked and (1.8, ["c"]) in asked
    assert set(panels[0].own_slices) == {"a"} and set(panels[1].own_slices) == {"c"}
    fig = overlay.overlay_figure(panels, points, None)
    try:
        outlines = {c.get_gid() for ax in fig.axes for c in ax.collections if c.get_gid()}
        # c's own slice is periodic everywhere: no edge to draw; a's has one
        assert "own_slice:a" in outlines and "own_slice:c" not in outlines
        legend = next(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)
        assert "edge of the periodic domain at that bird's own GR" in {
            t.get_text() for t in legend.texts
        }
    finally:
        plt.close(fig)


def test_slice_cells_hold_their_nearest_node_and_nothing_beyond_the_grid():
    psi = np.array([[1.2, np.nan, 1.3], [np.nan, 1.4, np.nan]])
    grid = overlay.MapSlice(np.array([4.0, 6.0]), np.array([60.0, 62.0, 70.0]), 1.5, psi, "t")
    k_edges, phi_edges = grid.cell_edges()
    np.testing.assert_allclose(k_edges, [3.0, 5.0, 7.0])
    np.testing.assert_allclose(phi_edges, [59.0, 61.0, 66.0, 74.0])
    assert grid.periodic_at([4.9, 5.1, 4.0, 4.0], [60.9, 62.0, 65.9, 66.1]).tolist() == [
        True,
        True,
        False,
        True,
    ]
    assert not grid.periodic_at(7.5, 60.0)[0] and not grid.periodic_at(4.0, 58.0)[0]


def test_overlay_figure_without_a_drawable_bird_says_so(tmp_path):
    points = overlay.overlay_points(
        pd.DataFrame(
            {
                "trial_id": ["t"],
                "animal_id": ["A"],
                "k_hat": [np.nan],
                "phi0_deg": [65.0],
                "gr": [1.5],
                "psi": [1.3],
            }
        )
    )
    panels = overlay.overlay_panels(points, lambda gr, band: pytest.fail("no slice is needed"))
    assert panels == []
    fig = overlay.overlay_figure(panels, points, None)
    assert "1 without usable parameters not drawn" in fig.get_suptitle()
    import matplotlib.pyplot as plt

    plt.close(fig)
    out = overlay.overlay_figure(panels, points, tmp_path / "overlay.png")
    assert out.stat().st_size > 5_000


def test_solver_slice_holds_each_bird_of_a_small_band_as_a_node():
    band = pd.DataFrame({"k_hat": [5.03, 6.16], "phi0_deg": [66.1, 72.8]})
    grid = overlay.solver_slice(1.77, band, k_hat=[4.0, 7.0], phi0_deg=[60.0, 75.0])
    assert set(band["k_hat"]) <= set(grid.k_hat) and set(band["phi0_deg"]) <= set(grid.phi0_deg)
    bare = overlay.solver_slice(
        1.77, band, k_hat=[4.0, 7.0], phi0_deg=[60.0, 75.0], max_bird_nodes=1
    )
    assert bare.k_hat.tolist() == [4.0, 7.0]
