"""Synchronization: trigger edge, offsets, resampling onto the kinematic frames."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.physics.sync import first_rising_edge, force_offset_from_spec, resample, synchronize
from pipeline.settings import load_settings
from pipeline.timeseries import TimeSeries

SETTINGS = load_settings()


def test_first_rising_edge_on_a_ramp_is_exact():
    time = np.arange(100) * 0.001
    values = np.clip((time - 0.0402) * 1000.0, 0.0, 5.0)  # crosses 2.5 V at 0.0427 s
    assert first_rising_edge(time, values, level=2.5) == pytest.approx(0.0427, abs=1e-12)


def test_a_channel_that_starts_high_must_fall_first():
    time = np.arange(10) * 0.001
    values = np.array([5, 5, 0, 0, 0, 5, 5, 0, 5, 5], float)
    assert first_rising_edge(time, values, level=2.5) == pytest.approx(0.0045)


def test_a_trigger_that_never_fires_is_reported():
    with pytest.raises(DataError, match=r"channel 'Trigger': the trigger never fires.*0\.2"):
        force_offset_from_spec(
            {
                "method": "trigger",
                "trigger_channel": "Trigger",
                "level_v": 2.5,
                "kinematics_trigger_frame": 1,
            },
            force_time=np.arange(5) * 0.001,
            trigger_values=np.full(5, 0.2),
            force_rate_hz=1000.0,
            frame_zero=1,
            frame_rate_hz=1000.0,
            trigger_fraction=0.5,
            source="plates.lvm",
        )


def test_offsets_in_seconds_and_samples_agree():
    common = dict(force_rate_hz=1000.0, frame_zero=1, frame_rate_hz=500.0, trigger_fraction=0.5)
    a = force_offset_from_spec({"method": "offset", "force_offset_s": 0.012}, **common)
    b = force_offset_from_spec({"method": "offset", "force_offset_samples": 12}, **common)
    assert a == b == (pytest.approx(0.012), None)


def test_trigger_offset_uses_the_kinematic_frame_numbering():
    time = np.arange(1000) * 0.001
    trigger = np.where(time >= 0.3, 5.0, 0.0)  # rises between samples 0.299 and 0.300
    spec = {"method": "trigger", "trigger_channel": "T", "kinematics_trigger_frame": 105}
    common = dict(
        force_time=time,
        trigger_values=trigger,
        force_rate_hz=1000.0,
        frame_zero=5,
        frame_rate_hz=500.0,
        trigger_fraction=0.5,
    )
    offset, edge = force_offset_from_spec(spec, **common)
    assert edge == pytest.approx(0.300, abs=1e-12)  # default: the first sample at the level
    assert offset == pytest.approx(0.300 - 100 / 500.0, abs=1e-12)
    _, interpolated = force_offset_from_spec({**spec, "crossing": "interpolated"}, **common)
    assert interpolated == pytest.approx(0.2995, abs=1e-12)  # half-way between the samples


def test_a_falling_trigger_marks_its_first_sample_below_the_level():
    time = np.arange(100) * 0.001
    trigger = np.where(time >= 0.040, 0.0, 5.0)
    spec = {"method": "trigger", "trigger_channel": "T", "level_v": 2.5, "edge": "falling",
            "kinematics_trigger_frame": 1}  # fmt: skip
    common = dict(force_rate_hz=1000.0, frame_rate_hz=1000.0, trigger_fraction=0.5)
    _, edge = force_offset_from_spec(spec, force_time=time, trigger_values=trigger, **common)
    assert edge == pytest.approx(0.040, abs=1e-12)
    with pytest.raises(DataError, match=r"no rise through 2\.5"):
        force_offset_from_spec({**spec, "edge": "rising"}, force_time=time, trigger_values=trigger, **common)  # fmt: skip


def test_a_trigger_marking_the_last_frame_puts_that_frame_at_the_edge():
    kinematics = TimeSeries(np.arange(200) / 500.0)  # frames 1..200 at 500 Hz
    spec = {"method": "trigger", "trigger_channel": "T", "kinematics_trigger_frame": "last"}
    offset, edge = force_offset_from_spec(
        spec, force_rate_hz=1000.0, frame_rate_hz=500.0, trigger_fraction=0.5,
        edge_time_s=0.9, kinematics=kinematics,
    )  # fmt: skip
    assert edge == 0.9
    assert offset == pytest.approx(0.9 - 199 / 500.0, abs=1e-12)


def test_a_force_clock_running_fast_is_stretched_onto_the_kinematic_clock():
    drift_ppm = 2000.0  # exaggerated so that it moves the result far beyond round-off
    kinematic_time = np.arange(50) * 0.002
    force_time = np.arange(400) * 0.001 * (1 + drift_ppm * 1e-6)  # what the fast clock reads
    ramp = np.arange(400) * 0.001  # a force linear in true time
    force = np.column_stack([np.zeros(400), ramp, np.zeros(400)])
    plate = _plate(force_time, force, np.zeros((400, 3)))
    synced = synchronize(
        TimeSeries(kinematic_time), [plate], force_offset_s=0.0, method="offset",
        require_full_overlap=True, rate_tolerance=1e-3, min_fz_n=0.3, clock_drift_ppm=drift_ppm,
    )  # fmt: skip
    assert synced.forces[0].info["sync"]["resampling"] != "shift"
    # frame 0's averaging interval is cut by the record's start; every other one is exact
    np.testing.assert_allclose(synced.forces[0]["force"][1:, 1], kinematic_time[1:], atol=1e-12)


def _plate(time, force, moment, origin=(0.0, 0.0, 0.0)):
    cop = np.full((time.size, 3), np.nan)
    return TimeSeries(
        time,
        {"force": force, "moment": moment, "cop": cop, "free_moment": np.zeros(time.size)},
        units={"force": "N", "moment": "N·m", "cop": "m", "free_moment": "N·m"},
        info={"plate": 1, "file": "f", "origin_m": list(origin), "normal": [0.0, 1.0, 0.0]},
    )


def _kinematics(n, rate):
    time = np.arange(n) / rate
    return TimeSeries(time, {"hip_r": np.zeros((n, 3))}, units={"hip_r": "m"})


def _sync(kin, plates, offset, **kw):
    kw.setdefault("require_full_overlap", True)
    return synchronize(
        kin, plates, force_offset_s=offset, method="offset", rate_tolerance=1e-3, min_fz_n=0.3, **kw
    )


def test_equal_rates_and_whole_sample_offset_pick_the_samples():
    time = np.arange(1000) / 1000.0
    force = np.column_stack([np.sin(7 * time), 2 + np.cos(3 * time), time])
    plate = _plate(time, force, np.zeros_like(force))
    result = _sync(_kinematics(900, 1000.0), [plate], 0.037)
    assert result.resampling == "shift"
    np.testing.assert_array_equal(result.forces[0]["force"], force[37:937])
    assert result.forces[0].info["sync"]["force_offset_s"] == 0.037
    np.testing.assert_array_equal(result.forces[0].time, result.kinematics.time)


def test_faster_forces_are_averaged_over_each_frame():
    rate, frames = 2000.0, 500.0
    time = np.arange(4000) / rate
    omega = 2 * np.pi * 3.0
    fy = 2.0 + np.sin(omega * time)
    force = np.column_stack([np.zeros_like(time), fy, np.zeros_like(time)])
    cop_x = 0.01
    # A constant CoP 1 cm ahead of the centre: moment about the centre = r x F.
    moment = np.cross(np.array([cop_x, 0.0, 0.0]), force)
    kin = _kinematics(900, frames)
    result = _sync(kin, [_plate(time, force, moment)], 0.1003)
    assert result.resampling == "interval_mean"
    t = kin.time + 0.1003
    half = 0.5 / frames
    exact_mean = 2.0 + (np.cos(omega * (t - half)) - np.cos(omega * (t + half))) / (
        omega * 2 * half
    )
    # The interval mean of the piecewise-linear interpolant is exact; what remains is the
    # interpolation error of the sampled sine, on average (omega dt)^2 / 12 = 7.4e-6.
    np.testing.assert_allclose(result.forces[0]["force"][:, 1], exact_mean, atol=1e-5)
    np.testing.assert_allclose(result.forces[0]["cop"][:, 0], cop_x, atol=1e-12)


def test_slower_forces_are_interpolated_linearly():
    time = np.arange(300) / 250.0
    force = np.column_stack([3 * time, 1 + time, -time])
    kin = _kinematics(900, 1000.0)
    result = _sync(kin, [_plate(time, force, np.zeros_like(force))], 0.05)
    assert result.resampling == "linear"
    np.testing.assert_allclose(result.forces[0]["force"][:, 0], 3 * (kin.time + 0.05), atol=1e-12)


def test_a_force_record_too_short_is_mismatched_stream_lengths():
    time = np.arange(500) / 1000.0
    plate = _plate(time, np.ones((500, 3)), np.zeros((500, 3)))
    with pytest.raises(DataError, match="mismatched stream lengths"):
        _sync(_kinematics(600, 1000.0), [plate], 0.0)
    partial = _sync(_kinematics(600, 1000.0), [plate], 0.0, require_full_overlap=False)
    assert np.isnan(partial.forces[0]["force"][500:]).all()
    assert np.isfinite(partial.forces[0]["force"][:500]).all()


def test_resample_marks_targets_outside_the_record():
    out = resample(
        np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([-0.5, 0.5, 1.5]), method="linear"
    )
    assert np.isnan(out[0]) and out[1] == 0.5 and np.isnan(out[2])
