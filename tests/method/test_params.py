"""Template parameters of a stance: a simulated linear-spring stance returns its k, k_hat, psi, GR."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from pipeline.method.params import lowest_point, stance_parameters

G = 9.81


def slip_stance(*, k=118.0, m=0.2, l0=0.1, alpha0_deg=65.0, vx=0.6, vy=-0.1, fs=1000.0):
    """A planar spring-mass stance (paper eqs. 1-2, one leg), sampled at ``fs``.

    Returns sampled time, CoM (n, 3), velocity (n, 3), GRF (n, 3), the foot point
    (n, 3) and the exact LTP state from the integrator's dense output.
    """
    a = math.radians(alpha0_deg)
    foot = np.array([l0 * math.cos(a), 0.0])

    def rhs(t, s):
        d = s[:2] - foot
        length = math.hypot(*d)
        f = k * (l0 - length) / m
        return [s[2], s[3], f * d[0] / length, f * d[1] / length - G]

    def takeoff(t, s):
        return math.hypot(*(s[:2] - foot)) - l0

    def lowest(t, s):
        return s[3]

    takeoff.terminal, takeoff.direction = True, 1
    lowest.direction = 1
    sol = solve_ivp(
        rhs,
        (0, 1),
        [0.0, l0 * math.sin(a), vx, vy],
        events=[takeoff, lowest],
        rtol=1e-11,
        atol=1e-13,
        dense_output=True,
    )
    t_to = float(sol.t_events[0][0])
    t_ltp = float(sol.t_events[1][0])
    # samples strictly inside the stance plus a little swing either side (GRF zero there)
    time = np.arange(-0.01, t_to + 0.01, 1.0 / fs)
    inside = (time >= 0) & (time <= t_to)
    state = np.zeros((time.size, 4))
    state[inside] = sol.sol(time[inside]).T
    for mask, t_ref in ((time < 0, 0.0), (time > t_to, t_to)):  # ballistic outside stance
        s_ref = sol.sol(t_ref)
        dt = time[mask] - t_ref
        state[mask] = np.column_stack(
            [
                s_ref[0] + s_ref[2] * dt,
                s_ref[1] + s_ref[3] * dt - G * dt**2 / 2,
                np.full(dt.size, s_ref[2]),
                s_ref[3] - G * dt,
            ]
        )
    com = np.column_stack([state[:, 0], state[:, 1], np.zeros(time.size)])
    velocity = np.column_stack([state[:, 2], state[:, 3], np.zeros(time.size)])
    d = com[:, :2] - foot
    length = np.hypot(d[:, 0], d[:, 1])
    magnitude = np.where(inside, k * (l0 - length), 0.0)
    grf = np.column_stack(
        [magnitude * d[:, 0] / length, magnitude * d[:, 1] / length, np.zeros(time.size)]
    )
    s_ltp = sol.sol(t_ltp)
    l_ltp = math.hypot(s_ltp[0] - foot[0], s_ltp[1])
    truth = {
        "t_to": t_to,
        "t_ltp": t_ltp,
        "k": k,
        "l0": l0,
        "k_hat": k * l0 / (m * G),
        "psi": k * (l0 - l_ltp) / (m * G),
        "gr": s_ltp[2] * math.sqrt(k / m) / G,
        "speed": (sol.sol(t_to)[0] - 0.0) / t_to,
    }
    foot3 = np.tile([foot[0], 0.0, 0.0], (time.size, 1))
    return time, com, velocity, grf, foot3, truth


def run_stance(time, com, velocity, grf, foot, truth, m=0.2, **kwargs):
    return stance_parameters(
        time,
        plate=1,
        leg="left",
        touchdown_s=0.0,
        takeoff_s=truth["t_to"],
        com=com,
        com_velocity=velocity,
        foot=foot,
        grf=grf,
        single_support=np.ones(time.size, bool),
        mass_kg=m,
        gravity_m_s2=G,
        **kwargs,
    )


@pytest.mark.parametrize(
    ("k", "alpha0_deg", "vx"), [(118.0, 65.0, 0.6), (200.0, 70.0, 0.5), (150.0, 60.0, 0.8)]
)
def test_linear_spring_stance_returns_its_k_k_hat_psi_and_gr(k, alpha0_deg, vx):
    sampled = slip_stance(k=k, alpha0_deg=alpha0_deg, vx=vx)
    truth = sampled[-1]
    p = run_stance(*sampled)
    assert p.status == "ok"
    assert p.l_td_m == pytest.approx(truth["l0"], rel=1e-5)
    assert p.l_to_m == pytest.approx(truth["l0"], rel=1e-5)
    assert p.midstance_s == pytest.approx(truth["t_ltp"], abs=2e-4)
    assert p.k_n_per_m == pytest.approx(truth["k"], rel=2e-4)
    assert p.k_hat == pytest.approx(truth["k_hat"], rel=2e-4)
    assert p.psi == pytest.approx(truth["psi"], rel=1e-4)
    assert p.gr == pytest.approx(truth["gr"], rel=1e-4)
    assert p.speed_m_s == pytest.approx(truth["speed"], rel=1e-6)
    # the paper's identities: k_hat equals l0_hat, psi equals k (l0 - l) / (m g)
    assert p.k_hat == pytest.approx(p.omega0_rad_s**2 * p.l0_m / G, rel=1e-12)
    assert p.psi == pytest.approx(p.k_n_per_m * p.delta_l_m / (0.2 * G), rel=1e-12)


def test_midstance_is_only_searched_in_single_support():
    time, com, velocity, grf, foot, truth = slip_stance()
    single = time > truth["t_ltp"] + 0.02  # pretend double support covers the LTP
    p = stance_parameters(
        time,
        plate=1,
        leg="left",
        touchdown_s=0.0,
        takeoff_s=truth["t_to"],
        com=com,
        com_velocity=velocity,
        foot=foot,
        grf=grf,
        single_support=single,
        mass_kg=0.2,
        gravity_m_s2=G,
    )
    assert p.status == "CoM lowest at an edge of single support (no LTP there)"
    # computed at the lowest point of the single-support samples: its first sample
    assert p.midstance_s == pytest.approx(time[single][0])
    assert p.k_n_per_m > 0 and math.isfinite(p.k_hat)


def test_stance_without_single_support_has_no_spring_parameters():
    time, com, velocity, grf, foot, truth = slip_stance()
    p = stance_parameters(
        time,
        plate=1,
        leg="left",
        touchdown_s=0.0,
        takeoff_s=truth["t_to"],
        com=com,
        com_velocity=velocity,
        foot=foot,
        grf=grf,
        single_support=np.zeros(time.size, bool),
        mass_kg=0.2,
        gravity_m_s2=G,
    )
    assert p.status == "no single support in this stance"
    assert math.isnan(p.k_n_per_m) and math.isnan(p.psi)


def test_leg_that_does_not_shorten_is_flagged_not_given_a_negative_stiffness():
    time, com, velocity, grf, foot, truth = slip_stance()
    foot = foot.copy()
    foot[:, 1] = (
        -0.2 * (time - truth["t_ltp"]) ** 2
    )  # contrived foot making the leg longest at midstance
    foot[:, 1] -= 0.05 * np.exp(-(((time - truth["t_ltp"]) / 0.01) ** 2))
    p = run_stance(time, com, velocity, grf, foot, truth)
    assert p.status.startswith("leg does not shorten")
    assert math.isnan(p.k_n_per_m)


def test_lowest_point_refines_between_samples():
    t = np.linspace(0, 1, 101)
    assert lowest_point(t, (t - 0.4237) ** 2, np.ones(101, bool)).time_s == pytest.approx(
        0.4237, abs=1e-12
    )
    edge = lowest_point(t, t, np.ones(101, bool))
    assert not edge.interior and edge.time_s == 0.0


def test_midstance_is_the_turning_point_even_when_the_mask_runs_on_to_a_lower_end():
    # Single support that (from a late or missed kinematic touch-down of the next
    # foot) runs on to the stance's end, where the CoM has fallen below its LTP again:
    # the LTP is the interior turning point, not the lower end (synthetic trial
    # S2013_T004, plate 2, had "leg does not shorten" and psi -98 % from this).
    t = np.linspace(0.0, 0.2, 201)
    height = 0.08 - 0.01 * np.sin(2 * np.pi * (t - 0.01) / 0.16)  # LTP at t = 0.05
    height[t > 0.17] -= 0.05 * (t[t > 0.17] - 0.17)  # and lower still at the end
    assert np.argmin(height) == t.size - 1  # the end is the lowest sample
    mid = lowest_point(t, height, np.ones(t.size, bool))
    assert mid.interior and mid.time_s == pytest.approx(0.05, abs=2e-4)
    # a CoM falling (or rising) all through single support has no LTP: still flagged
    assert not lowest_point(t, -t, np.ones(t.size, bool)).interior


@settings(max_examples=15, deadline=None)
@given(dx=st.floats(-3, 3), dy=st.floats(-1, 1), dz=st.floats(-1, 1), dt=st.floats(-50, 50))
def test_parameters_are_invariant_to_lab_translation_and_time_shift(dx, dy, dz, dt):
    time, com, velocity, grf, foot, truth = SAMPLED
    base = run_stance(time, com, velocity, grf, foot, truth)
    shift = np.array([dx, dy, dz])
    moved = stance_parameters(
        time + dt,
        plate=1,
        leg="left",
        touchdown_s=dt,
        takeoff_s=truth["t_to"] + dt,
        com=com + shift,
        com_velocity=velocity,
        foot=foot + shift,
        grf=grf,
        single_support=np.ones(time.size, bool),
        mass_kg=0.2,
        gravity_m_s2=G,
    )
    for name in ("k_n_per_m", "k_hat", "psi", "gr", "l0_m", "speed_m_s"):
        assert getattr(moved, name) == pytest.approx(getattr(base, name), rel=1e-6), name
    assert moved.midstance_s - dt == pytest.approx(base.midstance_s, abs=1e-6)


SAMPLED = slip_stance()
