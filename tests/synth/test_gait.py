"""The synthetic gait: an independent integration that closes the solver's fixed point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.bslip.fixed_point import fixed_point_at_gr
from pipeline.bslip.model import total_energy
from pipeline.synth.gait import BirdGait, GaitModel, simulate_gait

# (k_hat, phi0_deg, gr): points inside the quails' range with grounded-running fixed points
POINTS = [(5.0, 65.4, 1.6), (5.5, 65.4, 1.5), (4.8, 67.3, 1.9), (5.3, 61.8, 1.6)]


@pytest.fixture(scope="module", params=POINTS, ids=[f"k{p[0]}-phi{p[1]}-gr{p[2]}" for p in POINTS])
def orbit(request):
    k_hat, phi0, gr = request.param
    fp = fixed_point_at_gr(k_hat, gr=gr, phi0_deg=phi0)
    assert fp.ok, fp.message
    model = GaitModel(
        k_hat=k_hat,
        policy="aperture",
        angle_deg=phi0,
        start_state=(fp.x_rel_hat, fp.y_hat, fp.gr, 0.0),
    )
    return fp, simulate_gait(model, n_touchdowns=4, extra_time_hat=0.5)


def _ltp(sim, foot):
    """LTP time of ``foot``'s single support: ŷ' = 0 by Brent's method."""
    from scipy.optimize import brentq

    a, b = sim.takeoff_hat[foot - 1], sim.touchdown_hat[foot + 1]
    return brentq(lambda t: sim.state(t)[0, 3], a, b, xtol=1e-14)


def test_gait_integration_closes_the_solvers_fixed_point(orbit):
    fp, sim = orbit
    assert sim.status == "ok"
    for foot in (1, 2, 3):
        s = sim.state(_ltp(sim, foot))[0]
        assert abs(s[0] - sim.feet_x_hat[foot] - fp.x_rel_hat) < 1e-8
        assert abs(s[1] - fp.y_hat) < 1e-8
        assert abs(s[2] - fp.gr) < 1e-8


def test_gait_step_period_and_double_support_match_the_solver(orbit):
    fp, sim = orbit
    period = sim.touchdown_hat[2] - sim.touchdown_hat[1]
    double = sim.takeoff_hat[1] - sim.touchdown_hat[2]
    assert period == pytest.approx(fp.period, abs=1e-8)
    assert double == pytest.approx(fp.double_support_time, abs=1e-8)


def test_energy_is_conserved_along_the_gait(orbit):
    fp, sim = orbit
    t = np.linspace(0.0, sim.t_end_hat, 3001)
    s = sim.state(t)
    energy = s[:, 1] + 0.5 * (s[:, 2] ** 2 + s[:, 3] ** 2)
    for foot, x_foot in enumerate(sim.feet_x_hat):
        on = sim.in_contact(foot, t)
        energy[on] += (
            total_energy(s[on], [[x_foot, 0.0]], fp.k_hat)
            - s[on, 1]
            - 0.5 * (s[on, 2] ** 2 + s[on, 3] ** 2)
        )
    assert np.max(np.abs(energy - fp.energy_hat)) < 1e-8 * fp.energy_hat


def test_touchdown_places_the_new_foot_at_the_aperture_angle(orbit):
    fp, sim = orbit
    for foot in (1, 2, 3):
        s = sim.state(sim.touchdown_hat[foot])[0]
        new = np.array([sim.feet_x_hat[foot] - s[0], -s[1]])
        old = np.array([sim.feet_x_hat[foot - 1] - s[0], -s[1]])
        angle = math.degrees(math.acos(new @ old / np.linalg.norm(new) / np.linalg.norm(old)))
        assert angle == pytest.approx(fp.phi0_deg, abs=1e-9)
        assert np.hypot(*new) == pytest.approx(fp.k_hat, rel=1e-12)
        assert s[3] > 0.0  # grounded running: touch-down while the CoM rises


def test_si_conversion_scales_time_length_and_force():
    fp = fixed_point_at_gr(5.0, gr=1.6, phi0_deg=65.4)
    model = GaitModel(
        k_hat=5.0,
        policy="aperture",
        angle_deg=65.4,
        start_state=(fp.x_rel_hat, fp.y_hat, fp.gr, 0.0),
    )
    sim = simulate_gait(model, n_touchdowns=2)
    omega0, mass = 25.0, 0.2
    gait = BirdGait(sim, mass, omega0, x_offset_m=0.1, time_offset_s=-0.05)
    t_hat = 0.7
    t_s = t_hat / omega0 - 0.05
    position, velocity, acceleration = gait.com(np.array([t_s]))
    s = sim.state(t_hat)[0]
    length = 9.81 / omega0**2
    assert position[0, 0] == pytest.approx(s[0] * length + 0.1, rel=1e-12)
    assert velocity[0, 1] == pytest.approx(s[3] * length * omega0, rel=1e-12)
    # Newton: m a = sum of leg forces - m g
    force = sum(gait.leg_force_n(f, np.array([t_s]))[0] for f in range(len(sim.feet_x_hat)))
    assert mass * acceleration[0] == pytest.approx(force - np.array([0.0, mass * 9.81]), abs=1e-12)
    assert gait.rest_length_m == pytest.approx(5.0 * length)


def test_shortening_the_hind_leg_during_push_off_removes_energy():
    fp = fixed_point_at_gr(5.0, gr=1.6, phi0_deg=65.4)
    base = GaitModel(
        k_hat=5.0,
        policy="aperture",
        angle_deg=65.4,
        start_state=(fp.x_rel_hat, fp.y_hat, fp.gr, 0.0),
    )
    from dataclasses import replace

    sim = simulate_gait(
        replace(base, push_foot=0, push_fraction=-0.02, push_time_hat=0.3), n_touchdowns=2
    )
    t = sim.takeoff_hat[0] + 1e-3
    s = sim.state(t)[0]
    e = total_energy(s, [[sim.feet_x_hat[1], 0.0]], 5.0)
    assert e < fp.energy_hat - 1e-4


def test_lengthening_gait_closes_the_balanced_family_orbit():
    # the synth gait (scipy) and the BSLIP family's compiled map are independent integrations
    # of the same lengthening, damped legs: one period after the start the gait is back at the
    # balanced fixed point, relative to the new foot
    import math

    from pipeline.bslip import fixed_point_at_gr
    from pipeline.bslip.family.fixed_point import balanced_fixed_point
    from pipeline.bslip.family.model import FamilyParams
    from pipeline.synth.gait import GaitModel, simulate_gait

    base = fixed_point_at_gr(5.05, gr=1.5, phi0_deg=64.4)
    energy = base.y_hat + base.gr**2 / 2 + base.psi**2 / 2
    fp = balanced_fixed_point(
        FamilyParams(5.05, epsilon=0.07), angle_deg=64.4, energy_hat=energy,
        conservative=(base.x_rel_hat, base.y_hat, base.gr),
    )  # fmt: skip
    assert fp.status == "ok"
    z = fp.z
    model = GaitModel(
        k_hat=5.05, policy="aperture", angle_deg=64.4, start_state=(z[0], z[1], z[2], 0.0),
        lengthening=0.07, damping_hat=fp.params.c_hat, start_td_angle_deg=math.degrees(z[3]),
    )  # fmt: skip
    sim = simulate_gait(model, n_touchdowns=3, extra_time_hat=0.5)
    assert sim.status == "ok"
    s1 = sim.state([fp.period])[0]
    assert abs(s1[0] - sim.feet_x_hat[1] - z[0]) < 1e-8
    assert abs(s1[1] - z[1]) < 1e-8 and abs(s1[2] - z[2]) < 1e-8 and abs(s1[3]) < 1e-8
    assert sim.touchdown_angle_rad[1] == pytest.approx(z[3], abs=1e-8)
