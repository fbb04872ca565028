"""Self-consistency diagnostics on analytic stances with known answers."""

import numpy as np
import pytest

from pipeline.method import diagnostics


def _spring_stance(n=201, *, k=600.0, l0=0.1, amplitude=0.01, com_offset=(0.0, 0.0)):
    """A CoM swinging over a fixed foot with the force exactly along the leg (foot → CoM)."""
    time = np.linspace(0.0, 0.1, n)
    angle = np.radians(np.linspace(60.0, 120.0, n))  # leg orientation from the ground
    length = l0 - amplitude * np.sin(np.pi * time / time[-1])
    foot = np.zeros((n, 3))
    com = np.column_stack([-length * np.cos(angle), length * np.sin(angle), np.zeros(n)])
    unit = com / length[:, None]
    grf = (k * (l0 - length))[:, None] * unit
    return time, foot, com + np.array([*com_offset, 0.0]), grf, length


def test_force_along_the_leg_has_zero_angle_and_a_rotated_force_its_rotation():
    time, foot, com, grf, _ = _spring_stance()
    angle = diagnostics.grf_leg_angle_deg(grf, com, foot)
    assert np.allclose(angle[1:-1], 0.0, atol=1e-9)
    c, s = np.cos(np.radians(5.0)), np.sin(np.radians(5.0))
    rotated = grf @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])  # rows rotated by +5°
    assert np.allclose(diagnostics.grf_leg_angle_deg(rotated, com, foot)[1:-1], 5.0)
    interior = np.ones(len(time), bool)
    interior[[0, -1]] = False  # zero force at TD and TO: no direction
    summary = diagnostics.grf_leg_angle_summary(
        time, diagnostics.grf_leg_angle_deg(rotated, com, foot), interior, midstance_s=0.05
    )
    assert summary.rms_deg == pytest.approx(5.0) and summary.midstance_deg == pytest.approx(5.0)


def test_summary_interpolates_the_angle_at_midstance_over_single_support_only():
    time = np.linspace(0, 1, 11)
    angle = 10.0 * time  # 0..10 degrees
    single = (time >= 0.2) & (time <= 0.8)
    summary = diagnostics.grf_leg_angle_summary(time, angle, single, midstance_s=0.55)
    assert summary.midstance_deg == pytest.approx(5.5)
    assert summary.rms_deg == pytest.approx(np.sqrt(np.mean((10 * time[single]) ** 2)))


def test_lines_of_action_through_the_com_meet_at_zero_offset():
    time, foot, com, grf, _ = _spring_stance()
    trunk = np.tile([1.0, 0.0, 0.0], (len(time), 1))
    mask = np.ones(len(time), bool)
    mask[[0, -1]] = False  # no force at TD and TO
    offset = diagnostics.grf_meeting_point(grf, foot, com, trunk, mask)
    assert offset.along_m == pytest.approx(0.0, abs=1e-12)
    assert offset.across_m == pytest.approx(0.0, abs=1e-12)
    assert offset.rms_distance_m == pytest.approx(0.0, abs=1e-12)


def test_a_kinematic_com_misplaced_by_10_mm_shows_as_the_offset_in_the_trunk_frame():
    # the forces point at the true CoM; the kinematic CoM is 10 mm behind it and 4 mm low
    time, foot, com, grf, _ = _spring_stance()
    misplaced = com + np.array([-0.010, -0.004, 0.0])
    mask = np.ones(len(time), bool)
    mask[[0, -1]] = False
    level = diagnostics.grf_meeting_point(
        grf, foot, misplaced, np.tile([1.0, 0, 0], (201, 1)), mask
    )
    assert (level.along_m, level.across_m) == pytest.approx((0.010, 0.004), abs=1e-12)
    # a trunk pitched 30° nose-up: the same lab offset decomposed along and across it
    pitch = np.radians(30.0)
    axis = np.tile([np.cos(pitch), np.sin(pitch), 0.0], (201, 1))
    pitched = diagnostics.grf_meeting_point(grf, foot, misplaced, axis, mask)
    expected_along = 0.010 * np.cos(pitch) + 0.004 * np.sin(pitch)
    expected_across = -0.010 * np.sin(pitch) + 0.004 * np.cos(pitch)
    assert (pitched.along_m, pitched.across_m) == pytest.approx(
        (expected_along, expected_across), abs=1e-12
    )


def test_a_virtual_pivot_above_the_com_is_found_above_it():
    # forces directed at a point 30 mm above the CoM, which moves forward over the foot
    n = 101
    com = np.column_stack([np.linspace(-0.05, 0.05, n), np.full(n, 0.09), np.zeros(n)])
    pivot = com + np.array([0.0, 0.030, 0.0])
    foot = np.zeros((n, 3))
    grf = 5.0 * (pivot - foot)
    offset = diagnostics.grf_meeting_point(
        grf, foot, com, np.tile([1.0, 0, 0], (n, 1)), np.ones(n, bool)
    )
    assert offset.across_m == pytest.approx(0.030, abs=1e-12)
    assert offset.along_m == pytest.approx(0.0, abs=1e-12)


def test_a_linear_spring_closes_its_loop_and_fits_exactly():
    _, _, _, grf, length = _spring_stance(k=600.0, l0=0.1)
    loop = diagnostics.force_length_loop(length, np.linalg.norm(grf, axis=1))
    assert loop.length_change == pytest.approx(0.0, abs=1e-12)
    assert loop.spring_k_n_m == pytest.approx(600.0)
    assert loop.spring_rest_length_m == pytest.approx(0.1)
    assert loop.spring_residual == pytest.approx(0.0, abs=1e-12)


def test_an_open_loop_and_a_hysteretic_leg_are_measured():
    t = np.linspace(0.0, 1.0, 401)
    length = 0.1 - 0.01 * np.sin(np.pi * t) - 0.002 * t  # TO 2 mm shorter than TD
    loop = diagnostics.force_length_loop(length, 600.0 * (0.1 - length))
    assert loop.length_change == pytest.approx(0.002 / 0.099)
    # hysteresis: force leads the compression, so loading and unloading differ
    compression = 0.01 * np.sin(np.pi * t)
    force = 6.0 * np.sin(np.pi * t + 0.3).clip(min=0)
    hysteretic = diagnostics.force_length_loop(0.1 - compression, force)
    assert hysteretic.spring_residual > 0.1


def test_com_residual_is_the_rms_and_largest_distance_over_the_window():
    kinematic = np.zeros((4, 3))
    fused = np.array([[0.003, 0, 0], [0, 0.004, 0], [0, 0, 0], [1.0, 0, 0]])
    rms, largest = diagnostics.com_residual(fused, kinematic, np.array([1, 1, 1, 0], bool))
    assert rms == pytest.approx(np.sqrt((0.003**2 + 0.004**2) / 3))
    assert largest == pytest.approx(0.004)


def test_only_measures_beyond_their_threshold_are_warned_about():
    warnings = diagnostics.exceeded(
        {"grf_point_along_m": -0.012, "grf_point_across_m": 0.02, "spring_residual": np.nan},
        {"grf_point_along_m": 0.010, "grf_point_across_m": 0.030, "spring_residual": 0.1},
    )
    assert warnings == ["grf_point_along_m = 0.012 > 0.01"]


def test_every_threshold_in_the_settings_names_a_measure():
    from pipeline.settings import default_settings

    thresholds = default_settings()["diagnostics"]
    assert set(thresholds) == {
        "grf_leg_angle_rms_deg",
        "grf_leg_angle_midstance_deg",
        "grf_point_along_m",
        "grf_point_across_m",
        "loop_length_change",
        "spring_residual",
        "com_residual_rms_m",
        "touchdown_difference_s",
        "takeoff_difference_s",
        "dlt_residual_rms_m",
    }


def _toe_leaving_at(takeoff_s, time):
    # on the ground (height 0) until takeoff_s, then rising at 0.2 m/s
    return np.where(time < takeoff_s, 0.0, 0.2 * (time - takeoff_s))


def test_the_kinematic_takeoff_is_where_the_toe_rises_above_the_contact_height():
    from pipeline.method.events import Contact

    time = np.arange(0.0, 0.3, 0.001)
    toe = _toe_leaving_at(0.150, time)
    check = diagnostics.check_takeoff(
        Contact(1, 0.05, 0.146, 50, 146), time, toe, toe_contact_height_m=0.001, ground_height_m=0.0
    )
    # 1 mm above the ground is reached 5 ms after the toe starts to rise at 150 ms
    assert check.kinematic_takeoff_s == pytest.approx(0.155, abs=0.0011)
    assert check.difference_s == pytest.approx(0.155 - 0.146, abs=0.0011)


def test_a_toe_that_never_touches_the_ground_gives_no_kinematic_takeoff():
    from pipeline.method.events import Contact

    time = np.arange(0.0, 0.3, 0.001)
    check = diagnostics.check_takeoff(
        Contact(1, 0.05, 0.146, 50, 146), time, np.full(time.size, 0.05), toe_contact_height_m=0.001,
        ground_height_m=0.0,
    )  # fmt: skip
    assert np.isnan(check.kinematic_takeoff_s) and np.isnan(check.difference_s)


def test_the_worst_landmark_by_rms_residual_is_named_within_the_stance_only():
    mask = np.array([True, True, False, False])
    residuals = {
        "hip_l": np.array([1e-4, 1e-4, 9e-3, 9e-3]),
        "toe_tip_l": np.array([2e-4, 0.0, 0.0, 0.0]),
    }
    rms, name = diagnostics.reconstruction_residual(residuals, mask)
    assert name == "toe_tip_l" and rms == pytest.approx(np.sqrt(2e-8))
    assert diagnostics.reconstruction_residual({"hip_l": np.full(4, np.nan)}, mask)[1] == ""


def test_a_toe_still_on_the_ground_at_the_end_has_no_takeoff_not_an_earlier_one():
    from pipeline.method.events import Contact

    time = np.arange(0.0, 0.3, 0.001)
    # an earlier contact ending at 40 ms, then the stance's, lasting to the record's end
    toe = np.where((time < 0.040) | (time >= 0.100), 0.0, 0.02)
    check = diagnostics.check_takeoff(
        Contact(1, 0.10, 0.25, 100, 250), time, toe, toe_contact_height_m=0.001,
        ground_height_m=0.0,
    )  # fmt: skip
    assert np.isnan(check.kinematic_takeoff_s)
