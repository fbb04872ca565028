"""Volts -> F/T, bias and drift, CoP with the sensor offset h, free moment, lab frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.errors import DataError
from pipeline.physics.forceplate import (
    bias_signal,
    calibrate,
    cop_from_surface_moment,
    lab_grf_loads,
    plate_loads_to_lab,
    sensor_cop,
)
from pipeline.trial import DEFAULT_PLATE_ROTATION
from tests.conftest import external_file

DATA = Path(__file__).parents[1] / "io" / "data"


def _point_load(point_xy, force, free_torque, h):
    """Sensor reading for a foot pushing with ``force`` at (x, y) on the surface z = h, plus a twist."""
    r = np.array([point_xy[0], point_xy[1], h])
    moment = np.cross(r, force) + np.array([0.0, 0.0, free_torque])
    return np.asarray(force, float)[None], moment[None]


def test_synthetic_point_load_gives_its_point_and_twist():
    force = np.array([0.3, -0.1, -2.0])  # pushing down, forward and to the right
    f, m = _point_load((0.012, -0.007), force, 3e-4, h=0.005)
    cop, tz, valid = sensor_cop(f, m, h=0.005, min_fz_n=0.3)
    np.testing.assert_allclose(cop[0], [0.012, -0.007, 0.005], atol=1e-15)
    np.testing.assert_allclose(tz[0], 3e-4, atol=1e-15)
    assert valid[0]


def test_cop_ignores_h_only_when_the_load_is_vertical():
    vertical = _point_load((0.01, 0.0), np.array([0.0, 0.0, -2.0]), 0.0, h=0.005)
    sheared = _point_load((0.01, 0.0), np.array([0.5, 0.0, -2.0]), 0.0, h=0.005)
    assert sensor_cop(*vertical, h=0.0, min_fz_n=0.3)[0][0, 0] == pytest.approx(0.01)
    # With a shear force, forgetting the sensor depth shifts the CoP by h * Fx / Fz = 1.25 mm.
    assert sensor_cop(*sheared, h=0.0, min_fz_n=0.3)[0][0, 0] == pytest.approx(
        0.01 - 0.005 * 0.5 / -2.0
    )
    assert sensor_cop(*sheared, h=0.005, min_fz_n=0.3)[0][0, 0] == pytest.approx(0.01)


def test_cop_is_nan_below_the_threshold_and_at_a_pull():
    for fz in (-0.2, 0.0, 1.0):
        cop, tz, valid = sensor_cop(
            *_point_load((0.0, 0.0), np.array([0.0, 0.0, fz]), 0.0, h=0.005), h=0.005, min_fz_n=0.3
        )
        assert not valid[0] and np.isnan(cop[0]).all() and np.isnan(tz[0])


def test_lab_output_is_the_reaction_on_the_bird_with_y_up():
    force = np.array([0.3, -0.1, -2.0])
    f, m = _point_load((0.012, -0.007), force, 3e-4, h=0.005)
    lab = plate_loads_to_lab(
        np.hstack([f, m]),
        rotation=DEFAULT_PLATE_ROTATION,
        origin_m=np.array([0.5, 0.0, 0.1]),
        sensor_offset_h_m=0.005,
        min_fz_n=0.3,
    )
    # Sensor x forward, y left (lab -z), z up (lab y); reaction = -applied.
    np.testing.assert_allclose(lab["force"][0], [-0.3, 2.0, -0.1], atol=1e-15)
    np.testing.assert_allclose(lab["cop"][0], [0.5 + 0.012, 0.0, 0.1 + 0.007], atol=1e-15)
    np.testing.assert_allclose(lab["free_moment"][0], -3e-4, atol=1e-15)
    # Moment about the surface centre of the reaction at the CoP plus the twist about +y.
    r = lab["cop"][0] - [0.5, 0.0, 0.1]
    np.testing.assert_allclose(
        lab["moment"][0], np.cross(r, lab["force"][0]) + np.array([0.0, -3e-4, 0.0]), atol=1e-15
    )


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    x=st.floats(-0.04, 0.04),
    y=st.floats(-0.04, 0.04),
    fx=st.floats(-1, 1),
    fy=st.floats(-1, 1),
    fz=st.floats(-5, -0.5),
    twist=st.floats(-1e-3, 1e-3),
    h=st.floats(0, 0.02),
    cx=st.floats(-0.01, 0.01),
    angle=st.floats(-np.pi, np.pi),
)
def test_surface_moment_path_agrees_with_the_sensor_formula(x, y, fx, fy, fz, twist, h, cx, angle):
    f, m = _point_load((x, y), np.array([fx, fy, fz]), twist, h=h)
    c, s = np.cos(angle), np.sin(angle)
    spin = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # plate rotated about the vertical
    rotation = spin @ DEFAULT_PLATE_ROTATION
    origin = np.array([0.2, 0.01, -0.05])
    lab = plate_loads_to_lab(
        np.hstack([f, m]),
        rotation=rotation,
        origin_m=origin,
        sensor_offset_h_m=h,
        surface_centre_xy_m=np.array([cx, 0.0]),
        min_fz_n=0.3,
    )
    cop, free = cop_from_surface_moment(
        lab["force"], lab["moment"], origin_m=origin, normal=rotation[:, 2], min_fz_n=0.3
    )
    np.testing.assert_allclose(cop, lab["cop"], atol=1e-12)
    np.testing.assert_allclose(free, lab["free_moment"], atol=1e-12)


def test_calibration_inverts_a_known_matrix():
    rng = np.random.default_rng(3)
    matrix = np.eye(6) * 3 + rng.normal(0, 0.1, (6, 6))
    loads = rng.normal(0, 1, (50, 6))
    bias = rng.normal(0, 0.05, 6)
    volts = np.linalg.solve(matrix, loads.T).T + bias
    np.testing.assert_allclose(calibrate(volts, matrix, bias), loads, atol=1e-12)


def test_bias_and_linear_drift_are_removed():
    time = np.arange(2000) / 1000.0
    signal = np.where((time > 0.5) & (time < 1.2), np.sin(np.pi * (time - 0.5) / 0.7), 0.0)
    offset, drift = 0.2, 0.05
    volts = np.column_stack([signal + offset + drift * time] * 6)
    bias, info = bias_signal(volts, time, bias_window_s=(0.0, 0.1), remove_drift=True)
    np.testing.assert_allclose(volts - bias, np.column_stack([signal] * 6), atol=1e-12)
    np.testing.assert_allclose(info["drift_per_s"], [drift] * 6)
    constant, info = bias_signal(volts, time, bias_window_s=(0.0, 0.1), remove_drift=False)
    np.testing.assert_allclose(constant, [offset + drift * 0.05] * 6)


def test_bias_window_outside_the_record_is_refused():
    time = np.arange(100) / 1000.0
    with pytest.raises(DataError, match=r"window \[0.5, 0.6\] s holds 0 sample"):
        bias_signal(np.zeros((100, 6)), time, bias_window_s=(0.5, 0.6), source="f.lvm")


# --- golden case: BTK's raw analog counts + .cal calibration vs the merged C3D ------------------


def _read_anc(path: Path) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Motion Analysis 'Analog R/C ASCII': names, ranges (mV) and counts (n, channels). Test helper."""
    lines = path.read_text().splitlines()
    names = next(line for line in lines if line.startswith("Name")).split("\t")[1:]
    ranges = next(line for line in lines if line.startswith("Range")).split("\t")[1:]
    start = next(i for i, line in enumerate(lines) if line.startswith("Range")) + 1
    rows = [line.split("\t")[1:] for line in lines[start:] if line.strip()]
    n = len([name for name in names if name.strip()])
    counts = np.array([[float(v) for v in row[:n]] for row in rows])
    return names[:n], np.array([float(r) for r in ranges[:n]]), counts


def _read_motion_analysis_cal(path: Path) -> list[dict[str, np.ndarray]]:
    """Motion Analysis forcepla.cal: per plate id, scale + size, 6x6, origin offset, position, 3x3. Test helper."""
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    plates = []
    for block in range(0, len(rows), 13):
        plates.append(
            {
                "scale": float(rows[block + 1][0]),
                "matrix": np.array(rows[block + 2 : block + 8], float),
                "rotation": np.array(rows[block + 10 : block + 13], float),
            }
        )
    return plates


@pytest.mark.external
def test_btk_raw_counts_through_our_calibration_match_the_c3d_forces():
    import ezc3d

    names, ranges_mv, counts = _read_anc(external_file("btkdata-forceplates/others_Gait.anc"))
    plates = _read_motion_analysis_cal(external_file("btkdata-forceplates/others_Forcepla.cal"))
    c3d = ezc3d.c3d(
        str(external_file("btkdata-forceplates/others_Gait.c3d")), extract_forceplat_data=True
    )
    assert names[:6] == ["f1x", "f1y", "f1z", "m1x", "m1y", "m1z"]
    flip = np.diag([1.0, -1.0, -1.0])  # AMTI axes are z-down; ours are z-up (180 deg about x)
    for k, plate in enumerate(plates):
        # Bipolar 12-bit over the channel's Range (10000 mV): V = counts * 2 * range / 4095.
        volts = counts[:, 6 * k : 6 * k + 6] * (2 * ranges_mv[6 * k : 6 * k + 6] / 1000.0) / 4095.0
        loads = calibrate(volts, plate["scale"] * plate["matrix"])  # N and N·m applied, AMTI axes
        loads_up = np.hstack([loads[:, :3] @ flip, loads[:, 3:] @ flip])
        reference = c3d["data"]["platform"][k]
        origin = reference["origin"].ravel() / 1000.0
        lab = plate_loads_to_lab(
            loads_up,
            rotation=plate["rotation"] @ flip,
            origin_m=reference["corners"].mean(axis=1) / 1000.0,
            sensor_offset_h_m=float(-origin[2]),
            surface_centre_xy_m=(flip @ origin)[:2],
            min_fz_n=10.0,
        )
        n = reference["force"].shape[1]
        # float32 storage of the C3D's CAL_MATRIX bounds the agreement: 6e-8 * 855 N = 5e-5 N.
        assert np.abs(lab["force"][:n] - reference["force"].T).max() < 5e-5
        loaded = lab["cop_valid"][:n] & (reference["force"][2] > 50.0)
        assert loaded.sum() > 300
        np.testing.assert_allclose(
            lab["cop"][:n][loaded], reference["center_of_pressure"].T[loaded] / 1000.0, atol=1e-6
        )
        np.testing.assert_allclose(
            lab["free_moment"][:n][loaded], reference["Tz"][2][loaded] / 1000.0, atol=1e-4
        )


def test_lab_grf_loads_take_the_moment_about_the_plate_centre_and_drop_an_unloaded_cop():
    force = np.array([[1.0, 10.0, 0.0], [0.0, 0.1, 0.0]])  # N; the second below the threshold
    point = np.array([[0.02, 0.0, 0.01], [0.0, 0.0, 0.0]])  # m
    torque = np.array([[0.0, 0.003, 0.0], [0.0, 0.0, 0.0]])  # N·m about the CoP
    origin = np.array([0.01, 0.0, 0.0])
    loads = lab_grf_loads(force, point, torque, origin_m=origin, min_fz_n=0.3)
    # M = (p - o) x F + T, with (p - o) = (0.01, 0, 0.01), F = (1, 10, 0)
    np.testing.assert_allclose(loads["moment"][0], [-0.1, 0.01 + 0.003, 0.1])
    np.testing.assert_allclose(loads["cop"][0], point[0])
    assert np.isnan(loads["cop"][1]).all() and np.isnan(loads["free_moment"][1])
    assert loads["free_moment"][0] == pytest.approx(0.003)
