"""Plots of pipeline/maps/plots.py are written, non-empty, as PNG and SVG."""

from __future__ import annotations

from pipeline.maps.plots import write_plots


def test_every_plot_written_as_png_and_svg(tiny_map, tiny_attack_map, tmp_path):
    paths = write_plots(tiny_map, tmp_path / "plots", attack_ds=tiny_attack_map, dpi=40)
    stems = {p.stem for p in paths}
    assert stems == {"fig4a_psi", "fig4c_stability_aperture", "fig4d_attack_on_aperture_orbits", "fig4d_stability_attack"}  # fmt: skip
    for path in paths:
        data = path.read_bytes()
        assert len(data) > 1000
        if path.suffix == ".png":
            assert data[:8] == b"\x89PNG\r\n\x1a\n"
        else:
            text = data.decode()
            assert "<svg" in text
    svg = (tmp_path / "plots" / "fig4c_stability_aperture.svg").read_text()
    # readable without the paper: the legend names the types, the axes their symbols
    assert "unstable spiral" in svg and "saddle" in svg


def test_attack_map_alone_gives_fig4d(tiny_attack_map, tmp_path):
    paths = write_plots(tiny_attack_map, tmp_path, dpi=40)
    assert {p.name for p in paths} == {"fig4d_stability_attack.png", "fig4d_stability_attack.svg"}


def test_traced_curves_are_drawn_on_the_3d_views_of_their_policy(tiny_map, tiny_attack_map, tmp_path, monkeypatch):  # fmt: skip
    import numpy as np
    import pandas as pd

    from pipeline.maps import plots

    calls = []

    def spy(ax, curves, **kw):
        calls.append((sorted(set(curves["policy"])), kw.get("y"), kw.get("z")))
        return []

    monkeypatch.setattr(plots, "draw_boundary_curves", spy)
    rows = [
        {"policy": p, "slice_energy_hat": 9.7, "slice_gr": np.nan, "curve": i, "kind": "fold",
         "point": 0, "k_hat": 4.0, "phi0_deg": 60.0 if p == "aperture" else np.nan,
         "alpha0_deg": 50.0 if p == "attack" else np.nan, "energy_hat": 9.7, "gr": 2.0}
        for i, p in enumerate(["aperture", "attack"])
    ]  # fmt: skip
    plots.write_plots(tiny_map, tmp_path, attack_ds=tiny_attack_map, dpi=40, curves=pd.DataFrame(rows))  # fmt: skip
    # Fig. 4A and 4C at (k̂, φ0, GR) with the aperture curves; Fig. 4D (3-D and projection)
    # at (k̂, α0, Ê) with the attack curves; the attack-on-aperture-orbits view has none
    assert calls == [
        (["aperture"], "phi0_deg", "gr"),
        (["aperture"], "phi0_deg", "gr"),
        (["attack"], "alpha0_deg", "energy_hat"),
        (["attack"], "alpha0_deg", None),
    ]
