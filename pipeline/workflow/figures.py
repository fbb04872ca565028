"""Figures a technician checks by eye (PNG, readable without the paper).

- per trial (:func:`trial_check_figure`): both plates' forces with the detected
  touch-downs and take-offs; kinematic and fused CoM; virtual-leg length and the
  force–length loop of each stance (the paper's Fig. 2C); leg and aperture angles
  over the last 80 ms before the second touch-down with the detected plateau onset
  (Fig. 2B, 2D), unwrapped (:func:`unwrapped_degrees`). Each panel is drawn by one
  function (``draw_forces``, ``draw_com``, ``draw_force_length``, ``draw_angles``) on a
  :class:`Panel` whose legend, of every labelled line, sits in a strip below it, so
  that no legend covers data and a further layer is one more labelled call. A figure is
  drawn by a batch worker beside its trial (:func:`check_figure_png`), cheaply: the layout
  is computed from fixed margins (:func:`arrange_check_figure`), not by a layout engine;
  each worker draws its trials on one emptied figure, with the same bytes as on a new one;
  the legends are laid out once (:mod:`pipeline.workflow.fixed_legend`), and each distinct
  text is rasterized once per process and the PNG encoded without a filter search
  (:mod:`pipeline.workflow.figure_canvas`);
- per batch (:func:`grf_summary_figure`): vertical and fore–aft GRF normalized to
  stance duration, mean ± s.d. over every stance (Fig. 2A);
- with the stance fits, their layers (:mod:`pipeline.workflow.fit_figures`): the fitted GRF
  on each check figure's force panel, and ``grf_fitted.png``, measured vs fitted GRF.

Figures are drawn from the tables and per-trial series of :mod:`pipeline.workflow.process`
only, so they show exactly what the numbers were computed from.
"""

from __future__ import annotations

import os
import textwrap
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.fileio import atomic_path
from pipeline.workflow.fit_figures import draw_fitted_grf, fitted_grf_figure
from pipeline.workflow.outputs import ProcessResult, safe_name


def _pyplot():
    # matplotlib (heavy) loads only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, destination: Path) -> Path:
    with atomic_path(destination) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    _pyplot().close(fig)
    return Path(destination)


def _plates(series: pd.DataFrame) -> list[int]:
    return sorted(
        {
            int(c.split("_")[1][1:])
            for c in series.columns
            if c.startswith("force_p") and c.endswith("_y_n")
        }
    )


def unwrapped_degrees(angles_deg) -> np.ndarray:
    """Angles without the ±180° jumps of a wrapped angle (NaN-aware ``np.unwrap``).

    Finite samples are unwrapped in order (a gap of NaNs is bridged), keeping the last
    finite sample as it is: the curve ends at the value the tables report at touch-down,
    and the earlier samples are shifted by multiples of 360° to join it continuously.

    Parameters
    ----------
    angles_deg : array_like, shape (n,)
        Angles in degrees, possibly wrapped and with NaNs.

    Returns
    -------
    ndarray, shape (n,)
        The same angles, continuous, NaN where the input is.

    Examples
    --------
    >>> unwrapped_degrees([170.0, 179.0, -172.0, np.nan, -160.0]).round(1).tolist()
    [-190.0, -181.0, -172.0, nan, -160.0]
    """
    values = np.array(angles_deg, dtype=float)
    finite = np.isfinite(values)
    if finite.any():
        kept = values[finite]
        continuous = np.degrees(np.unwrap(np.radians(kept)))
        values[finite] = continuous + (kept[-1] - continuous[-1])
    return values


def column_extremes(x, y, columns: int) -> np.ndarray:
    """The samples of a series that draw it over ``columns`` pixel columns as all of them do.

    Each column's first, lowest, highest and last finite sample are kept (min/max
    decimation, "M4"), and every NaN (a gap stays a gap), in their order. The line's
    vertical extent in each column, so every peak, and its joins to the columns beside it
    are those of all the samples; what changes is the antialiased shading along the line's
    edges where it is dense (about 1 % of a panel's pixels, none of its shape).

    Parameters
    ----------
    x : array_like, shape (n,)
        Increasing (time, s), finite.
    y : array_like, shape (n,)
        The values, possibly with NaNs.
    columns : int
        The pixel columns ``x[0]`` to ``x[-1]`` spans at most.

    Returns
    -------
    ndarray of int, shape (m,)
        Indices into the series, increasing; every index when there are at most four
        samples a column.

    Examples
    --------
    >>> t = np.arange(12.0)
    >>> column_extremes(t, [0, 5, 1, 2, -3, 1, 1, 1, 9, 0, 0, 4], 2).tolist()
    [0, 1, 4, 5, 6, 8, 9, 11]
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) <= 4 * columns or not x[-1] > x[0]:
        return np.arange(len(x))
    column = np.minimum(((x - x[0]) * (columns / (x[-1] - x[0]))).astype(np.int64), columns - 1)
    finite = np.flatnonzero(np.isfinite(y))
    if not len(finite):
        return np.arange(len(x))
    in_column = column[finite]
    first = np.flatnonzero(np.r_[True, in_column[1:] != in_column[:-1]])  # x increasing
    last = np.r_[first[1:], len(finite)] - 1
    by_value = np.lexsort((y[finite], in_column))  # each column's samples, lowest first
    kept = (finite[first], finite[last], finite[by_value[first]], finite[by_value[last]])
    return np.unique(np.concatenate([*kept, np.flatnonzero(~np.isfinite(y))]))


def plot_series(ax, t, values, *args, **kwargs):
    """``ax.plot(t, values, ...)`` of a time series, with only its :func:`column_extremes`.

    The columns are the axes' width in pixels, which the series spans at most.
    """
    values = np.asarray(values, dtype=float)
    kept = column_extremes(t, values, max(1, int(ax.bbox.width)))
    return ax.plot(np.asarray(t)[kept], values[kept], *args, **kwargs)


@dataclass
class Panel:
    """One panel of a check figure: the axes drawn on, its twins, and its legend below it.

    Layers draw on ``ax`` (or on a twin made with :meth:`twinx`) and give every line
    a label; :meth:`legend` lists the labelled artists of the axes and its twins in a
    strip of the figure below the panel (placed by :func:`arrange_check_figure`), so no
    legend covers data.
    """

    ax: Any
    twins: list = field(default_factory=list)
    ncol: int = 2
    #: twins of an earlier trial, emptied and hidden, that :meth:`twinx` gives out again
    spare_twins: list = field(default_factory=list)

    def twinx(self):
        """A second y axis sharing ``ax``'s x axis, whose labelled lines join the legend."""
        if self.spare_twins:
            twin = self.spare_twins.pop()
            twin.set_visible(True)
        else:
            twin = self.ax.twinx()
        self.twins.append(twin)
        return twin

    def legend_entries(self) -> tuple[list, list[str]]:
        """The labelled artists of the axes and its twins, and their labels."""
        handles, labels = [], []
        for axes in (self.ax, *self.twins):
            h, lab = axes.get_legend_handles_labels()
            handles += h
            labels += lab
        return handles, labels

    def legend_rows(self) -> int:
        """The rows of the panel's legend (``ncol`` entries a row)."""
        return -(-len(self.legend_entries()[1]) // self.ncol)

    def legend(self, top_left: tuple[float, float], width: float, *, fontsize: float = 7):
        """Draw the legend of every labelled artist of the panel, hanging from ``top_left``.

        ``top_left`` and ``width`` are in figure fractions; the legend is a
        :class:`~pipeline.workflow.fixed_legend.FixedLegend` of rows ``_LEGEND_ROW_IN``
        high, centred in ``width``. None is returned when the panel has no labelled artist.
        """
        from pipeline.workflow.fixed_legend import FixedLegend

        handles, labels = self.legend_entries()
        if not handles:
            return None
        figure = self.ax.get_figure()
        legend = FixedLegend(
            figure, handles, labels, top_left=top_left, width=width,
            row_height_in=_LEGEND_ROW_IN, ncol=self.ncol, fontsize=fontsize,
        )  # fmt: skip
        return figure.add_artist(legend)


def check_figure_legends(fig) -> list:
    """The legends of a check figure (:class:`~pipeline.workflow.fixed_legend.FixedLegend`), panel by panel."""
    from pipeline.workflow.fixed_legend import FixedLegend

    return [artist for artist in fig.artists if isinstance(artist, FixedLegend)]


#: The panels of a trial's check figure, in reading order (row by row).
CHECK_PANELS = ("forces", "com", "force_length", "angles")

#: The check figure's size (inches) and resolution (dots per inch).
CHECK_FIGURE_SIZE_IN = (12.0, 9.5)
CHECK_FIGURE_DPI = 110

# The fixed margins of the check figure (inches). The figure's size, fonts and panels do not
# change from trial to trial, so neither do the room its titles, tick labels and axis labels
# need; only the legends' rows and the warnings' lines vary, and are counted before drawing.
# A layout engine would measure every text of the figure on every save instead (over a third
# of a figure's cost).
_LEFT_IN, _COLUMN_GAP_IN, _RIGHT_IN = 0.8, 0.95, 0.9  # y tick labels and labels (both sides)
_TOP_IN = 0.74  # the figure's title and the first row's panel titles
_BELOW_AXES_IN = 0.50  # x tick labels and the x label
_ROW_GAP_IN = 0.46  # the second row's panel titles
_LEGEND_ROW_IN, _LEGEND_PAD_IN = 0.15, 0.06  # one row of a 7 pt legend; space above it
_WARNING_LINE_IN, _BOTTOM_IN = 0.14, 0.12  # one line of the 8 pt warnings; the bottom margin
# Panel titles sit just above their axes: there are no tick labels above an axes to avoid, and
# placing a title automatically measures every tick label of its axes and twins on each save.
_TITLE_Y = 1.0
# zlib level 3 instead of 6: half the encoding time, a few per cent larger files
_PNG_COMPRESS_LEVEL = 3


def check_figure_layout(*, figsize=CHECK_FIGURE_SIZE_IN) -> tuple[Any, dict[str, Panel]]:
    """An empty check figure: a 2 × 2 grid of :class:`Panel`, placed by :func:`arrange_check_figure`.

    The figure has no layout engine: its rectangles are computed from fixed margins.
    """
    from matplotlib.figure import Figure

    from pipeline.workflow.figure_canvas import CachedTextCanvas

    # an Agg figure outside pyplot: nothing registers it, so nothing has to close it; its
    # texts recur from trial to trial, and are rasterized once per process
    fig = Figure(figsize=figsize, dpi=CHECK_FIGURE_DPI)
    CachedTextCanvas(fig)
    panels = {name: Panel(fig.add_axes((0.0, 0.0, 1.0, 1.0))) for name in CHECK_PANELS}
    arrange_check_figure(fig, panels)
    return fig, panels


# One empty check figure per thread (a Dask worker may run trials in threads), emptied and
# drawn again for each trial: building its axes and their ticks is a fifth of a figure's cost.
_reused = threading.local()


def _reused_check_figure() -> tuple[Any, dict[str, Panel]]:
    """This thread's check figure, emptied to what :func:`check_figure_layout` returns."""
    if getattr(_reused, "figure", None) is None:
        _reused.figure = check_figure_layout()
        return _reused.figure
    fig, panels = _reused.figure
    for legend in check_figure_legends(fig):
        legend.remove()
    fig.suptitle("")
    fig.supxlabel("")  # an empty text draws nothing: as without one
    for panel in panels.values():
        _empty_axes(panel.ax)
        for twin in panel.twins:
            _empty_axes(twin)
            twin.set_visible(False)  # drawn again only when a layer asks for it
        panel.spare_twins += panel.twins
        panel.twins = []
    arrange_check_figure(fig, panels)
    return fig, panels


def _empty_axes(ax) -> None:
    # as a new axes: no artists, colours from the first, limits autoscaled, no labels
    for artist in [*ax.lines, *ax.patches, *ax.collections, *ax.texts]:
        artist.remove()
    ax.set_prop_cycle(None)
    ax.relim()  # no data: the next layers' data alone set the limits
    ax.set_xlim(0.0, 1.0, auto=True)
    ax.set_ylim(0.0, 1.0, auto=True)
    ax.set_title("", y=_TITLE_Y)
    ax.set_xlabel("")
    ax.set_ylabel("")


def arrange_check_figure(fig, panels: dict[str, Panel], *, warning_lines: int = 0) -> dict:
    """Place the panels of a check figure, and the legend strips below them, in the figure.

    Each row of panels is as high as the figure leaves once the fixed margins, the row's
    legend strip (as many lines as its longer legend) and ``warning_lines`` lines of
    warnings at the bottom are taken off.

    Parameters
    ----------
    fig : matplotlib Figure
    panels : dict of Panel
        The figure's :data:`CHECK_PANELS`, row by row.
    warning_lines : int
        Lines of warnings under the figure (:func:`draw_warnings`).

    Returns
    -------
    dict
        Panel name → ``(left, top, width)`` of its legend strip (figure fractions).
    """
    width_in, height_in = fig.get_size_inches()
    names = list(CHECK_PANELS)
    rows = [names[0:2], names[2:4]]
    legend_in = [
        _LEGEND_PAD_IN + _LEGEND_ROW_IN * max(panels[n].legend_rows() for n in row) for row in rows
    ]
    warnings_in = warning_lines * _WARNING_LINE_IN + (0.08 if warning_lines else 0.0)
    fixed_in = _TOP_IN + 2 * _BELOW_AXES_IN + _ROW_GAP_IN + sum(legend_in) + warnings_in
    axes_height_in = (height_in - fixed_in - _BOTTOM_IN) / 2
    axes_width_in = (width_in - _LEFT_IN - _COLUMN_GAP_IN - _RIGHT_IN) / 2
    legends = {}
    top_in = height_in - _TOP_IN
    for row, legend_height_in in zip(rows, legend_in, strict=True):
        for column, name in enumerate(row):
            left_in = _LEFT_IN + column * (axes_width_in + _COLUMN_GAP_IN)
            bottom_in = top_in - axes_height_in
            panels[name].ax.set_position(
                (left_in / width_in, bottom_in / height_in,
                 axes_width_in / width_in, axes_height_in / height_in)
            )  # fmt: skip
            legend_top_in = bottom_in - _BELOW_AXES_IN - _LEGEND_PAD_IN
            legends[name] = (left_in / width_in, legend_top_in / height_in, axes_width_in / width_in)  # fmt: skip
        top_in = bottom_in - _BELOW_AXES_IN - legend_height_in - _ROW_GAP_IN
    return legends


def draw_forces(panel: Panel, steps: pd.DataFrame, series: pd.DataFrame, *, weight_n: float) -> None:  # fmt: skip
    """Both plates' vertical and fore–aft GRF (body weights) with touch-down and take-off lines."""
    ax = panel.ax
    t = series["time_s"].to_numpy()
    for plate in _plates(series):
        line = plot_series(ax, t, series[f"force_p{plate}_y_n"] / weight_n, label=f"plate {plate} vertical")[0]  # fmt: skip
        plot_series(
            ax,
            t,
            series[f"force_p{plate}_x_n"] / weight_n,
            "--",
            color=line.get_color(),
            label=f"plate {plate} fore–aft",
        )
    for i, row in enumerate(steps[["touchdown_s", "takeoff_s"]].itertuples()):
        ax.axvline(row.touchdown_s, color="green", lw=0.8, label="touch-down" if i == 0 else None)
        ax.axvline(row.takeoff_s, color="red", lw=0.8, label="take-off" if i == 0 else None)
    ax.axhline(0, color="grey", lw=0.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("GRF (body weights)")
    ax.set_title("Ground reaction forces", y=_TITLE_Y)


def draw_com(panel: Panel, trial: pd.Series, series: pd.DataFrame) -> None:
    """Kinematic and fused CoM height, the integration window, and fused − kinematic fore–aft."""
    ax = panel.ax
    t = series["time_s"].to_numpy()
    plot_series(ax, t, series["com_kinematic_y_m"] * 1e3, label="kinematic CoM height")
    plot_series(ax, t, series["com_fused_y_m"] * 1e3, label="fused CoM height (GRF + kinematics)")
    window = series["in_com_window"].to_numpy(dtype=bool)
    if window.any():
        ax.axvspan(t[window][0], t[window][-1], color="grey", alpha=0.15, label="integration window")  # fmt: skip
    twin = panel.twinx()
    plot_series(
        twin,
        t,
        (series["com_fused_x_m"] - series["com_kinematic_x_m"]) * 1e3,
        color="black",
        lw=0.8,
        label="fused − kinematic fore–aft (right axis)",
    )
    twin.set_ylabel("fused − kinematic, fore–aft (mm)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("CoM height (mm)")
    rms = 1e3 * float(trial["com_fused_kinematic_rms_m"])
    ax.set_title(f"Centre of mass (RMS fused–kinematic {rms:.2f} mm)", y=_TITLE_Y)


def draw_force_length(panel: Panel, steps: pd.DataFrame, series: pd.DataFrame, *, weight_n: float) -> None:  # fmt: skip
    """Each stance's |GRF| against virtual-leg length (the paper's Fig. 2C), rest lengths marked."""
    ax = panel.ax
    t = series["time_s"].to_numpy()
    columns = ["step", "plate", "touchdown_s", "takeoff_s", "k_hat", "psi", "l0_m"]
    for i, row in enumerate(steps[columns].itertuples()):  # only the columns drawn: cheaper
        inside = (t >= row.touchdown_s) & (t <= row.takeoff_s)
        length = series[f"leg_length_p{row.plate}_m"].to_numpy()[inside] * 1e3
        force = np.hypot(
            series[f"force_p{row.plate}_x_n"].to_numpy()[inside],
            series[f"force_p{row.plate}_y_n"].to_numpy()[inside],
        )
        ax.plot(
            length,
            force / weight_n,
            label=f"step {row.step} (plate {row.plate}): k̂ = {row.k_hat:.2f}, ψ = {row.psi:.2f}",
        )
        ax.plot([row.l0_m * 1e3], [0], "k|", ms=12, label="rest length l0" if i == 0 else None)
    ax.set_xlabel("virtual leg length CoM–CoP (mm)")
    ax.set_ylabel("|GRF| (body weights)")
    ax.set_title("Force–length loops", y=_TITLE_Y)


def draw_angles(panel: Panel, trial: pd.Series, steps: pd.DataFrame, series: pd.DataFrame) -> None:  # fmt: skip
    """Leg and aperture angles over the 80 ms before the second touch-down (Fig. 2B, 2D), unwrapped."""
    ax = panel.ax
    t = series["time_s"].to_numpy()
    second = steps.sort_values("touchdown_s").iloc[-1] if len(steps) else None
    if second is not None:
        before = (t >= second.touchdown_s - 0.080) & (t <= second.touchdown_s)
        time_to_td = (t[before] - second.touchdown_s) * 1e3
        suffix = "l" if second.leg == "left" else "r"
        curves = (
            ("phi_deg", "aperture between virtual legs φ"),
            ("phi_leg_deg", "aperture between legs φleg"),
            (f"alpha_leg_{suffix}_deg", "swing-leg orientation αleg"),
        )
        for column, label in curves:
            if column in series:
                ax.plot(time_to_td, unwrapped_degrees(series[column].to_numpy()[before]), label=label)  # fmt: skip
        onset = float(trial["aperture_plateau_onset_s"])
        if np.isfinite(onset):
            ax.axvline(
                -onset * 1e3,
                color="black",
                ls=":",
                label=f"aperture plateau from {onset * 1e3:.0f} ms before TD",
            )
    ax.set_xlabel("time before touch-down on the second plate (ms)")
    ax.set_ylabel("angle (°)")
    ax.set_title(
        f"Angles before TD: φ0 = {float(trial['phi0_deg']):.1f}°, α0 = {float(trial['alpha0_deg']):.1f}°",
        y=_TITLE_Y,
    )


def trial_check_figure(
    trial: pd.Series,
    steps: pd.DataFrame,
    series: pd.DataFrame,
    destination: str | os.PathLike | None,
    *,
    gravity_m_s2: float,
    fits: pd.DataFrame | None = None,
    fit_curves: pd.DataFrame | None = None,
):
    """One trial's check figure (four panels, each with its legend below it), as PNG.

    The panels are drawn by one function each (:func:`draw_forces`, :func:`draw_com`,
    :func:`draw_force_length`, :func:`draw_angles`) on the :class:`Panel` objects of
    :func:`check_figure_layout`; every labelled line appears in its panel's legend.

    Parameters
    ----------
    trial : Series
        The trial's row of ``trials.csv``.
    steps : DataFrame
        The trial's rows of ``steps.csv``.
    series : DataFrame
        The trial's per-sample series (``series/<trial_id>.parquet``).
    destination : path-like or None
        The PNG to write (atomically); None returns the figure instead (for tests and
        notebooks; it is not registered with pyplot, so nothing has to close it).
    gravity_m_s2 : float
        For the body weight (the settings' ``[com] gravity_m_s2``).
    fits, fit_curves : DataFrame, optional
        The trial's rows of ``fits.csv`` and its ``fits/<trial_id>.parquet``: the preferred
        fits drawn over the forces (:func:`pipeline.workflow.fit_figures.draw_fitted_grf`).

    Returns
    -------
    pathlib.Path or matplotlib.figure.Figure
        The PNG written, or the figure when ``destination`` is None.
    """
    fig = _draw_check_figure(
        trial, steps, series, gravity_m_s2=gravity_m_s2, fits=fits, fit_curves=fit_curves,
        reuse=destination is not None,
    )  # fmt: skip
    if destination is None:
        return fig
    with atomic_path(Path(destination)) as tmp:
        tmp.write_bytes(_png_bytes(fig))
    return Path(destination)


def _draw_check_figure(trial, steps, series, *, gravity_m_s2, fits, fit_curves, reuse: bool):
    # reuse: on this thread's figure (emptied first), which the caller must not keep
    if not reuse:
        return _draw_on(check_figure_layout(), trial, steps, series, gravity_m_s2=gravity_m_s2, fits=fits, fit_curves=fit_curves)  # fmt: skip
    try:
        return _draw_on(_reused_check_figure(), trial, steps, series, gravity_m_s2=gravity_m_s2, fits=fits, fit_curves=fit_curves)  # fmt: skip
    except BaseException:
        _reused.figure = None  # half drawn: the next trial starts on a new figure
        raise


def _draw_on(figure, trial, steps, series, *, gravity_m_s2, fits, fit_curves):
    fig, panels = figure
    weight_n = float(trial["body_mass_kg"]) * gravity_m_s2
    status = "accepted" if bool(trial["accepted"]) else f"REJECTED: {trial['reject_reasons']}"
    fig.suptitle(f"trial {trial['trial_id']} (animal {trial['animal_id']}) — {status}", fontsize=11)
    draw_forces(panels["forces"], steps, series, weight_n=weight_n)
    draw_fitted_grf(panels["forces"].ax, fits, fit_curves, weight_n)
    draw_com(panels["com"], trial, series)
    draw_force_length(panels["force_length"], steps, series, weight_n=weight_n)
    draw_angles(panels["angles"], trial, steps, series)
    warnings_text = draw_warnings(fig, trial)
    legends = arrange_check_figure(fig, panels, warning_lines=warnings_text.count("\n") + 1 if warnings_text else 0)  # fmt: skip
    for name, panel in panels.items():
        left, top, width = legends[name]
        panel.legend((left, top), width)
    return fig


def _png_bytes(fig) -> bytes:
    from pipeline.workflow.figure_canvas import png_bytes

    return png_bytes(fig.canvas, compress_level=_PNG_COMPRESS_LEVEL)


def warning_text(trial: pd.Series) -> str:
    """The trial's warnings as they are printed under its check figure ("" without any)."""
    lines = []
    for column, label in (("diagnostic_warnings", "diagnostics"), ("warnings", "warnings")):
        text = trial.get(column, "")
        if isinstance(text, str) and text.strip():
            lines.append(f"{label}: {text}")
    return "\n".join(textwrap.fill(line, width=180) for line in lines)


def draw_warnings(fig, trial: pd.Series) -> str:
    """The trial's warnings, diagnostics beyond their thresholds first, under the figure in red.

    Nothing is drawn for a trial without warnings. Returns the text drawn (:func:`warning_text`).
    """
    wrapped = warning_text(trial)
    if wrapped:
        fig.supxlabel(wrapped, color="firebrick", fontsize=8, ha="center", va="bottom", y=_BOTTOM_IN / fig.get_size_inches()[1])  # fmt: skip
    return wrapped


def normalized_stance_forces(
    steps: pd.DataFrame,
    series_by_trial: dict[str, pd.DataFrame],
    trials: pd.DataFrame,
    *,
    gravity_m_s2: float,
    n_points: int = 101,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every stance's vertical and fore–aft GRF (body weights) resampled to 0–100 % of stance.

    Returns
    -------
    stance_percent : ndarray, shape (n_points,)
    vertical, fore_aft : ndarray, shape (n_stances, n_points)
    """
    percent = np.linspace(0.0, 100.0, n_points)
    masses = trials.set_index("trial_id")["body_mass_kg"]
    vertical, fore_aft = [], []
    for row in steps.itertuples():
        series = series_by_trial.get(row.trial_id)
        if series is None or not np.isfinite(row.touchdown_s) or not np.isfinite(row.takeoff_s):
            continue
        t = series["time_s"].to_numpy()
        inside = (t >= row.touchdown_s) & (t <= row.takeoff_s)
        if inside.sum() < 3:
            continue
        weight = float(masses.loc[row.trial_id]) * gravity_m_s2
        stance = (t[inside] - row.touchdown_s) / (row.takeoff_s - row.touchdown_s) * 100.0
        vertical.append(
            np.interp(
                percent, stance, series[f"force_p{row.plate}_y_n"].to_numpy()[inside] / weight
            )
        )
        fore_aft.append(
            np.interp(
                percent, stance, series[f"force_p{row.plate}_x_n"].to_numpy()[inside] / weight
            )
        )
    return (
        percent,
        np.array(vertical).reshape(-1, n_points),
        np.array(fore_aft).reshape(-1, n_points),
    )


def grf_summary_figure(
    steps: pd.DataFrame,
    series_by_trial: dict[str, pd.DataFrame],
    trials: pd.DataFrame,
    destination: str | os.PathLike,
    *,
    gravity_m_s2: float,
) -> Path:
    """Fig. 2A: GRF normalized to stance, mean ± s.d. over all stances (PNG)."""
    plt = _pyplot()
    percent, vertical, fore_aft = normalized_stance_forces(
        steps, series_by_trial, trials, gravity_m_s2=gravity_m_s2
    )
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, values, name in ((axes[0], vertical, "vertical"), (axes[1], fore_aft, "fore–aft")):
        if len(values):
            mean, sd = values.mean(axis=0), values.std(axis=0)
            ax.plot(
                percent, mean, color="firebrick", lw=2, label=f"mean (n = {len(values)} stances)"
            )
            ax.plot(percent, mean + sd, color="grey", lw=1, label="± 1 s.d.")
            ax.plot(percent, mean - sd, color="grey", lw=1)
        ax.axhline(0, color="black", lw=0.5)
        ax.set_xlabel("stance (%)")
        ax.set_ylabel(f"{name} GRF (body weights)")
        ax.set_title(f"{name.capitalize()} ground reaction force")
        ax.legend(fontsize=8)
    return _save(fig, Path(destination))


def check_figure_png(
    trial: pd.Series,
    steps: pd.DataFrame,
    series: pd.DataFrame,
    *,
    gravity_m_s2: float,
    fits: pd.DataFrame | None = None,
    fit_curves: pd.DataFrame | None = None,
    reuse: bool = True,
) -> bytes:
    """:func:`trial_check_figure` as PNG bytes, for a batch worker to draw beside its trial.

    Parameters
    ----------
    trial, steps, series, gravity_m_s2, fits, fit_curves
        As :func:`trial_check_figure`.
    reuse : bool
        Draw on this thread's check figure of the trial before, emptied (the default, as
        :func:`trial_check_figure` does when it writes a file), or on a new one. The bytes
        are the same.

    Returns
    -------
    bytes
        The PNG file :func:`trial_check_figure` writes.
    """
    figure = _draw_check_figure(
        trial, steps, series, gravity_m_s2=gravity_m_s2, fits=fits, fit_curves=fit_curves,
        reuse=reuse,
    )  # fmt: skip
    return _png_bytes(figure)


def _trial_fits(processed: ProcessResult, trial_id: str) -> dict:
    if processed.fits is None:
        return {}
    return {
        "fits": processed.fits[processed.fits["trial_id"] == trial_id],
        "fit_curves": (processed.fit_series or {}).get(trial_id),
    }


def write_figures(
    processed: ProcessResult,
    fig_dir: str | os.PathLike,
    *,
    gravity_m_s2: float,
    check_figures: bool = True,
) -> list[Path]:
    """The batch figure, and one check figure per processed trial when asked.

    Parameters
    ----------
    processed : pipeline.workflow.outputs.ProcessResult
    fig_dir : path-like
        Folder of the figures (``trials/<trial_id>.png`` for the per-trial ones).
    gravity_m_s2 : float
        For the body weights (the settings' ``[com] gravity_m_s2``, as in the tables).
    check_figures : bool
        Also one check figure per trial (written from ``processed.check_figures`` where the
        batch's workers drew it already).
    """
    fig_dir = Path(fig_dir)
    written = []
    if len(processed.steps):
        written.append(
            grf_summary_figure(
                processed.steps,
                processed.series,
                processed.trials,
                fig_dir / "grf_normalized.png",
                gravity_m_s2=gravity_m_s2,
            )
        )
    if processed.fits is not None and len(processed.fits):
        written.append(
            fitted_grf_figure(
                processed.steps,
                processed.series,
                processed.trials,
                processed.fits,
                processed.fit_series or {},
                fig_dir / "grf_fitted.png",
                gravity_m_s2=gravity_m_s2,
            )
        )
    if check_figures:
        for trial in processed.trials.itertuples(index=False):
            row = pd.Series(trial._asdict())
            destination = fig_dir / "trials" / f"{safe_name(row['trial_id'])}.png"
            drawn = processed.check_figures.get(row["trial_id"])
            if drawn is not None:  # drawn by the batch's worker beside its trial
                with atomic_path(destination) as tmp:
                    tmp.write_bytes(drawn)
                written.append(destination)
                continue
            steps = processed.steps[processed.steps["trial_id"] == row["trial_id"]]
            series = processed.series[row["trial_id"]]
            written.append(
                trial_check_figure(
                    row,
                    steps,
                    series,
                    destination,
                    gravity_m_s2=gravity_m_s2,
                    **_trial_fits(processed, row["trial_id"]),
                )
            )
    return written
