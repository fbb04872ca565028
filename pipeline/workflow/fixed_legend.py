"""A legend laid out once, where it is made: the check figures' legends below their panels.

A :class:`matplotlib.legend.Legend` packs its entries into a tree of offset boxes and lays
the tree out again, measuring each text several times, on every draw: a fifth of a check
figure's cost. :class:`FixedLegend` places its handles and labels once, when it is made
(from the labels' widths, as a legend would place them), and then draws them as they are.
It hangs from a point of the figure, centred in a given width, rows of a given height,
filled column by column as a legend's are.
"""

from __future__ import annotations

import matplotlib.artist as martist
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.text import Text
from matplotlib.transforms import Bbox

# matplotlib's legend metrics (its rcParams' defaults), in font sizes
HANDLE_LENGTH, HANDLE_HEIGHT, HANDLE_TEXT_PAD, COLUMN_SPACING = 2.0, 0.7, 0.8, 2.0


class FixedLegend(martist.Artist):
    """Legend entries (a handle in the style of each artist, and its label) at fixed places.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure it is drawn on, on an Agg canvas (add it with ``figure.add_artist``).
    handles : list of Line2D or Patch
        The artists whose styles the entries show.
    labels : list of str
    top_left : (float, float)
        The top-left corner of the strip the legend hangs in (figure fractions).
    width : float
        The strip's width (figure fraction); the entries are centred in it.
    row_height_in : float
        The height of a row (inches): ``rows * row_height_in`` is the legend's height.
    ncol : int
        Columns, filled one after another (``ceil(n / ncol)`` entries each).
    fontsize : float
        Points.

    Attributes
    ----------
    legend_handles : list of Line2D or Rectangle
        The handles drawn, one per entry, in the order of ``handles``.
    texts : list of matplotlib.text.Text
        The labels drawn.
    """

    #: Drawn above the panel's artists, as a matplotlib Legend is.
    zorder = 5

    def __init__(self, figure, handles, labels, *, top_left, width, row_height_in, ncol=2, fontsize=7.0):  # fmt: skip
        super().__init__()
        self.set_figure(figure)
        self.legend_handles, self.texts = [], []
        if not handles:
            return
        width_in, height_in = figure.get_size_inches()
        em_in = fontsize / 72.0
        rows = -(-len(handles) // ncol)
        columns = [list(range(i, min(i + rows, len(handles)))) for i in range(0, len(handles), rows)]  # fmt: skip
        texts = [Text(0, 0, label, fontsize=fontsize, va="center", ha="left") for label in labels]
        renderer = figure.canvas.get_renderer()
        for text in texts:
            text.set_figure(figure)
        # each column as wide as its widest label, after its handle
        text_in = [t.get_window_extent(renderer).width / figure.dpi for t in texts]
        handle_in = (HANDLE_LENGTH + HANDLE_TEXT_PAD) * em_in
        column_in = [handle_in + max(text_in[i] for i in column) for column in columns]
        total_in = sum(column_in) + COLUMN_SPACING * em_in * (len(columns) - 1)
        left_in = top_left[0] * width_in + max(0.0, (width * width_in - total_in) / 2)
        top_in = top_left[1] * height_in
        inches = figure.dpi_scale_trans
        for column, column_width_in in zip(columns, column_in, strict=True):
            for row, i in enumerate(column):  # the entries in order, column after column
                y_in = top_in - (row + 0.5) * row_height_in
                handle = _handle(handles[i], left_in, y_in, HANDLE_LENGTH * em_in, HANDLE_HEIGHT * em_in)  # fmt: skip
                texts[i].set_position((left_in + handle_in, y_in))
                for artist in (handle, texts[i]):
                    artist.set_figure(figure)
                    artist.set_transform(inches)
                    artist.set_clip_box(None)
                    artist.set_clip_path(None)
                self.legend_handles.append(handle)
                self.texts.append(texts[i])
            left_in += column_width_in + COLUMN_SPACING * em_in

    def get_children(self):
        """The legend's handles and texts, in drawing order.

        Returns
        -------
        list of matplotlib.artist.Artist
        """
        return [*self.legend_handles, *self.texts]

    @martist.allow_rasterization
    def draw(self, renderer):
        """Draw the handles and texts where they were laid out, with no layout of its own.

        Parameters
        ----------
        renderer : matplotlib.backend_bases.RendererBase
        """
        if not self.get_visible():
            return
        for artist in self.get_children():
            artist.draw(renderer)
        self.stale = False

    def get_window_extent(self, renderer=None):
        """The box of every handle and label (display pixels)."""
        if renderer is None:
            renderer = self.get_figure(root=True).canvas.get_renderer()
        boxes = [artist.get_window_extent(renderer) for artist in self.get_children()]
        return Bbox.union(boxes) if boxes else Bbox.null()


def _handle(artist, left_in, y_in, length_in, height_in):
    """A handle in ``artist``'s style, centred on ``y_in`` (inches from the figure's bottom)."""
    if isinstance(artist, Line2D):
        handle = Line2D([left_in, left_in + length_in / 2, left_in + length_in], [y_in] * 3)
        handle.update_from(artist)
        handle.set_markevery([1])  # one marker, in the middle (a legend's numpoints = 1)
        handle.set_drawstyle("default")
        return handle
    if isinstance(artist, Patch):
        handle = Rectangle((left_in, y_in - height_in / 2), length_in, height_in)
        handle.update_from(artist)
        return handle
    raise TypeError(f"a check figure's legend shows lines and patches, not {type(artist).__name__}")
