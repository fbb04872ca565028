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
