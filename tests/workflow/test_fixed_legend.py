"""A fixed legend: an entry in each artist's style, column after column, in its strip, apart."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from pipeline.workflow.figure_canvas import CachedTextCanvas
from pipeline.workflow.fixed_legend import FixedLegend

ROW_IN = 0.15


def _figure_with_artists():
    fig = Figure(figsize=(6, 4), dpi=100)
    CachedTextCanvas(fig)
    ax = fig.add_axes((0.1, 0.5, 0.8, 0.4))
    artists = [
        ax.plot([0, 1], [0, 1], label="plate 1 vertical")[0],
        ax.plot([0, 1], [1, 0], "--", color="C1", lw=0.8, label="plate 1 fore–aft")[0],
        ax.plot([0.5], [0], "k|", ms=12, label="rest length l0")[0],
        ax.plot([0, 1], [0.5, 0.6], "o-", color="green", label="with markers")[0],
        ax.axvspan(
            0.2, 0.4, color="gold", alpha=0.12, label="fit windows (every contact on a plate)"
        ),
    ]
    return fig, artists


def _legend(fig, artists, *, width=0.8, ncol=2):
    legend = FixedLegend(
        fig, artists, [a.get_label() for a in artists], top_left=(0.1, 0.4), width=width,
        row_height_in=ROW_IN, ncol=ncol,
    )  # fmt: skip
    fig.add_artist(legend)
    fig.canvas.draw()
    return legend


def test_each_entry_is_in_the_style_of_its_artist_with_its_label():
    fig, artists = _figure_with_artists()
    legend = _legend(fig, artists)
    assert [t.get_text() for t in legend.texts] == [a.get_label() for a in artists]
    for handle, artist in zip(legend.legend_handles[:4], artists[:4], strict=True):
        for style in ("get_linestyle", "get_linewidth", "get_marker", "get_markersize"):
            assert getattr(handle, style)() == getattr(artist, style)(), style
        assert to_rgba(handle.get_color()) == to_rgba(artist.get_color())
        # the line across the handle, with one marker at its middle
        assert len(handle.get_xdata()) == 3 and list(handle.get_markevery()) == [1]
    span, window = legend.legend_handles[4], artists[4]
    assert span.get_facecolor() == window.get_facecolor() and span.get_alpha() == window.get_alpha()


def test_entries_fill_the_columns_one_after_another_in_rows_of_the_given_height():
    fig, artists = _figure_with_artists()
    legend = _legend(fig, artists)
    renderer = fig.canvas.get_renderer()
    centres = np.array([t.get_window_extent(renderer).get_points().mean(axis=0) for t in legend.texts])  # fmt: skip
    rows_px = ROW_IN * fig.dpi
    # five entries in two columns: three in the first, two in the second
    np.testing.assert_allclose(np.diff(centres[:3, 1]), -rows_px, atol=1)
    np.testing.assert_allclose(centres[3:, 1], centres[:2, 1], atol=1)
    assert centres[3, 0] > centres[:3, 0].max()
    top_px = 0.4 * fig.bbox.height
    assert centres[0, 1] == pytest.approx(top_px - rows_px / 2, abs=1)
    box = legend.get_window_extent(renderer)
    assert box.y1 <= top_px + 1 and box.y0 >= top_px - 3 * rows_px - 1


def test_no_entry_overlaps_another_and_the_legend_is_centred_in_its_strip():
    fig, artists = _figure_with_artists()
    legend = _legend(fig, artists)
    renderer = fig.canvas.get_renderer()
    texts = [t.get_window_extent(renderer) for t in legend.texts]
    for i, first in enumerate(texts):
        for second in texts[i + 1 :]:
            assert not first.overlaps(second)
    lefts = []
    for handle, text in zip(legend.legend_handles, texts, strict=True):
        if hasattr(handle, "get_xydata"):  # a line: its ends (a marker sits at its middle)
            ends = handle.get_transform().transform(handle.get_xydata())
        else:
            ends = handle.get_window_extent(renderer).get_points()
        assert ends[:, 0].max() < text.x0  # the handle ends before its label
        assert text.y0 < ends[:, 1].min() <= ends[:, 1].max() < text.y1  # on its label's row
        lefts.append(ends[:, 0].min())
    # the drawn entries, from the first handle's start to the widest label's end, are centred
    strip = (0.1 * fig.bbox.width, 0.9 * fig.bbox.width)
    left, right = min(lefts), max(t.x1 for t in texts)
    assert left - strip[0] == pytest.approx(strip[1] - right, abs=0.02 * fig.dpi)


def test_a_legend_wider_than_its_strip_starts_at_the_strip_left():
    fig, artists = _figure_with_artists()
    legend = _legend(fig, artists, width=0.05, ncol=5)
    box = legend.get_window_extent(fig.canvas.get_renderer())
    assert box.x0 == pytest.approx(0.1 * fig.bbox.width, abs=2)


def test_an_artist_without_a_handle_style_is_refused_by_name():
    fig, _ = _figure_with_artists()
    scatter = fig.axes[0].scatter([0], [0], label="points")
    with pytest.raises(TypeError, match="PathCollection"):
        FixedLegend(fig, [scatter], ["points"], top_left=(0, 1), width=1.0, row_height_in=ROW_IN)
