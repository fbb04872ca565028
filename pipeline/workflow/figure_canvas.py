"""The check figures' Agg canvas: each distinct text rasterized once per process, PNG made fast.

Rendering text is most of the cost of a check figure: each of its ~100 texts (tick labels,
legend entries, titles) is laid out and its glyphs rendered one by one on every save, yet
nearly all of them ("0.05", "plate 1 vertical", "time (s)") recur from trial to trial.
:class:`CachedTextCanvas` is a :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`
whose renderer keeps the coverage bitmap of each text it has drawn (keyed by the string,
its font, size, angle and antialiasing) and composites it in the text's colour at the
text's position rounded to whole pixels. A text is rendered once, off screen, by Agg's own
``draw_text``, so a cached text is exactly the text drawn afresh; rounding the position to
a whole pixel (which matplotlib before 3.11 did too) moves a text by at most half a pixel.
Mathtext goes to Agg unchanged.

:func:`png_bytes` encodes the canvas as PNG without the per-row filter search of
Pillow's encoder (a third of the encoding time for a figure of lines on white, and smaller
files for it too).
"""

from __future__ import annotations

import math
import struct
import threading
import zlib
from collections import OrderedDict

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg

#: Texts kept (least recently drawn dropped first): a batch's recurring texts are a few
#: hundred; the rest (a trial's title, its k̂ values) are drawn once.
MAX_CACHED_TEXTS = 2048

_cache: OrderedDict = OrderedDict()
_lock = threading.Lock()  # a Dask worker may draw figures in threads
_font_heights: dict = {}  # (font, dpi) -> (ascent, descent, line gap), as matplotlib measures


def cached_texts() -> int:
    """How many texts' bitmaps are cached in this process."""
    return len(_cache)


def clear_text_cache() -> None:
    """Forget every cached text bitmap."""
    with _lock:
        _cache.clear()


def _font_key(prop) -> tuple:
    # FontProperties is mutable: key on its values, not on the object
    return (
        tuple(prop.get_family()),
        prop.get_slant(),
        prop.get_variant(),
        prop.get_weight(),
        prop.get_stretch(),
        prop.get_size_in_points(),
        prop.get_file(),
    )


def font_height_metrics(prop, dpi: float) -> tuple:
    """A font's ascent, descent and line gap (pixels), as :class:`matplotlib.text.Text` lays out.

    The same computation as ``Text._get_layout`` makes for every text it measures (from the
    font's ``OS/2`` or ``hhea`` table), once per font; ``(None, None, None)`` where the font
    has neither table, for matplotlib's own fallback.
    """
    from matplotlib.font_manager import fontManager, get_font

    font = get_font(fontManager._find_fonts_by_props(prop))
    possible = [
        ("OS/2", "sTypoLineGap", "sTypoAscender", "sTypoDescender"),
        ("hhea", "lineGap", "ascent", "descent"),
    ]
    for table_name, line_gap_key, ascent_key, descent_key in possible:
        table = font.get_sfnt_table(table_name)
        if table is None:
            continue
        scale = prop.get_size_in_points() * dpi / 72 / font.get_sfnt_table("head")["unitsPerEm"]
        return table[ascent_key] * scale, -table[descent_key] * scale, table[line_gap_key] * scale
    return None, None, None


class CachedTextRenderer(RendererAgg):
    """:class:`~matplotlib.backends.backend_agg.RendererAgg` drawing cached text bitmaps."""

    def _get_font_height_metrics(self, prop):
        # the hook matplotlib's text layout asks before it measures a font (matplotlib >= 3.10);
        # answered once per font instead of on every layout of every text
        key = (_font_key(prop), float(self.dpi))
        metrics = _font_heights.get(key)
        if metrics is None:
            metrics = _font_heights[key] = font_height_metrics(prop, self.dpi)
        return metrics

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        """Draw a text from its cached coverage bitmap (rendered by Agg on first use).

        Parameters are those of :meth:`matplotlib.backends.backend_agg.RendererAgg.draw_text`;
        mathtext (``ismath``) is drawn by Agg itself.
        """
        if ismath:
            return super().draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
        features = getattr(mtext, "get_fontfeatures", lambda: None)()
        language = getattr(mtext, "get_language", lambda: None)()
        key = (
            s, _font_key(prop), float(angle), bool(gc.get_antialiased()), float(self.dpi),
            None if features is None else tuple(features), language,
            mpl.rcParams["text.hinting"], mpl.rcParams["text.hinting_factor"],
        )  # fmt: skip
        with _lock:
            bitmap = _cache.get(key)
            if bitmap is not None:
                _cache.move_to_end(key)
        if bitmap is None:
            bitmap = text_coverage(s, prop, angle, dpi=self.dpi, antialiased=gc.get_antialiased(), mtext=mtext)  # fmt: skip
            with _lock:
                _cache[key] = bitmap
                while len(_cache) > MAX_CACHED_TEXTS:
                    _cache.popitem(last=False)
        coverage, left, bottom = bitmap
        if coverage.size:
            # y is downwards, and draw_text_image places the bitmap's bottom-left corner
            self._renderer.draw_text_image(coverage, round(x) + left, round(y) + bottom, 0, gc)


def text_coverage(s: str, prop, angle: float, *, dpi: float, antialiased: bool = True, mtext=None):
    """A text's coverage bitmap as Agg draws it with its origin on a whole pixel.

    Parameters
    ----------
    s : str
        The text (one line, no mathtext).
    prop : matplotlib.font_manager.FontProperties
    angle : float
        Degrees, anticlockwise.
    dpi : float
    antialiased : bool
    mtext : matplotlib.text.Text, optional
        The text artist (its font features and language, where matplotlib has them).

    Returns
    -------
    coverage : ndarray of uint8, shape (rows, columns)
        The text's opacity (0–255) over its bounding box of pixels; empty for a blank text.
    left, bottom : int
        The box's left column and the row just below it (rows counted downwards), relative
        to the text's origin.
    """
    # a box the text fits in, from its length: measuring it would lay it out once more
    em = prop.get_size_in_points() * dpi / 72.0
    width, height = 1.2 * em * len(s), 2.0 * em
    pad = math.ceil(em) + 4  # overhangs
    for margin in (pad, pad + math.ceil(width + height)):
        # the box around the origin the text may reach, rotated (y up in the text's frame)
        cos, sin = math.cos(math.radians(angle)), math.sin(math.radians(angle))
        corners = [(-margin, -height - margin), (width + margin, -height - margin),
                   (-margin, height + margin), (width + margin, height + margin)]  # fmt: skip
        across = [u * cos - v * sin for u, v in corners]
        down = [-(u * sin + v * cos) for u, v in corners]
        x0, y0 = math.floor(min(across)), math.floor(min(down))
        columns, rows = math.ceil(max(across)) - x0 + 1, math.ceil(max(down)) - y0 + 1
        offscreen = RendererAgg(columns, rows, dpi)
        gc = offscreen.new_gc()
        gc.set_foreground("black")
        gc.set_antialiased(antialiased)
        # drawn in opaque black on a transparent canvas: the alpha channel is the coverage
        RendererAgg.draw_text(offscreen, gc, float(-x0), float(-y0), s, prop, angle, False, mtext)
        gc.restore()
        alpha = np.asarray(offscreen.buffer_rgba())[..., 3]
        used_rows = np.flatnonzero(alpha.any(axis=1))
        used_columns = np.flatnonzero(alpha.any(axis=0))
        if not len(used_rows):
            return np.zeros((0, 0), np.uint8), 0, 0
        touches_edge = (
            used_rows[0] == 0 or used_columns[0] == 0
            or used_rows[-1] == rows - 1 or used_columns[-1] == columns - 1
        )  # fmt: skip
        if not touches_edge:
            break
    r0, r1 = used_rows[0], used_rows[-1] + 1
    c0, c1 = used_columns[0], used_columns[-1] + 1
    return np.ascontiguousarray(alpha[r0:r1, c0:c1]), int(c0 + x0), int(r1 + y0)


class CachedTextCanvas(FigureCanvasAgg):
    """A :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` whose renderer caches texts.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> fig = Figure(figsize=(2, 1), dpi=100)
    >>> canvas = CachedTextCanvas(fig)
    >>> _ = fig.text(0.1, 0.5, "touch-down")
    >>> canvas.draw()
    >>> type(canvas.get_renderer()).__name__
    'CachedTextRenderer'
    """

    def get_renderer(self):
        """The canvas's :class:`CachedTextRenderer`, made again only when size or dpi change.

        Returns
        -------
        CachedTextRenderer
        """
        w, h = self.get_width_height(physical=True)
        key = w, h, self.figure.dpi
        if self._lastKey != key or not isinstance(getattr(self, "renderer", None), CachedTextRenderer):  # fmt: skip
            self.renderer = CachedTextRenderer(w, h, self.figure.dpi)
            self._lastKey = key
        return self.renderer


def png_bytes(canvas, *, compress_level: int = 3) -> bytes:
    """The canvas's figure drawn and encoded as a PNG file (RGB when opaque, else RGBA).

    Every row is stored unfiltered (PNG filter type 0) and deflated at ``compress_level``;
    the resolution is recorded (``pHYs``) as the figure's dpi, the software as matplotlib
    records it.

    Parameters
    ----------
    canvas : matplotlib.backends.backend_agg.FigureCanvasAgg
    compress_level : int
        zlib's level, 0 (none) to 9 (smallest, slowest).

    Returns
    -------
    bytes
        The PNG file.
    """
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    opaque = bool(rgba[..., 3].min() == 255)
    pixels = rgba[..., :3] if opaque else rgba
    height, width, channels = pixels.shape
    rows = np.zeros((height, 1 + width * channels), np.uint8)  # each row: filter type 0, pixels
    rows[:, 1:] = pixels.reshape(height, width * channels)
    per_metre = round(canvas.figure.dpi / 0.0254)
    software = f"Matplotlib version{mpl.__version__}, https://matplotlib.org/"

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))  # fmt: skip

    return b"".join([
        b"\x89PNG\r\n\x1a\n",
        chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2 if opaque else 6, 0, 0, 0)),
        chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
        chunk(b"tEXt", b"Software\0" + software.encode("latin-1")),
        chunk(b"IDAT", zlib.compress(rows, compress_level)),
        chunk(b"IEND", b""),
    ])  # fmt: skip
