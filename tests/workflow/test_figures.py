"""Check figures: every line in a legend, nothing over the data or cut off, continuous angles."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_rgba
from matplotlib.transforms import Bbox

from pipeline.workflow import figures

GRAVITY = 9.81


def _trial(*, alpha_wraps: bool = False):
    """A two-stance trial's row, steps and series, laid out as ``process`` writes them."""
    t = np.arange(0.0, 0.34, 0.001)
    mass = 0.2
    stances = [(1, 0.05, 0.17, "left"), (2, 0.178, 0.298, "right")]
    series = {"time_s": t}
    for plate, td, to, _ in stances:
        phase = np.clip((t - td) / (to - td), 0, 1)
        bump = np.sin(np.pi * phase) * ((t >= td) & (t <= to))
        series[f"force_p{plate}_y_n"] = 1.6 * mass * GRAVITY * bump
        series[f"force_p{plate}_x_n"] = -0.35 * mass * GRAVITY * np.sin(2 * np.pi * phase) * bump
        series[f"leg_length_p{plate}_m"] = 0.066 - 0.016 * bump
    series["com_kinematic_y_m"] = 0.051 + 0.0025 * np.cos(2 * np.pi * t / 0.12)
    series["com_fused_y_m"] = series["com_kinematic_y_m"] + 1e-5 * np.sin(40 * t)
    series["com_kinematic_x_m"] = 0.6 * t
    series["com_fused_x_m"] = 0.6 * t + 1e-4 * np.sin(60 * t)
    series["in_com_window"] = (t > 0.07) & (t < 0.29)
    before = t - stances[1][1]
    series["phi_deg"] = 67.0 + 100.0 * np.minimum(before, 0)
    series["phi_leg_deg"] = 60.0 + 80.0 * np.minimum(before, 0)
    # a lab frame in which the swing leg points backwards: its angle passes ±180°
    alpha = 170.0 - 300.0 * before if alpha_wraps else 40.0 + 100.0 * before
    series["alpha_leg_r_deg"] = (alpha + 180.0) % 360.0 - 180.0
    series["alpha_leg_l_deg"] = series["alpha_leg_r_deg"]
    steps = pd.DataFrame(
        {
            "step": [1, 2],
            "plate": [s[0] for s in stances],
            "touchdown_s": [s[1] for s in stances],
            "takeoff_s": [s[2] for s in stances],
            "leg": [s[3] for s in stances],
            "k_hat": [6.3, 6.3],
            "psi": [1.6, 1.6],
            "l0_m": [0.066, 0.066],
        }
    )
    trial = pd.Series(
        {
            "trial_id": "T1",
            "animal_id": "A",
            "body_mass_kg": mass,
            "accepted": True,
            "reject_reasons": "",
            "com_fused_kinematic_rms_m": 9e-5,
            "aperture_plateau_onset_s": 0.037,
            "phi0_deg": 67.0,
            "alpha0_deg": float(series["alpha_leg_r_deg"][np.searchsorted(t, 0.178)]),
        }
    )
    return trial, steps, pd.DataFrame(series)


@pytest.fixture
def check_figure():
    trial, steps, series = _trial()
    fig = figures.trial_check_figure(trial, steps, series, None, gravity_m_s2=GRAVITY)
    fig.canvas.draw()
    yield fig
    plt.close(fig)


def _with_fits_and_warnings():
    """The trial rejected, with warnings and diagnostics and a preferred fit of each stance."""
    trial, steps, series = _trial()
    trial = trial.copy()
    trial["accepted"] = False
    trial["reject_reasons"] = "phase shift Ep-Ek 61.2 deg > 45 deg"
    trial["warnings"] = "; ".join(f"plate {p}: force baseline drift above 0.01 N" for p in (1, 2) for _ in range(4))  # fmt: skip
    trial["diagnostic_warnings"] = "plate 1: CoP outside the plate for 3 ms (grf_point_along_m, 1 other)"  # fmt: skip
    fits, curves = [], []
    for row in steps.itertuples():
        for model, preferred in (("conservative", True), ("lengthening", False)):
            fits.append({"plate": row.plate, "model": model, "preferred": preferred, "k_hat": 6.3, "rms_grf_bw": 0.002})  # fmt: skip
        inside = (series["time_s"] >= row.touchdown_s + 0.01) & (series["time_s"] <= row.takeoff_s)
        window = series[inside]
        for model in ("conservative", "lengthening"):
            curves.append(pd.DataFrame({"plate": row.plate, "model": model, "time_s": window["time_s"],
                                        "fitted_y_n": 0.98 * window[f"force_p{row.plate}_y_n"],
                                        "fitted_x_n": 0.98 * window[f"force_p{row.plate}_x_n"]}))  # fmt: skip
    return trial, steps, series, pd.DataFrame(fits), pd.concat(curves, ignore_index=True)


def _style(artist):
    return (to_rgba(artist.get_color()), artist.get_linestyle(), artist.get_marker())


def _data_axes(fig):
    return [ax for ax in fig.axes if ax.axison and ax.lines]


def test_every_line_style_drawn_is_in_a_legend(check_figure):
    legend_styles = {
        _style(handle)
        for legend in figures.check_figure_legends(check_figure)
        for handle in legend.legend_handles
        if hasattr(handle, "get_linestyle") and hasattr(handle, "get_marker")
    }
    drawn = {
        _style(line)
        for ax in _data_axes(check_figure)
        for line in ax.lines
        # the y = 0 reference line of the force panel is not data
        if not (
            np.all(np.asarray(line.get_ydata(), dtype=float) == 0) and line.get_color() == "grey"
        )
    }
    assert drawn - legend_styles == set()
    # the twin axis's fused − kinematic line, missing from the legend before, is there
    texts = [
        t.get_text() for legend in figures.check_figure_legends(check_figure) for t in legend.texts
    ]
    assert any("fused − kinematic" in t for t in texts)
    assert any(t == "touch-down" for t in texts) and any(t == "take-off" for t in texts)


def test_no_legend_covers_a_data_point(check_figure):
    renderer = check_figure.canvas.get_renderer()
    legends = figures.check_figure_legends(check_figure)
    assert len(legends) == len(figures.CHECK_PANELS)
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in _data_axes(check_figure):
            assert not box.overlaps(ax.get_window_extent(renderer))
            for line in ax.lines:
                xy = line.get_transform().transform(np.asarray(line.get_xydata(), dtype=float))
                xy = xy[np.isfinite(xy).all(axis=1)]
                inside = (
                    (xy[:, 0] > box.x0)
                    & (xy[:, 0] < box.x1)
                    & (xy[:, 1] > box.y0)
                    & (xy[:, 1] < box.y1)
                )
                assert not inside.any(), line.get_label()


def test_angle_crossing_180_degrees_is_drawn_continuous_and_ends_at_its_td_value():
    trial, steps, series = _trial(alpha_wraps=True)
    raw = series["alpha_leg_r_deg"].to_numpy()
    assert np.abs(np.diff(raw)).max() > 300  # the stored angle jumps at ±180°
    fig = figures.trial_check_figure(trial, steps, series, None, gravity_m_s2=GRAVITY)
    (ax,) = [a for a in fig.axes if a.get_title().startswith("Angles before TD")]
    (line,) = [ln for ln in ax.lines if ln.get_label() == "swing-leg orientation αleg"]
    y = np.asarray(line.get_ydata(), dtype=float)
    plt.close(fig)
    assert np.abs(np.diff(y)).max() < 1.0  # 0.3° per ms
    assert y[-1] == pytest.approx(raw[np.searchsorted(series["time_s"], 0.178)])
    assert y.max() > 180.0  # continuous through the wrap, not folded back to -180°


@pytest.mark.parametrize("variant", ["accepted", "rejected, with warnings and fits"])
def test_no_text_legend_or_panel_overlaps_another_or_leaves_the_figure(variant):
    if variant == "accepted":
        trial, steps, series = _trial()
        layers = {}
    else:
        trial, steps, series, fits, curves = _with_fits_and_warnings()
        layers = {"fits": fits, "fit_curves": curves}
    fig = figures.trial_check_figure(trial, steps, series, None, gravity_m_s2=GRAVITY, **layers)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    # each panel with its twin, tick labels, axis labels and title; each legend; the titles
    panels = {}
    for ax in fig.axes:  # a twin has its axes' position
        panels.setdefault(tuple(ax.get_position().bounds), []).append(ax.get_tightbbox(renderer))
    boxes = {f"panel at {k}": Bbox.union(v) for k, v in panels.items()}
    assert len(boxes) == len(figures.CHECK_PANELS)
    for i, legend in enumerate(figures.check_figure_legends(fig)):
        boxes[f"legend {i}"] = legend.get_window_extent(renderer)
    boxes["figure title"] = fig._suptitle.get_window_extent(renderer)
    if variant != "accepted":
        boxes["warnings"] = fig._supxlabel.get_window_extent(renderer)
        assert fig._supxlabel.get_text().count("\n") >= 1  # wrapped onto more lines
    for name, box in boxes.items():
        assert page.x0 <= box.x0 and box.x1 <= page.x1, name
        assert page.y0 <= box.y0 and box.y1 <= page.y1, name
    names = list(boxes)
    for i, first in enumerate(names):
        for second in names[i + 1 :]:
            assert not boxes[first].overlaps(boxes[second]), (first, second)


def test_the_png_is_the_figure_drawn_from_the_same_tables(tmp_path):
    trial, steps, series, fits, curves = _with_fits_and_warnings()
    layers = {"fits": fits, "fit_curves": curves}
    written = figures.trial_check_figure(trial, steps, series, tmp_path / "t.png", gravity_m_s2=GRAVITY, **layers)  # fmt: skip
    drawn = figures.check_figure_png(trial, steps, series, gravity_m_s2=GRAVITY, **layers)
    assert written.read_bytes() == drawn


def test_unwrapped_degrees_keeps_gaps_and_the_last_value():
    values = np.array([175.0, np.nan, -178.0, -170.0])
    out = figures.unwrapped_degrees(values)
    np.testing.assert_allclose(out, [-185.0, np.nan, -178.0, -170.0])
    assert figures.unwrapped_degrees([np.nan, np.nan]).tolist() != [0.0, 0.0]


def test_check_figure_is_written_as_png(tmp_path):
    trial, steps, series = _trial()
    path = figures.trial_check_figure(
        trial, steps, series, tmp_path / "t.png", gravity_m_s2=GRAVITY
    )
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000


def test_a_figure_drawn_after_other_trials_is_the_one_drawn_on_a_new_figure():
    accepted = _trial()
    trial, steps, series, fits, curves = _with_fits_and_warnings()
    trial["body_mass_kg"] *= 2  # half the forces in body weights: other limits on every axis
    series = series.assign(com_kinematic_y_m=series["com_kinematic_y_m"] - 0.01)
    rejected = (trial, steps, series, fits, curves)
    trial, steps, series = _trial(alpha_wraps=True)
    without_steps = (trial, steps.iloc[0:0], series)  # nothing on two panels
    cases = [
        (accepted, {}),
        (rejected[:3], {"fits": rejected[3], "fit_curves": rejected[4]}),
        (without_steps, {}),
    ]
    fresh = [
        figures.check_figure_png(*c, gravity_m_s2=GRAVITY, reuse=False, **layers)
        for c, layers in cases
    ]
    assert len(set(fresh)) == len(cases)
    # each after every other, on this thread's reused figure
    for order in ([0, 1, 2, 0], [2, 1, 0, 2, 1]):
        for i in order:
            c, layers = cases[i]
            assert figures.check_figure_png(*c, gravity_m_s2=GRAVITY, **layers) == fresh[i], i


def test_a_figure_that_failed_half_drawn_leaves_nothing_on_the_next():
    trial, steps, series = _trial()
    fresh = figures.check_figure_png(trial, steps, series, gravity_m_s2=GRAVITY, reuse=False)
    broken = series.drop(columns=["com_fused_x_m"])  # fails in the third panel
    with pytest.raises(KeyError):
        figures.check_figure_png(trial, steps, broken, gravity_m_s2=GRAVITY)
    assert figures.check_figure_png(trial, steps, series, gravity_m_s2=GRAVITY) == fresh


def test_a_pooled_batch_draws_its_check_figures_in_the_worker_processes(tmp_path, monkeypatch):
    from pipeline.settings import load_settings
    from pipeline.workflow.batch import process_trials

    examples = Path(__file__).resolve().parents[2] / "examples" / "trials"
    trial_dirs = sorted(p.parent for p in examples.glob("*/trial.json"))[:2]
    settings = load_settings()

    def not_here(*args, **kwargs):
        raise AssertionError("a check figure was drawn in the main process")

    # the workers (forkserver) import their own figures module: only this process's fails
    monkeypatch.setattr(figures, "_draw_on", not_here)
    processed = process_trials(trial_dirs, settings=settings, backend="pool", workers=2, progress=False, check_figures=True)  # fmt: skip
    assert len(trial_dirs) == 2
    assert set(processed.check_figures) == set(processed.trials["trial_id"])
    written = figures.write_figures(processed, tmp_path, gravity_m_s2=float(settings["com"]["gravity_m_s2"]))  # fmt: skip
    pngs = [p for p in written if p.parent.name == "trials"]
    assert len(pngs) == 2
    for png in pngs:
        assert png.read_bytes() == processed.check_figures[png.stem]


def _columns_of(x, columns):
    return np.minimum(((x - x[0]) * (columns / (x[-1] - x[0]))).astype(int), columns - 1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_column_extremes_keep_each_pixel_columns_first_last_lowest_and_highest_sample(seed):
    rng = np.random.default_rng(seed)
    n, columns = 20_000, 300
    t = np.cumsum(rng.uniform(0.5, 1.5, n)) * 1e-3  # increasing, unevenly sampled
    y = np.cumsum(rng.normal(size=n))
    y[rng.integers(0, n, 5)] += 80.0  # spikes one sample wide
    y[rng.integers(0, n, 40)] = np.nan
    kept = figures.column_extremes(t, y, columns)
    assert np.all(np.diff(kept) > 0) and len(kept) <= 4 * columns + 40
    assert np.isnan(y[kept]).sum() == np.isnan(y).sum()  # every gap stays
    column, kept_column = _columns_of(t, columns), _columns_of(t, columns)[kept]
    for c in range(columns):
        everything, mine = y[column == c], y[kept][kept_column == c]
        assert np.nanmin(mine) == np.nanmin(everything) and np.nanmax(mine) == np.nanmax(everything)  # fmt: skip
        finite = np.flatnonzero((column == c) & np.isfinite(y))
        assert finite[0] in kept and finite[-1] in kept  # the joins to the columns beside


def test_a_series_of_few_samples_a_column_is_plotted_whole():
    t = np.linspace(0.0, 0.34, 341)
    assert figures.column_extremes(t, np.sin(t), 100).tolist() == list(range(341))


def test_a_long_trial_is_plotted_with_its_peaks_and_a_few_samples_a_pixel():
    trial, steps, series = _trial()
    step_s = 1e-4  # ten times as many samples: a 10 kHz series, or a trial ten times as long
    fine_t = np.arange(0.0, 0.34, step_s)
    fine = pd.DataFrame({c: np.interp(fine_t, series["time_s"], series[c].astype(float)) for c in series})  # fmt: skip
    fine["in_com_window"] = fine["in_com_window"] > 0.5
    fine["time_s"] = fine_t
    fine.loc[1234, "force_p1_y_n"] = 9.0  # a one-sample spike: kept
    fig = figures.trial_check_figure(trial, steps, fine, None, gravity_m_s2=GRAVITY)
    (ax,) = [a for a in fig.axes if a.get_title() == "Ground reaction forces"]
    (line,) = [ln for ln in ax.lines if ln.get_label() == "plate 1 vertical"]
    weight = trial["body_mass_kg"] * GRAVITY
    assert len(line.get_xdata()) <= 4 * ax.bbox.width < len(fine)
    assert np.max(line.get_ydata()) == pytest.approx(9.0 / weight)
    assert np.min(line.get_ydata()) == pytest.approx(fine["force_p1_y_n"].min() / weight)
