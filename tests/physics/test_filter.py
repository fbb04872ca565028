"""Zero-lag Butterworth with Winter's cutoff correction, NaN-gap handling, residual analysis."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from pipeline.errors import DataError
from pipeline.physics.filter import (
    design_lowpass,
    effective_gain,
    filter_timeseries,
    lowpass,
    residual_analysis,
    winter_correction,
)
from pipeline.timeseries import TimeSeries


@pytest.mark.parametrize("order", [1, 2, 4, 6])
@pytest.mark.parametrize(
    ("cutoff_hz", "fs"), [(6.0, 200.0), (30.0, 1000.0), (60.0, 1000.0), (150.0, 1000.0)]
)
def test_double_pass_is_exactly_minus_3_db_at_the_requested_cutoff(order, cutoff_hz, fs):
    design = design_lowpass(cutoff_hz, fs, order=order)
    assert effective_gain(design, np.array([cutoff_hz]))[0] == pytest.approx(
        1 / np.sqrt(2), rel=1e-9
    )
    assert design.design_cutoff_hz > cutoff_hz
    assert design.effective_order == 2 * order


def test_uncorrected_design_would_be_minus_6_db():
    # The reason for the correction: a single-pass design at fc attenuates fc by 6 dB when run twice.
    sos = signal.butter(4, 30.0, fs=1000.0, output="sos")
    _, h = signal.sosfreqz(sos, worN=[30.0], fs=1000.0)
    assert abs(h[0]) ** 2 == pytest.approx(0.5, rel=1e-9)


def test_winter_correction_matches_the_published_value_for_order_2():
    # Winter (2009): for a second-order filter applied twice, C = 0.802.
    assert winter_correction(2) == pytest.approx(0.8022, abs=1e-4)


def test_filtered_sine_has_no_lag_and_keeps_its_amplitude():
    fs = 1000.0
    t = np.arange(2000) / fs
    x = np.sin(2 * np.pi * 3.0 * t)
    y, _ = lowpass(x, design_lowpass(30.0, fs, order=4))
    middle = slice(200, 1800)
    assert np.max(np.abs(y[middle] - x[middle])) < 1e-3


def test_frequency_far_above_cutoff_is_removed():
    fs = 1000.0
    t = np.arange(4000) / fs
    low, high = np.sin(2 * np.pi * 2.0 * t), 0.5 * np.sin(2 * np.pi * 200.0 * t)
    y, _ = lowpass(low + high, design_lowpass(20.0, fs, order=4))
    assert np.max(np.abs(y[500:-500] - low[500:-500])) < 1e-3


def test_nan_gap_does_not_spread_and_segments_are_filtered_independently():
    fs = 1000.0
    rng = np.random.default_rng(3)
    x = np.sin(np.arange(1000) / 40.0) + rng.normal(0, 0.01, 1000)
    x[400:420] = np.nan
    design = design_lowpass(30.0, fs, order=4)
    y, unfiltered = lowpass(x, design)
    assert unfiltered == 0
    assert np.all(np.isnan(y[400:420]))
    assert np.all(np.isfinite(y[:400])) and np.all(np.isfinite(y[420:]))
    np.testing.assert_allclose(y[:400], signal.sosfiltfilt(design.sos, x[:400]))
    np.testing.assert_allclose(y[420:], signal.sosfiltfilt(design.sos, x[420:]))


def test_segment_shorter_than_the_padding_is_left_unfiltered_and_counted():
    design = design_lowpass(30.0, 1000.0, order=4)
    x = np.ones(200)
    x[100] = np.nan
    x[102 : 102 + design.padlen] = 5.0
    x[101] = np.nan
    x[102 + design.padlen] = np.nan
    y, unfiltered = lowpass(x, design)
    assert unfiltered == design.padlen
    np.testing.assert_array_equal(y[102 : 102 + design.padlen], 5.0)


def test_vector_channels_are_filtered_per_component():
    design = design_lowpass(10.0, 100.0, order=2)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 3))
    x[50:60, 1] = np.nan
    y, _ = lowpass(x, design)
    np.testing.assert_allclose(y[:, 0], signal.sosfiltfilt(design.sos, x[:, 0]))
    assert np.isnan(y[50:60, 1]).all() and np.isfinite(y[:, 2]).all()


def test_filter_timeseries_records_the_design_in_info():
    ts = TimeSeries(
        np.arange(500) / 1000.0, {"force": np.zeros((500, 3)), "flag": np.zeros(500, bool)}
    )
    out = filter_timeseries(ts, cutoff_hz=60.0, order=4, label="force")
    record = out.info["filter"]["force"]
    assert record["cutoff_hz"] == 60.0 and record["order"] == 4 and record["effective_order"] == 8
    assert record["design_cutoff_hz"] > 60.0
    assert record["channels"] == ["force"]
    assert "filter" not in ts.info


def test_cutoff_at_or_above_nyquist_is_refused_with_the_key_named():
    with pytest.raises(DataError, match="cutoff_hz"):
        design_lowpass(600.0, 1000.0, order=4)


def test_residual_analysis_finds_the_noise_level_and_a_cutoff_between_signal_and_noise():
    fs = 1000.0
    t = np.arange(3000) / fs
    rng = np.random.default_rng(11)
    clean = np.sin(2 * np.pi * 4 * t) + 0.5 * np.sin(2 * np.pi * 9 * t)
    sigma = 0.05
    result = residual_analysis(clean + rng.normal(0, sigma, t.size), fs, order=2)
    assert result.noise_rms == pytest.approx(sigma, rel=0.1)
    assert 9.0 < result.proposed_cutoff_hz < 60.0
    noisier = residual_analysis(clean + rng.normal(0, 4 * sigma, t.size), fs, order=2)
    assert noisier.noise_rms == pytest.approx(4 * sigma, rel=0.1)
    assert 9.0 < noisier.proposed_cutoff_hz < 60.0


@settings(max_examples=20, deadline=None)
@given(shift=st.floats(-100, 100), offset=st.floats(-10, 10))
def test_filtering_commutes_with_time_shift_and_offset(shift, offset):
    rng = np.random.default_rng(5)
    x = rng.normal(size=400)
    time = np.arange(400) / 1000.0
    a = filter_timeseries(TimeSeries(time, {"x": x}), cutoff_hz=50.0, order=4)["x"]
    b = filter_timeseries(TimeSeries(time + shift, {"x": x + offset}), cutoff_hz=50.0, order=4)["x"]
    np.testing.assert_allclose(b - offset, a, atol=1e-9)
