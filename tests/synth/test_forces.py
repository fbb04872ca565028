"""Synthetic plate signals: the pipeline's force-plate code inverts them exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.physics.forceplate import calibrate, plate_loads_to_lab
from pipeline.synth.forces import (
    PlateGeometry,
    calibration_matrix,
    measurement_errors,
    sensor_loads,
    trigger_signal,
    volts_from_loads,
)

finite = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(fx=finite, fy=st.floats(0.5, 4.0), px=st.floats(-0.04, 0.04), pz=st.floats(-0.035, 0.035), ox=st.floats(-0.1, 0.1), oz=st.floats(-0.05, 0.05))  # fmt: skip
def test_volts_calibrate_back_to_the_ground_reaction_and_cop(fx, fy, px, pz, ox, oz):
    plate = PlateGeometry(2, np.array([ox, 0.0, oz]))
    grf = np.array([[fx, fy, 0.0]])
    point = np.array([ox + px, 0.0, oz + pz])
    loads = sensor_loads(grf, point, plate)
    matrix = calibration_matrix(2)
    bias = np.linspace(-0.2, 0.3, 6)
    volts = volts_from_loads(loads, matrix) + bias
    recovered = calibrate(volts, matrix, bias)
    recovered[:, 3:] *= 1e-3  # N·mm -> N·m, as trial.py does for torque_unit "N·mm"
    lab = plate_loads_to_lab(
        recovered,
        rotation=plate.rotation,
        origin_m=plate.origin_m,
        sensor_offset_h_m=plate.sensor_offset_h_m,
        min_fz_n=0.3,
    )
    assert np.allclose(lab["force"], grf, atol=1e-10)
    assert np.allclose(lab["cop"], point, atol=1e-10)
    assert abs(lab["free_moment"][0]) < 1e-10  # a point foot exerts no free moment


def test_calibration_matrices_are_dense_well_conditioned_and_fixed():
    for plate in (1, 2):
        c = calibration_matrix(plate)
        assert (
            np.count_nonzero(np.abs(c - np.diag(np.diag(c))) > 1e-3) >= 25
        )  # cross-talk everywhere
        assert np.linalg.cond(c / np.abs(np.diag(c))[:, None]) < 2.0
        assert np.array_equal(c, calibration_matrix(plate))
    assert not np.array_equal(calibration_matrix(1), calibration_matrix(2))


def test_measurement_errors_have_the_documented_noise_and_drift():
    rng = np.random.default_rng(3)
    errors = measurement_errors(rng, 200_000, force_noise_sd_n=0.002, torque_noise_sd_n_mm=0.02, force_drift_n=0.005, torque_drift_n_mm=0.05)  # fmt: skip
    ramp = np.linspace(0.0, 1.0, errors.shape[0])
    drift = np.array([np.polyfit(ramp, errors[:, i], 1)[0] for i in range(6)])
    residual = errors - ramp[:, None] * drift
    assert np.allclose(np.abs(drift), [0.005] * 3 + [0.05] * 3, rtol=0.02)
    assert np.allclose(residual.std(axis=0), [0.002] * 3 + [0.02] * 3, rtol=0.01)


def test_trigger_half_level_crossing_is_on_the_rise_sample():
    from pipeline.physics.sync import first_rising_edge

    values = trigger_signal(400, 123)
    time = np.arange(400) / 1000.0
    assert first_rising_edge(time, values, level=2.5) == pytest.approx(0.123, abs=1e-12)
