"""Leg geometry: constructed configurations return their angles; plateau and protraction detectors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.method.legs import (
    aperture,
    foot_point,
    interpolate_rows,
    leg_length,
    maximum_protraction,
    orientation,
    plateau_onset,
    pre_touchdown_course,
)


def point_at(top, angle_rad, length):
    """Foot placed at ``orientation(top, foot) == angle`` (module convention)."""
    return np.asarray(top, float) + length * np.array(
        [math.cos(angle_rad), -math.sin(angle_rad), 0.0]
    )


@settings(max_examples=50, deadline=None)
@given(
    angle=st.floats(0.05, math.pi - 0.05),
    length=st.floats(0.01, 2.0),
    shift=st.lists(st.floats(-10, 10), min_size=3, max_size=3),
)
def test_constructed_leg_returns_its_orientation_and_length_anywhere_in_the_lab(
    angle, length, shift
):
    top = np.array(shift)
    foot = point_at(top, angle, length)
    assert float(orientation(top, foot)) == pytest.approx(angle, abs=1e-9)
    assert float(leg_length(top, foot)) == pytest.approx(length, rel=1e-9)


def test_leg_reaching_forward_is_acute_and_trailing_leg_obtuse():
    com = np.array([0.0, 0.1, 0.0])
    assert math.degrees(orientation(com, np.array([0.05, 0.0, 0.0]))) < 90
    assert math.degrees(orientation(com, np.array([-0.05, 0.0, 0.0]))) > 90


def test_sagittal_length_ignores_lateral_offset_and_3d_does_not():
    top, foot = np.array([0.0, 0.3, 0.0]), np.array([0.4, 0.0, 1.2])
    assert float(leg_length(top, foot)) == pytest.approx(0.5)
    assert float(leg_length(top, foot, plane="3d")) == pytest.approx(1.3)


@settings(max_examples=50, deadline=None)
@given(stance=st.floats(1.6, 2.6), swing=st.floats(0.6, 1.5), shift=st.floats(-5, 5))
def test_aperture_is_the_angle_between_the_legs(stance, swing, shift):
    top = np.array([shift, 0.1, 0.0])
    phi = float(aperture(top, point_at(top, stance, 0.1), point_at(top, swing, 0.12)))
    assert phi == pytest.approx(stance - swing, abs=1e-9)


def test_foot_point_uses_the_cop_where_valid_and_the_toe_elsewhere():
    cop = np.array([[np.nan] * 3, [1.0, 0.0, 0.0]])
    toe = np.array([[5.0, 0.0, 0.0], [6.0, 0.0, 0.0]])
    np.testing.assert_array_equal(foot_point(cop, toe), [[5.0, 0, 0], [1.0, 0, 0]])


def test_interpolation_is_nan_outside_the_samples():
    t = np.array([0.0, 1.0])
    values = np.array([[0.0], [2.0]])
    assert interpolate_rows(t, values, 0.25)[0] == pytest.approx(0.5)
    assert np.isnan(interpolate_rows(t, values, 1.5)[0])


@pytest.mark.parametrize("onset_s", [0.02, 0.025, 0.0307])
def test_plateau_of_known_onset_is_found(onset_s):
    time_to_td = np.arange(-0.08, 0.0 + 1e-12, 0.001)
    slope = 400.0  # deg/s while the aperture still opens
    phi = 65.0 - slope * np.clip(-time_to_td - onset_s, 0, None)
    tolerance = 2.0
    found = plateau_onset(time_to_td, phi, tolerance=tolerance)
    assert found == pytest.approx(onset_s + tolerance / slope, abs=1e-9)
    noisy = phi + np.random.default_rng(0).normal(0, 0.3, phi.size)
    assert plateau_onset(time_to_td, noisy, tolerance=tolerance) == pytest.approx(
        onset_s + tolerance / slope, abs=0.004
    )


def test_constant_aperture_is_a_plateau_over_the_whole_course():
    time_to_td = np.linspace(-0.08, 0.0, 81)
    assert plateau_onset(time_to_td, np.full(81, 60.0), tolerance=1.0) == pytest.approx(0.08)


def test_maximum_protraction_is_the_minimum_orientation():
    time_to_td = np.linspace(-0.08, 0.0, 81)
    alpha_leg = 50 + 2000 * (time_to_td + 0.025) ** 2
    when, value = maximum_protraction(time_to_td, alpha_leg)
    assert when == pytest.approx(0.025) and value == pytest.approx(50.0)


def test_pre_touchdown_course_ends_with_the_touchdown_geometry():
    time = np.arange(0.0, 0.2, 0.001)
    n = time.size
    com = np.column_stack([0.6 * time, np.full(n, 0.09), np.zeros(n)])
    stance_angle = np.radians(100.0 + 200.0 * time)  # stance leg rotating backwards
    swing_angle = stance_angle - np.radians(65.0)  # held at a fixed aperture
    stance_foot = np.array([point_at(c, a, 0.1) for c, a in zip(com, stance_angle)])
    swing_toe = np.array([point_at(c, a, 0.1) for c, a in zip(com, swing_angle)])
    hip = com + np.array([-0.02, 0.0, 0.0])
    td = 0.1505
    course = pre_touchdown_course(
        time,
        td,
        window_s=0.08,
        com=com,
        hip_swing=hip,
        hip_centre=hip,
        toe_swing=swing_toe,
        toe_stance=stance_foot,
        foot_stance=stance_foot,
    )
    assert course.time_to_td_s[0] >= -0.08 and course.time_to_td_s[-1] == 0.0
    np.testing.assert_allclose(np.degrees(course.phi), 65.0, atol=1e-6)
    assert math.degrees(course.alpha[-1]) == pytest.approx(100.0 + 200.0 * td - 65.0, abs=1e-3)
    assert plateau_onset(
        course.time_to_td_s, np.degrees(course.phi), tolerance=1.0
    ) == pytest.approx(-course.time_to_td_s[0])


def test_cop_toe_distance_is_in_leg_lengths_and_ignores_invalid_cop():
    from pipeline.method.legs import cop_toe_distance_leg_lengths

    n = 50
    toe = np.zeros((n, 3))
    hip = np.tile([0.03, 0.09, 0.0], (n, 1))  # 0.0949 m leg
    cop = np.tile([-0.02, 0.0, 0.01], (n, 1))  # 0.02236 m behind-and-beside the toe tip
    cop[:5] = np.nan  # below the CoP threshold: ignored
    cop[5] = [100.0, 0.0, 0.0]  # one outlier sample does not move the median
    stance = np.ones(n, bool)
    expected = np.hypot(0.02, 0.01) / np.hypot(0.03, 0.09)
    assert cop_toe_distance_leg_lengths(cop, toe, hip, stance) == pytest.approx(expected)
    assert np.isnan(cop_toe_distance_leg_lengths(cop, toe, hip, np.zeros(n, bool)))


def test_nearest_valid_cop_stands_in_for_the_invalid_cop_only_inside_the_stance():
    from pipeline.method.legs import foot_point

    cop = np.full((6, 3), np.nan)
    cop[2:4] = [[0.10, 0.0, 0.01], [0.11, 0.0, 0.01]]
    toe = np.tile([0.5, 0.02, 0.0], (6, 1))
    stance = np.array([False, True, True, True, True, False])
    foot = foot_point(cop, toe, stance=stance, invalid_cop="nearest_valid_cop")
    np.testing.assert_array_equal(foot[1], cop[2])  # TD side: the first valid CoP
    np.testing.assert_array_equal(foot[4], cop[3])  # TO side: the last valid CoP
    np.testing.assert_array_equal(foot[[0, 5]], toe[[0, 5]])  # swing: the toe tip
    np.testing.assert_array_equal(foot_point(cop, toe)[1], toe[1])  # the rule
