"""Gap filling by cubic spline, flags and reports."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.physics.xray.gaps import fill_gaps, find_gaps


def test_short_gap_filled_exactly_for_a_cubic_long_gap_and_edges_reported():
    t = np.arange(60.0)
    truth = np.stack([0.001 * t**3 - t, 2 * t**2, 5 + 0 * t], axis=1)
    values = truth.copy()
    values[0:2] = np.nan  # edge
    values[10:13] = np.nan  # 3 frames: filled
    values[20:35] = np.nan  # 15 frames: too long
    values[58:] = np.nan  # edge
    values[40, 1] = np.nan  # one component missing counts as missing
    filled, flag, report = fill_gaps(values, max_gap_frames=10, frames=np.arange(101, 161))
    np.testing.assert_allclose(filled[10:13], truth[10:13], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(filled[40], truth[40], rtol=1e-9)
    assert flag.nonzero()[0].tolist() == [10, 11, 12, 40]
    assert (
        np.isnan(filled[20:35]).all() and np.isnan(filled[:2]).all() and np.isnan(filled[58:]).all()
    )
    assert report.filled == [[111, 113], [141, 141]]
    assert report.unfilled == [[121, 135]]
    assert report.edges == [[101, 102], [159, 160]]


def test_gap_of_exactly_max_length_is_filled_one_more_is_not():
    x = np.sin(np.arange(40) / 5.0)
    a = x.copy()
    a[10:15] = np.nan
    b = x.copy()
    b[10:16] = np.nan
    assert fill_gaps(a, max_gap_frames=5)[1].sum() == 5
    assert fill_gaps(b, max_gap_frames=5)[1].sum() == 0


def test_zero_max_gap_fills_nothing_and_too_few_samples_is_reported():
    x = np.array([1.0, np.nan, 3.0, 4.0])
    out, flag, report = fill_gaps(x, max_gap_frames=0)
    assert not flag.any() and report.unfilled == [[2, 2]]
    out, flag, report = fill_gaps(np.array([1.0, np.nan, 3.0, np.nan, 5.0]), max_gap_frames=3)
    assert report.too_few_samples and not flag.any() and np.isnan(out[1])


@settings(max_examples=50, deadline=None, derandomize=True)
@given(st.lists(st.booleans(), min_size=1, max_size=60), st.integers(0, 8))
def test_valid_samples_never_change_and_only_flagged_samples_are_new(missing, max_gap):
    missing = np.array(missing)
    x = np.cos(np.arange(missing.size) / 3.0)
    x[missing] = np.nan
    out, flag, report = fill_gaps(x, max_gap_frames=max_gap)
    np.testing.assert_array_equal(out[~missing], x[~missing])
    assert not flag[~missing].any()
    assert (np.isfinite(out) == (~missing | flag)).all()
    runs = find_gaps(missing)
    assert len(report.filled) + len(report.unfilled) + len(report.edges) == len(runs)


def test_windowed_spline_matches_a_spline_through_every_sample():
    from scipy.interpolate import CubicSpline

    t = np.arange(2000.0)
    x = np.sin(2 * np.pi * t / 180.0) + 0.3 * np.cos(2 * np.pi * t / 47.0)
    x[[300, 301, 302, 1500, 1501, 1502, 1503, 1504, 1505, 1506, 1507]] = np.nan
    valid = np.isfinite(x)
    everything = CubicSpline(t[valid], x[valid])(t[~valid])
    filled, flag, _ = fill_gaps(x, max_gap_frames=10, window_frames=30)
    np.testing.assert_allclose(filled[~valid], everything, atol=1e-7)
    assert flag.sum() == 11
