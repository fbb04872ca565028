"""The check figures' canvas: a cached text is the text Agg draws, and the PNG is the canvas."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from PIL import Image

from pipeline.workflow import figure_canvas
from pipeline.workflow.figure_canvas import CachedTextCanvas, CachedTextRenderer, png_bytes

DPI = 110.0
TEXTS = [
    ("plate 1 fore–aft", 7.0, 0.0),
    ("−0.25", 10.0, 0.0),
    ("fused − kinematic, fore–aft (mm)", 10.0, 90.0),  # a y label
    ("step 2 (plate 2): k̂ = 6.30, ψ = 1.61", 7.0, 0.0),  # a combining accent
    ("gjpqy", 12.0, 30.0),  # descenders, at an angle
    ("WWW——MMM", 14.0, 45.0),  # wide glyphs
]


def _draw(renderer, text, size, angle, x, y, colour=(0.8, 0.1, 0.1)):
    gc = renderer.new_gc()
    gc.set_foreground(colour)
    renderer.draw_text(gc, x, y, text, FontProperties(size=size), angle)
    gc.restore()
    return np.asarray(renderer.buffer_rgba()).astype(int)


@pytest.mark.parametrize(("text", "size", "angle"), TEXTS)
def test_a_cached_text_is_the_text_agg_draws_at_a_whole_pixel(text, size, angle):
    figure_canvas.clear_text_cache()
    agg = _draw(RendererAgg(400, 300, DPI), text, size, angle, 150.0, 160.0)
    first = _draw(CachedTextRenderer(400, 300, DPI), text, size, angle, 150.0, 160.0)
    again = _draw(CachedTextRenderer(400, 300, DPI), text, size, angle, 150.0, 160.0)
    assert figure_canvas.cached_texts() == 1
    assert (agg != 255).any()  # something was drawn
    np.testing.assert_array_equal(first, again)  # from the cache, as when first drawn
    # glyphs that overlap are blended once rather than one after the other: a level at most
    assert np.abs(first - agg).max() <= 1


def test_a_text_between_pixels_is_drawn_at_the_nearest_whole_pixel():
    between = _draw(CachedTextRenderer(300, 100, DPI), "time (s)", 10.0, 0.0, 40.4, 60.6)
    whole = _draw(CachedTextRenderer(300, 100, DPI), "time (s)", 10.0, 0.0, 40.0, 61.0)
    np.testing.assert_array_equal(between, whole)


def test_one_cached_text_is_drawn_in_each_colour_asked():
    figure_canvas.clear_text_cache()
    red = _draw(CachedTextRenderer(200, 80, DPI), "take-off", 10.0, 0.0, 20.0, 50.0, (1, 0, 0))
    blue = _draw(CachedTextRenderer(200, 80, DPI), "take-off", 10.0, 0.0, 20.0, 50.0, (0, 0, 1))
    assert figure_canvas.cached_texts() == 1
    inked = (red[..., :3] != 255).any(axis=-1)
    np.testing.assert_array_equal(inked, (blue[..., :3] != 255).any(axis=-1))
    assert (red[inked][:, 2] == red[inked][:, 1]).all() and (red[inked][:, 0] == 255).all()
    assert (blue[inked][:, 0] == blue[inked][:, 1]).all() and (blue[inked][:, 2] == 255).all()


def test_texts_of_other_fonts_sizes_or_angles_are_cached_apart():
    figure_canvas.clear_text_cache()
    renderer = CachedTextRenderer(300, 300, DPI)
    for size, angle, weight in [(10, 0, "normal"), (11, 0, "normal"), (10, 90, "normal"), (10, 0, "bold")]:  # fmt: skip
        gc = renderer.new_gc()
        renderer.draw_text(gc, 100.0, 150.0, "GRF", FontProperties(size=size, weight=weight), angle)
        gc.restore()
    assert figure_canvas.cached_texts() == 4


def test_texts_are_laid_out_as_on_agg():
    # the renderer answers matplotlib's question for a font's heights from a cache: the same
    def extents(canvas_class):
        fig = Figure(figsize=(3, 2), dpi=DPI)
        canvas = canvas_class(fig)
        texts = [fig.text(0.1, 0.2 * i, s, fontsize=size, rotation=angle) for i, (s, size, angle) in enumerate(TEXTS)]  # fmt: skip
        texts.append(fig.text(0.5, 0.5, "two\nlines", fontsize=8))
        renderer = canvas.get_renderer()
        return [t.get_window_extent(renderer).bounds for t in texts]

    assert extents(CachedTextCanvas) == extents(FigureCanvasAgg)


def test_a_figure_on_the_canvas_looks_as_on_agg():
    def drawn(canvas_class):
        fig = Figure(figsize=(3, 2), dpi=DPI)
        canvas = canvas_class(fig)
        ax = fig.add_axes((0.2, 0.2, 0.7, 0.6))
        ax.plot([0, 1, 2], [0, 1, 0.5], label="plate 1 vertical")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("GRF (body weights)")
        ax.set_title("$k$ in mathtext")  # drawn by Agg itself
        canvas.draw()
        return np.asarray(canvas.buffer_rgba()).astype(int)

    cached, agg = drawn(CachedTextCanvas), drawn(FigureCanvasAgg)
    # texts move by at most half a pixel: they differ only where there is text
    differs = (cached != agg).any(axis=-1)
    assert differs.mean() < 0.03
    assert np.array_equal(cached[~differs], agg[~differs])


def test_the_png_holds_the_canvas_pixels_and_its_resolution():
    fig = Figure(figsize=(2, 1.5), dpi=DPI)
    canvas = CachedTextCanvas(fig)
    ax = fig.add_axes((0.2, 0.2, 0.7, 0.7))
    ax.plot(np.sin(np.linspace(0, 6, 50)), color="firebrick")
    ax.set_title("touch-down")
    encoded = png_bytes(canvas)
    image = Image.open(io.BytesIO(encoded))
    image.load()
    pixels = np.asarray(canvas.buffer_rgba())
    assert image.mode == "RGB" and image.size == (pixels.shape[1], pixels.shape[0])
    np.testing.assert_array_equal(np.asarray(image), pixels[..., :3])
    assert image.info["dpi"] == pytest.approx((DPI, DPI), abs=0.01)
    assert "Matplotlib" in image.info["Software"]


def test_a_figure_that_is_not_opaque_keeps_its_alpha_in_the_png():
    fig = Figure(figsize=(1, 1), dpi=50)
    fig.patch.set_alpha(0.0)
    canvas = CachedTextCanvas(fig)
    fig.text(0.1, 0.5, "l0")
    image = Image.open(io.BytesIO(png_bytes(canvas, compress_level=1)))
    assert image.mode == "RGBA"
    np.testing.assert_array_equal(np.asarray(image), np.asarray(canvas.buffer_rgba()))
    assert np.asarray(image)[..., 3].min() == 0
