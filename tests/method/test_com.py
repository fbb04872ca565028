"""Kinematic CoM from the segment table; force CoM by double integration with fitted v0."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.errors import DataError
from pipeline.io.segment_table import Segment, SegmentTable, load_segment_table
from pipeline.method.com import (
    double_integral,
    fit_initial_conditions,
    fuse_com,
    kinematic_com,
    landmark_position,
    unloaded_force_rms,
)

G = 9.81


def test_kinematic_com_is_the_mass_weighted_mean_of_segment_centres():
    table = SegmentTable(
        (Segment("trunk", "trunk", None, 0.8, 0.0), Segment("thigh", "hip", "knee", 0.2, 0.25)),
        "demo",
    )
    n = 4
    landmarks = {
        "trunk_1": np.tile([0.0, 1.0, 0.0], (n, 1)),
        "trunk_2": np.tile([2.0, 1.0, 0.0], (n, 1)),
        "hip": np.tile([0.0, 0.0, 0.0], (n, 1)),
        "knee": np.tile([0.0, -4.0, 0.0], (n, 1)),
        "residual_trunk_1": np.zeros(n),
    }
    expected = 0.8 * np.array([1.0, 1.0, 0.0]) + 0.2 * np.array([0.0, -1.0, 0.0])
    np.testing.assert_allclose(kinematic_com(landmarks, table), np.tile(expected, (n, 1)))


def test_trunk_as_one_stacked_channel_is_its_centroid():
    stacked = np.array([[[0.0, 0, 0], [2.0, 0, 0], [4.0, 3, 0]]])
    np.testing.assert_allclose(landmark_position({"trunk": stacked}, "trunk"), [[2.0, 1.0, 0.0]])


def test_missing_landmark_role_names_the_segment():
    table = load_segment_table("builtin:synthetic_quail")
    with pytest.raises(DataError, match="landmark role 'occiput'"):
        kinematic_com({"beak_tip": np.zeros((2, 3))}, table)


def test_constant_and_linear_acceleration_integrate_exactly():
    t = np.linspace(0.0, 0.3, 301)
    a = np.column_stack([np.full(t.size, 2.0), 5.0 * t, np.zeros(t.size)])
    v, s = double_integral(t, a)
    np.testing.assert_allclose(v[:, 0], 2.0 * t, atol=1e-12)
    np.testing.assert_allclose(s[:, 0], t**2, atol=1e-12)
    np.testing.assert_allclose(v[:, 1], 2.5 * t**2, atol=1e-12)
    np.testing.assert_allclose(s[:, 1], 5.0 * t**3 / 6.0, atol=1e-12)


def ballistic_truth(t, s0, v0, accel):
    tau = (t - t[0])[:, None]
    return s0 + v0 * tau + 0.5 * accel * tau**2


def test_v0_fit_recovers_a_known_velocity_under_noise():
    rng = np.random.default_rng(42)
    t = np.arange(0.0, 0.4, 0.001)
    s0, v0 = np.array([0.1, 0.08, 0.0]), np.array([0.6, -0.05, 0.01])
    accel = np.array([0.3, -1.2, 0.0])
    truth = ballistic_truth(t, s0, v0, accel)
    _, displacement = double_integral(t, np.tile(accel, (t.size, 1)))
    sigma = 0.002
    kinematic = truth + rng.normal(0, sigma, truth.shape)
    fit = fit_initial_conditions(t, displacement, kinematic, s0=s0)
    # standard error of v0 = sigma / sqrt(sum tau^2) ~ 0.0001 m/s
    se = sigma / np.sqrt(np.sum((t - t[0]) ** 2))
    np.testing.assert_allclose(fit.v0, v0, atol=5 * se)
    np.testing.assert_allclose(fit.residual_rms_m, sigma, rtol=0.1)
    both = fit_initial_conditions(t, displacement, kinematic, fit_initial_position=True)
    np.testing.assert_allclose(both.s0, s0, atol=5 * sigma / np.sqrt(t.size) * 2)
    np.testing.assert_allclose(both.v0, v0, atol=20 * se)


def test_fit_equals_an_independent_lstsq_solution():
    rng = np.random.default_rng(7)
    t = np.sort(rng.uniform(0, 0.3, 200))
    displacement = rng.normal(size=(200, 3)) * 0.01
    kinematic = rng.normal(size=(200, 3)) * 0.01
    s0 = kinematic[0]
    fit = fit_initial_conditions(t, displacement, kinematic)
    tau = t - t[0]
    for axis in range(3):
        reference, *_ = np.linalg.lstsq(
            tau[:, None], kinematic[:, axis] - s0[axis] - displacement[:, axis], rcond=None
        )
        assert fit.v0[axis] == pytest.approx(reference[0], rel=1e-10)


def spring_gait_force(t, mass):
    """GRF of a bouncing CoM: y = 0.1 + 0.005 sin(w t), x at 0.5 m/s; force = m (a + g)."""
    w = 2 * np.pi * 4.0
    position = np.column_stack([0.5 * t, 0.1 + 0.005 * np.sin(w * t), np.zeros(t.size)])
    accel = np.column_stack([np.zeros(t.size), -0.005 * w**2 * np.sin(w * t), np.zeros(t.size)])
    force = mass * (accel + np.array([0.0, G, 0.0]))
    return position, force


def test_fused_com_follows_the_force_truth_and_is_continuous_at_the_window_edges():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 0.5, 0.001)
    mass = 0.2
    truth, force = spring_gait_force(t, mass)
    kinematic = truth + rng.normal(0, 0.001, truth.shape)
    kinematic[0:100] += 0.0  # (kinematic is valid everywhere; the window is 100..399)
    result = fuse_com(
        t,
        force,
        kinematic,
        mass_kg=mass,
        window=(100, 399),
        gravity_m_s2=G,
        fit_initial_position=True,
    )
    inside = slice(100, 400)
    assert np.max(np.abs(result.fused[inside] - truth[inside])) < 5e-4
    assert result.rms_distance_m == pytest.approx(np.sqrt(3) * 0.001, rel=0.15)
    np.testing.assert_allclose(result.velocity[inside, 0], 0.5, atol=5e-3)
    # outside: the kinematic CoM shifted by the edge offset, so no jump at the edges
    np.testing.assert_allclose(result.fused[:100], kinematic[:100] + result.offsets_m[0])
    np.testing.assert_allclose(result.fused[400:], kinematic[400:] + result.offsets_m[1])
    # four full 4 Hz cycles in the window -> mean vertical force is body weight
    result_cycles = fuse_com(t, force, kinematic, mass_kg=mass, window=(0, 499), gravity_m_s2=G)
    assert result_cycles.mean_vertical_force_bw == pytest.approx(1.0, abs=2e-3)


def test_unloaded_force_rms_measures_the_remaining_bias():
    force = np.zeros((10, 3))
    force[:5, 1] = 0.02
    force[5:, 1] = 3.0
    assert unloaded_force_rms(force, np.arange(10) < 5) == pytest.approx(0.02)
    assert np.isnan(unloaded_force_rms(force, np.zeros(10, bool)))


@settings(max_examples=25, deadline=None)
@given(
    shift=st.lists(st.floats(-5, 5), min_size=3, max_size=3),
    time_shift=st.floats(-100, 100),
    fit_s0=st.booleans(),
)
def test_fusion_is_equivariant_to_lab_translation_and_invariant_to_time_shift(
    shift, time_shift, fit_s0
):
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 0.3, 0.001)
    truth, force = spring_gait_force(t, 0.2)
    kinematic = truth + rng.normal(0, 0.001, truth.shape)
    base = fuse_com(
        t,
        force,
        kinematic,
        mass_kg=0.2,
        window=(20, 280),
        gravity_m_s2=G,
        fit_initial_position=fit_s0,
    )
    moved = fuse_com(
        t + time_shift,
        force,
        kinematic + np.array(shift),
        mass_kg=0.2,
        window=(20, 280),
        gravity_m_s2=G,
        fit_initial_position=fit_s0,
    )
    np.testing.assert_allclose(moved.fused - np.array(shift), base.fused, atol=1e-9)
    np.testing.assert_allclose(moved.velocity, base.velocity, atol=1e-6)
    assert moved.rms_distance_m == pytest.approx(base.rms_distance_m, rel=1e-6)
