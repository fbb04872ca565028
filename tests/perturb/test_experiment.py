"""Steps-to-fall runs: one constructed case per outcome, invariants, and the solver as a yardstick."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.bslip import fast
from pipeline.bslip.fixed_point import fixed_point
from pipeline.errors import DataError
from pipeline.perturb import kernel as K
from pipeline.perturb.experiment import RunOptions, run_from_state, steps_to_fall
from pipeline.perturb.rules import FALL_REASONS, Rules
from pipeline.settings import default_settings

# Grid values of the paper's domain sampled 8 per axis: k̂ = 2 + 8 i/7, Ê = 1.5 + 13.5 j/7.
K_HAT = [2.0 + 8.0 * i / 7.0 for i in range(8)]
ENERGY = [1.5 + 13.5 * j / 7.0 for j in range(8)]

QUAIL = {"k_hat": 5.3, "energy_hat": 10.0, "phi0_deg": 65.0}  # the solver's example point
QUAIL_TD_ANGLE = None


def _td_angle():
    global QUAIL_TD_ANGLE
    if QUAIL_TD_ANGLE is None:
        QUAIL_TD_ANGLE = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0).td_angle_deg
    return QUAIL_TD_ANGLE


def run(k_hat, phi0_deg, energy_hat, order="down-up", height=0.1, **rules):
    return steps_to_fall(
        k_hat,
        energy_hat=energy_hat,
        phi0_deg=phi0_deg,
        order=order,
        height_fraction=height,
        rules=Rules(**rules),
        options=RunOptions(),
    )


# --- one constructed case per outcome -----------------------------------------------------


def test_unperturbed_quail_orbit_reaches_the_cap_without_flight():
    r = run(5.3, 65.0, 10.0, height=0.0)
    assert (r.status, r.steps, r.fall_reason, r.first_flight_step, r.flights) == (
        "ok",
        50,
        None,
        None,
        0,
    )
    assert r.footholds == 50


def test_low_stiffness_point_survives_the_step_down_without_flight():
    r = run(K_HAT[0], 70.0, ENERGY[2])
    assert (r.steps, r.fall_reason, r.first_flight_step) == (50, None, None)


def test_step_down_makes_a_flight_phase_at_the_quail_point():
    r = run(**QUAIL)
    assert r.first_flight_step is not None and r.flights >= 1
    assert 1 <= r.first_flight_step <= r.steps + 1


@pytest.mark.parametrize(
    ("point", "order", "reason"),
    [
        ((K_HAT[4], 50.0, ENERGY[3]), "down-up", "backward"),
        ((K_HAT[3], 50.0, ENERGY[2]), "up-down", "backward"),
        ((K_HAT[5], 50.0, ENERGY[7]), "down-up", "tension_at_touchdown"),
        ((K_HAT[4], 45.0, ENERGY[3]), "down-up", "leading_leg_unloaded"),
        ((K_HAT[3], 80.0, ENERGY[5]), "down-up", "ground"),
        ((K_HAT[5], 45.0, ENERGY[6]), "down-up", "touchdown_impossible"),
    ],
)
def test_fixed_aperture_fall_reasons_are_reached(point, order, reason):
    r = run(*point, order=order)
    assert r.fall_reason == reason
    assert 0 <= r.steps < 50


def test_attack_step_down_foot_never_reaches_the_lowered_ground():
    # the CoM starts above the lowered touch-down height: the foot cannot rise through it
    r = steps_to_fall(
        5.3, energy_hat=10.0, alpha0_deg=_td_angle(), policy="attack", height_fraction=0.1
    )
    assert (r.steps, r.fall_reason, r.footholds) == (0, "touchdown_impossible", 0)


def test_attack_step_up_falls_without_ever_touching_down():
    r = steps_to_fall(
        5.3,
        energy_hat=10.0,
        alpha0_deg=_td_angle(),
        policy="attack",
        height_fraction=0.1,
        order="up-down",
    )
    assert r.fall_reason == "ground"
    assert r.footholds == 0 and r.flights == 1


def test_flight_not_allowed_ends_the_run_at_the_first_lift_off():
    free = run(**QUAIL)
    r = run(**QUAIL, allow_flight=False)
    assert r.fall_reason == "flight_not_allowed"
    assert r.first_flight_step == free.first_flight_step
    assert r.steps == free.first_flight_step - 1


def test_ltp_step_rule_stops_when_the_gait_has_no_single_support_ltp():
    r = run(**QUAIL, step_rule="ltp")
    assert r.fall_reason == "no_ltp"
    assert r.footholds > r.steps  # touch-downs continued, single-support LTPs did not


def test_no_touchdown_within_the_step_time_bound():
    r = steps_to_fall(
        **QUAIL, height_fraction=0.1, rules=Rules(), options=RunOptions(max_step_time=0.05)
    )
    assert (r.steps, r.fall_reason, r.footholds) == (0, "no_touchdown", 0)


def test_integration_failure_when_the_step_budget_is_tiny():
    r = steps_to_fall(
        **QUAIL, height_fraction=0.1, rules=Rules(), options=RunOptions(max_integrator_steps=2)
    )
    assert r.fall_reason == "integration_failure"


def test_inadmissible_start_state():
    r = run_from_state(
        0.0, 6.0, k_hat=5.3, energy_hat=10.0, policy="aperture", angle_rad=math.radians(65), order="down-up",
        height_fraction=0.1, rules=Rules(), options=RunOptions(),
    )  # fmt: skip
    assert (r.steps, r.fall_reason) == (0, "inadmissible_start")


def test_no_fixed_point_is_a_status_not_an_exception():
    r = steps_to_fall(2.0, energy_hat=1.5, phi0_deg=45.0)
    assert r.status != "ok" and r.steps is None


def test_every_fall_reason_has_a_message():
    from pipeline.perturb.rules import FALL_REASON_MESSAGES

    assert set(FALL_REASONS) == set(FALL_REASON_MESSAGES)


# --- the rules are wired --------------------------------------------------------------------


def test_leading_leg_swing_rule_removes_that_fall_reason():
    point = (K_HAT[4], 45.0, ENERGY[3])
    assert run(*point).fall_reason == "leading_leg_unloaded"
    assert run(*point, leading_leg_unloads="swing").fall_reason != "leading_leg_unloaded"


def test_unloading_touchdown_ignore_rule_removes_that_fall_reason():
    point = (K_HAT[5], 50.0, ENERGY[7])
    assert run(*point).fall_reason == "tension_at_touchdown"
    assert run(*point, unloading_touchdown="ignore").fall_reason != "tension_at_touchdown"


def test_wait_rule_removes_touchdown_impossible():
    point = (K_HAT[5], 45.0, ENERGY[6])
    assert run(*point, swing_foot_below_ground="wait").fall_reason != "touchdown_impossible"


def test_bad_rule_values_are_one_line_data_errors():
    with pytest.raises(DataError, match="step_rule"):
        Rules(step_rule="touchdowns")
    with pytest.raises(DataError, match="max_steps"):
        Rules(max_steps=0)
    with pytest.raises(DataError, match="order"):
        run(**QUAIL, order="sideways")


# --- invariants and independent paths --------------------------------------------------------


def _recorded(point=(5.3, 65.0, 10.0), **kwargs):
    k_hat, phi0_deg, energy_hat = point
    fp = fixed_point(k_hat, energy_hat=energy_hat, phi0_deg=phi0_deg)
    return fp, run_from_state(
        fp.x_rel_hat, fp.y_hat, k_hat=k_hat, energy_hat=energy_hat, policy="aperture",
        angle_rad=math.radians(phi0_deg), rules=Rules(**kwargs.pop("rules", {})), options=RunOptions(),
        record=True, **kwargs,
    )  # fmt: skip


def test_energy_is_conserved_over_the_uneven_ground():
    _, r = _recorded(order="down-up", height_fraction=0.1)
    rec = r.record
    times = np.linspace(0.0, rec.rec_cfg[-1, 7], 4000)
    s, c = rec.sample(times)
    energy = s[:, 1] + 0.5 * (s[:, 2] ** 2 + s[:, 3] ** 2)
    for on, xf, hf in ((c[:, 0], c[:, 1], c[:, 2]), (c[:, 3], c[:, 4], c[:, 5])):
        length = np.hypot(s[:, 0] - xf, s[:, 1] - hf)
        energy = energy + np.where(on > 0.5, 0.5 * (c[:, 6] - length) ** 2, 0.0)
    assert np.max(np.abs(energy - 10.0)) < 1e-8


def test_touchdowns_land_on_the_displaced_footholds_at_rest_length_and_aperture():
    _, r = _recorded(order="down-up", height_fraction=0.1, rules={"displaced_footholds": 2})
    rec = r.record
    td = np.flatnonzero(np.isin(rec.event_kind, (K.EV_TOUCHDOWN, K.EV_FLIGHT_TOUCHDOWN)))
    heights = rec.event_aux[td, 1]
    np.testing.assert_allclose(heights[:2], -0.53)
    np.testing.assert_allclose(heights[2:], 0.0)
    state = rec.event_state[td]
    length = np.hypot(state[:, 0] - rec.event_aux[td, 0], state[:, 1] - heights)
    np.testing.assert_allclose(length, 5.3, rtol=1e-12)
    # single-support touch-downs: the new leg sits phi0 ahead of the stance leg
    single = rec.event_kind[td] == K.EV_TOUCHDOWN
    prior_stance = [
        rec.rec_cfg[np.searchsorted(rec.rec_t0, rec.event_time[i]) - 1, 1:3] for i in td[single]
    ]
    for i, (xs, hs) in zip(td[single], prior_stance, strict=True):
        s = rec.event_state[i]
        stance = math.pi - math.atan2(s[1] - hs, s[0] - xs)
        new = math.pi - math.atan2(s[1] - rec.event_aux[i, 1], s[0] - rec.event_aux[i, 0])
        assert stance - new == pytest.approx(math.radians(65.0), abs=1e-9)


@pytest.mark.parametrize("order", ["down-up", "up-down"])
def test_length_unit_height_displaces_the_foothold_by_the_fraction_not_by_the_leg(order):
    # h = 0.1 length units at k̂ 5.3 is 0.1 / 5.3 of the leg: the same footholds, so the
    # same run, as the leg-relative reading at that fraction
    _, r = _recorded(order=order, height_fraction=0.1, rules={"height_reference": "length_unit"})
    _, same = _recorded(order=order, height_fraction=0.1 / 5.3)
    _, leg = _recorded(order=order, height_fraction=0.1)
    rec = r.record
    td = np.flatnonzero(np.isin(rec.event_kind, (K.EV_TOUCHDOWN, K.EV_FLIGHT_TOUCHDOWN)))
    sign = -1.0 if order == "down-up" else 1.0
    assert rec.event_aux[td[0], 1] == pytest.approx(sign * 0.1, abs=1e-15)
    np.testing.assert_allclose(rec.event_aux[td[1:], 1], 0.0)
    assert (r.steps, r.fall_reason, r.first_flight_step) == (
        same.steps,
        same.fall_reason,
        same.first_flight_step,
    )
    leg_td = np.flatnonzero(np.isin(leg.record.event_kind, (K.EV_TOUCHDOWN, K.EV_FLIGHT_TOUCHDOWN)))
    assert leg.record.event_aux[leg_td[0], 1] == pytest.approx(sign * 0.53, abs=1e-12)


def test_unperturbed_ltps_follow_the_solvers_poincare_map():
    fp, r = _recorded(
        order="down-up", height_fraction=0.0, rules={"step_rule": "ltp", "max_steps": 6}
    )
    rec = r.record
    ltp = np.flatnonzero(rec.event_kind == K.EV_LTP)
    ours = np.column_stack(
        [rec.event_state[ltp, 0] - rec.event_aux[ltp, 0], rec.event_state[ltp, 1]]
    )
    options = RunOptions()
    ev = (np.zeros(16, dtype=np.int64), np.zeros(16), np.zeros((16, 4)), np.zeros((16, 2)))
    state = np.array([fp.x_rel_hat, fp.y_hat])
    out = np.empty(2)
    for k in range(len(ours)):
        status, _ = fast.poincare_map_nb(
            state[0], state[1], 10.0, 0, math.radians(65.0), 5.3, True, options.rtol, options.atol,
            options.max_step_time, options.max_step_size, options.max_integrator_steps, out, *ev,
        )  # fmt: skip
        assert status == fast.OK
        state = out.copy()
        np.testing.assert_allclose(ours[k], state, atol=1e-9)


@pytest.mark.parametrize("order", ["down-up", "up-down"])
def test_first_step_onto_a_displaced_foothold_matches_the_solvers_step_kernel(order):
    # the solver's kernel takes one ground height for the step's touch-down: the same physics.
    # A small level change keeps the single-support LTP (at 0.1 l0 it moves into double support)
    point = (5.3, 65.0, 10.0)
    fp, r = _recorded(
        point,
        order=order,
        height_fraction=0.01,
        rules={"step_rule": "ltp", "displaced_footholds": 3},
    )
    rec = r.record
    first_ltp = np.flatnonzero(rec.event_kind == K.EV_LTP)[0]
    options = RunOptions()
    h_next = (-0.01 if order == "down-up" else 0.01) * point[0]
    speed = fast.ltp_speed(fp.x_rel_hat, fp.y_hat, point[2], point[0])
    end = np.empty(4)
    ev = (np.zeros(16, dtype=np.int64), np.zeros(16), np.zeros((16, 4)), np.zeros((16, 2)))
    empty = (np.zeros(0), np.zeros(0), np.zeros((0, 4)), np.zeros((0, 7, 4)), np.zeros((0, 8)))
    status, *_ = fast.step(
        np.array([fp.x_rel_hat, fp.y_hat, speed, 0.0]), 0.0, 0.0, h_next, 0, math.radians(point[1]), point[0], True,
        fast.MODE_MAP, options.rtol, options.atol, options.max_step_time, options.max_step_size,
        options.max_integrator_steps, end, *ev, *empty,
    )  # fmt: skip
    assert status == fast.OK
    np.testing.assert_allclose(rec.event_state[first_ltp], end, atol=1e-9)


def test_runs_are_reproducible():
    a = run(**QUAIL)
    b = run(**QUAIL)
    assert a == b


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    height=st.floats(min_value=0.0, max_value=0.15),
    order=st.sampled_from(["down-up", "up-down"]),
    n_displaced=st.integers(min_value=0, max_value=4),
)
def test_energy_is_conserved_for_any_level_change(height, order, n_displaced):
    _, r = _recorded(
        order=order,
        height_fraction=height,
        rules={"displaced_footholds": n_displaced, "max_steps": 8},
    )
    rec = r.record
    s, c = rec.sample(np.linspace(0.0, rec.rec_cfg[-1, 7], 800))
    energy = s[:, 1] + 0.5 * (s[:, 2] ** 2 + s[:, 3] ** 2)
    for on, xf, hf in ((c[:, 0], c[:, 1], c[:, 2]), (c[:, 3], c[:, 4], c[:, 5])):
        energy = energy + np.where(
            on > 0.5, 0.5 * (c[:, 6] - np.hypot(s[:, 0] - xf, s[:, 1] - hf)) ** 2, 0.0
        )
    assert np.max(np.abs(energy - 10.0)) < 1e-8


def test_run_options_default_to_the_packaged_settings():
    from_settings = RunOptions.from_settings(default_settings())
    assert RunOptions() == from_settings
    changed = default_settings().with_overrides({"solver": {"max_events": 9}}, source="test")
    assert RunOptions.from_settings(changed) == RunOptions(max_events=9)
