"""Trajectories: energy, time-reversal symmetry of the symmetric orbit, paths agree, SI, uneven ground."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.bslip import constants as C
from pipeline.bslip.fixed_point import fixed_point
from pipeline.bslip.model import ltp_speed
from pipeline.bslip.simulate import simulate, simulate_fixed_point
from pipeline.bslip.units import BirdScale


@pytest.fixture(scope="module")
def orbit():
    return fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, newton_tolerance=1e-12)


def test_energy_is_conserved_along_the_trajectory(orbit):
    for path in ("fast", "reference"):
        tr = simulate_fixed_point(orbit, n_steps=3, path=path, sample_dt=0.005)
        assert tr.status == C.OK and tr.steps_completed == 3
        assert np.max(np.abs(tr.energy_hat - 10.0)) <= 1e-9 * 10.0


@settings(max_examples=10, deadline=None, derandomize=True)
@given(dy=st.floats(-0.15, 0.15), dx=st.floats(-0.03, 0.03))
def test_energy_is_conserved_off_the_fixed_point_including_flight(dy, dx):
    y = 6.29 + dy
    s0 = [dx, y, ltp_speed(dx, y, 12.0, 8.0), 0.0]  # k 8, phi0 70, E 12: orbits with flight
    tr = simulate(s0, k_hat=8.0, phi0_deg=70.0, n_steps=2, sample_dt=0.01)
    ok = np.isfinite(tr.state[:, 0])
    assert np.max(np.abs(tr.energy_hat[ok] - 12.0)) <= 1e-9 * 12.0


def test_symmetric_orbit_is_time_reversal_symmetric_about_midstance(orbit):
    # leg 1 touches down in step 1 and has its midstance (foot under the CoM) at the LTP
    # ending step 1: force and length are symmetric about it, F_x antisymmetric
    tr0 = simulate_fixed_point(orbit, n_steps=2)
    t_mid = next(t for name, t, leg in tr0.events if name == "ltp")
    t_td = next(t for name, t, leg in tr0.events if name == "touchdown" and leg == 1)
    tau = np.linspace(0.0, 0.98 * (t_mid - t_td), 60)
    tr = simulate_fixed_point(
        orbit, n_steps=2, sample_times=np.concatenate([t_mid - tau, t_mid + tau])
    )
    n = len(tau)
    before, after = slice(0, n), slice(n, 2 * n)
    assert np.all(tr.contact[:, 1])
    np.testing.assert_allclose(tr.leg_length[before, 1], tr.leg_length[after, 1], atol=1e-9)
    np.testing.assert_allclose(tr.force[before, 1, 1], tr.force[after, 1, 1], atol=1e-9)
    np.testing.assert_allclose(tr.force[before, 1, 0], -tr.force[after, 1, 0], atol=1e-9)
    np.testing.assert_allclose(tr.state[before, 1], tr.state[after, 1], atol=1e-9)  # height
    np.testing.assert_allclose(
        tr.state[before, 3], -tr.state[after, 3], atol=1e-9
    )  # vertical speed


def test_paths_give_the_same_trajectory(orbit):
    times = np.linspace(0.0, 3.0, 301)
    a = simulate_fixed_point(orbit, n_steps=2, sample_times=times)
    b = simulate_fixed_point(orbit, n_steps=2, sample_times=times, path="reference")
    np.testing.assert_allclose(a.state, b.state, atol=1e-8)
    np.testing.assert_array_equal(a.contact, b.contact)
    np.testing.assert_allclose(a.force, b.force, atol=1e-8)
    assert [e[0] for e in a.events] == [e[0] for e in b.events]
    for ea, eb in zip(a.events, b.events):
        assert abs(ea[1] - eb[1]) < 1e-8 and ea[2] == eb[2]


def test_contacts_alternate_and_double_support_has_two_feet(orbit):
    tr = simulate_fixed_point(orbit, n_steps=4, sample_dt=0.01)
    both = tr.contact.all(axis=1)
    assert both.any() and (~both).any()
    assert np.all(tr.contact.any(axis=1))  # grounded running: never airborne
    legs = [leg for name, _, leg in tr.events if name == "touchdown"]
    assert legs == [1, 0, 1, 0]
    # the vertical forces carry the body on average (impulse = weight x time)
    total_fy = tr.force[:, :, 1].sum(axis=1)
    assert abs(np.trapezoid(total_fy, tr.t) / (tr.t[-1] - tr.t[0]) - 1.0) < 0.02


def test_steps_onto_raised_and_lowered_ground(orbit):
    s0 = [orbit.x_rel_hat, orbit.y_hat, ltp_speed(orbit.x_rel_hat, orbit.y_hat, 10.0, 5.3), 0.0]
    tr = simulate(s0, k_hat=5.3, phi0_deg=65.0, n_steps=3, foothold_heights=[0.0, 0.2, 0.2, 0.0])
    feet = tr.foot[tr.contact]
    assert np.any(np.isclose(feet[:, 1], 0.2))
    ok = np.isfinite(tr.state[:, 0])
    assert np.max(np.abs(tr.energy_hat[ok] - 10.0)) < 1e-9 * 10.0


def test_si_conversion(orbit):
    scale = BirdScale.from_k_hat(mass_kg=0.2, k_hat=5.3, rest_length_m=0.1)
    tr = simulate_fixed_point(orbit, n_steps=1, sample_dt=0.01)
    si = tr.to_si(scale)
    assert si.units == "SI"
    np.testing.assert_allclose(si.t, tr.t / scale.omega0_rad_s)
    np.testing.assert_allclose(si.state[:, 1], tr.state[:, 1] * 9.81 / scale.omega0_rad_s**2)
    np.testing.assert_allclose(si.force, tr.force * 0.2 * 9.81)
    # leg rest length in metres is the bird's
    assert math.isclose(scale.length_m(5.3), 0.1, rel_tol=1e-12)
    # mean vertical force = body weight (N)
    fy = si.force[:, :, 1].sum(axis=1)
    assert abs(np.trapezoid(fy, si.t) / (si.t[-1] - si.t[0]) / (0.2 * 9.81) - 1.0) < 0.03
    with pytest.raises(ValueError):
        si.to_si(scale)


def test_failure_stops_the_simulation_with_its_status():
    tr = simulate([0.0, 4.0, 3.0, 0.0], k_hat=5.3, policy="attack", alpha0_deg=20.0, n_steps=3)
    assert tr.status == C.TOUCHDOWN_IMPOSSIBLE and tr.steps_completed == 0
