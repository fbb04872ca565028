"""Poincaré map and symmetric residual: every failure status, both paths, residual roots."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from pipeline.bslip import constants as C
from pipeline.bslip import fast, reference
from pipeline.bslip.fixed_point import fixed_point
from pipeline.bslip.poincare import poincare_map, symmetric_residual

K = 5.3


def _both_paths(state, policy, angle_deg, *, mode=0, t_max=30.0, flight=True, h_next=0.0):
    """Status names of one step from ``state`` on the fast and the reference path."""
    n = 16
    logs = (np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros((n, 4)), np.zeros((n, 2)))
    empty = (np.empty(0), np.empty(0), np.empty((0, 4)), np.empty((0, 7, 4)), np.empty((0, 8)))
    out = np.empty(4)
    code = fast.step(
        np.asarray(state, float), 0.0, 0.0, h_next, policy, math.radians(angle_deg), K, flight,
        mode, 1e-11, 1e-12, t_max, 0.1, 100000, out, *logs, *empty,
    )[0]  # fmt: skip
    ref = reference.step(
        state, 0.0, 0.0, h_next, policy_code=policy, angle=math.radians(angle_deg), l0=K,
        allow_flight=flight, mode=mode, t_max=t_max, h_max=0.1,
    )  # fmt: skip
    return C.STATUS_NAMES[code], C.STATUS_NAMES[ref.status]


# (state, policy code, angle deg, mode, t_max, expected); states found by a random search
# over single-support states and kept here as constructed cases.
CASES = {
    C.FALL: ([-1.0, 4.0, 0.05, 0.0], 0, 65.0, 0, 30.0),  # CoM behind the foot, too slow
    C.TENSION_AT_TOUCHDOWN: ([0.0, 5.0, 1.0, 1.0], 1, 80.0, 0, 30.0),  # steep rise at TD
    C.TOUCHDOWN_IMPOSSIBLE: ([0.0, 4.0, 3.0, 0.0], 1, 20.0, 0, 30.0),  # attack foot above ground
    C.NO_TOUCHDOWN: ([0.0, 4.02, 3.2, 0.0], 0, 65.0, 0, 0.1),  # time bound before TD
    C.NO_LTP: ([0.0, 4.0209, 3.2128, 0.0], 0, 65.0, 0, 1.2),  # time bound after TO, before LTP
    C.LEADING_LEG_UNLOADED: ([-1.4213, 2.8923, 1.2212, -0.6497], 0, 40.833, 0, 30.0),
    C.NO_MIDPOINT: ([-0.7189, 3.2402, 1.1889, -1.6091], 1, 62.294, 1, 30.0),
    C.INADMISSIBLE_STATE: ([0.0, 5.5, 1.0, 0.0], 0, 65.0, 0, 30.0),  # leg longer than rest length
}


@pytest.mark.parametrize("expected", sorted(CASES))
def test_constructed_case_reaches_its_status_on_both_paths(expected):
    state, policy, angle, mode, t_max = CASES[expected]
    assert _both_paths(state, policy, angle, mode=mode, t_max=t_max) == (expected, expected)


def test_natural_no_touchdown_and_no_ltp_cases():
    # CoM rising steeply far below: the aperture swing foot never reaches the ground
    assert _both_paths([-0.3295, 2.9057, 1.3637, 1.997], 0, 60.169) == (C.NO_TOUCHDOWN,) * 2
    assert _both_paths([0.9181, 4.2649, 1.4827, 1.0432], 0, 51.277) == (C.NO_LTP,) * 2


def test_flight_not_allowed_and_the_same_step_with_flight():
    # at k 8, phi0 70, E 12 the orbits near the LTP lift off after take-off
    kw = dict(k_hat=8.0, energy_hat=12.0, phi0_deg=70.0)
    free = poincare_map(0.0, 6.29, **kw)
    assert free.status == C.OK and not free.grounded_running
    assert [e[0] for e in free.events] == ["liftoff", "flight_touchdown", "ltp"]
    assert poincare_map(0.0, 6.29, allow_flight=False, **kw).status == C.FLIGHT_NOT_ALLOWED
    ref = poincare_map(0.0, 6.29, allow_flight=False, path="reference", **kw)
    assert ref.status == C.FLIGHT_NOT_ALLOWED


def test_integration_failure_when_the_step_budget_is_exhausted():
    r = poincare_map(0.0, 4.02, k_hat=K, energy_hat=10.0, phi0_deg=65.0, max_steps=3)
    assert r.status == C.INTEGRATION_FAILURE
    assert math.isnan(r.x_rel_hat)


def test_negative_kinetic_energy_is_inadmissible_on_both_paths():
    for path in ("fast", "reference"):
        r = poincare_map(0.0, 4.0, k_hat=K, energy_hat=4.0, phi0_deg=65.0, path=path)
        assert r.status == C.INADMISSIBLE_STATE


def test_grounded_running_step_and_result_dict():
    r = poincare_map(0.0, 4.0209, k_hat=K, energy_hat=10.0, phi0_deg=65.0)
    assert r.grounded_running
    d = r.to_dict()
    assert d["status"] == "ok" and [e["event"] for e in d["events"]] == [
        "touchdown",
        "takeoff",
        "ltp",
    ]


def test_map_paths_agree_on_an_arbitrary_state():
    kw = dict(k_hat=K, energy_hat=10.0, phi0_deg=65.0)
    a = poincare_map(0.03, 3.95, **kw)
    b = poincare_map(0.03, 3.95, path="reference", **kw)
    assert a.status == b.status == C.OK
    assert abs(a.x_rel_hat - b.x_rel_hat) < 1e-8 and abs(a.y_hat - b.y_hat) < 1e-8


@pytest.mark.parametrize(
    ("k", "phi0", "e"), [(5.3, 65.0, 10.0), (4.0, 71.25, 6.9), (8.0, 53.75, 12.3), (2.0, 80.0, 9.6)]
)
def test_roots_of_the_symmetric_residual_are_the_newton_fixed_points(k, phi0, e):
    fp = fixed_point(k, energy_hat=e, phi0_deg=phi0, newton_tolerance=1e-12)
    assert fp.ok

    def r(y):
        res = symmetric_residual(y, k_hat=k, energy_hat=e, phi0_deg=phi0)
        assert res.status == C.OK and res.rising
        return res.residual

    root = brentq(r, fp.y_hat - 0.02, fp.y_hat + 0.02, xtol=1e-14)
    assert abs(root - fp.y_hat) < 1e-8
    ref = symmetric_residual(fp.y_hat, k_hat=k, energy_hat=e, phi0_deg=phi0, path="reference")
    assert ref.status == C.OK and abs(ref.residual) < 1e-8


def test_step_size_cap_keeps_a_touchdown_that_a_long_step_would_skip():
    # the attack TD height y - l0 sin(alpha0) crosses zero up and (past the unloaded leg)
    # down again within ~0.3 time units here; uncapped scipy steps jumped over both
    # crossings and reported a lift-off instead (found by the cross-path tests)
    kw = dict(k_hat=10.0, energy_hat=12.3, policy="attack", alpha0_deg=62.426341775126346)
    for path in ("fast", "reference"):
        r = poincare_map(0.0, 8.398619436839454, path=path, **kw)
        assert r.status == C.OK
        assert [e[0] for e in r.events] == ["touchdown", "takeoff", "ltp"]


def test_barely_compressed_new_leg_unloads_at_the_right_time_on_both_paths():
    # the attack TD compresses the new leg at only 0.015 l0 per unit time; the hind leg takes
    # off 0.023 later and the new leg unloads 0.006 after that (flight): an event that
    # starts at zero must be found where the leg returns to rest length, not at the start
    kw = dict(k_hat=5.792445082736656, energy_hat=9.964996597086776, policy="attack",
              alpha0_deg=52.066286919704)  # fmt: skip
    results = [
        poincare_map(0.1754691370672845, 1.9650675821732262, path=p, **kw)
        for p in ("fast", "reference")
    ]
    for r in results:
        assert r.status == C.OK
        assert [e[0] for e in r.events][:3] == ["touchdown", "takeoff", "liftoff"]
    assert abs(results[0].events[2][1] - results[1].events[2][1]) < 1e-8
    assert abs(results[0].x_rel_hat - results[1].x_rel_hat) < 1e-8


def test_paths_agree_on_random_states_across_the_domain():
    # seeded random LTP states over the paper's domain, both policies, flight allowed:
    # the same status, the same event sequence and (if ok) the same next state
    from pipeline.bslip.model import ltp_height_bounds

    rng = np.random.default_rng(23)
    compared = 0
    while compared < 120:
        k, phi0, e = rng.uniform(2, 10), rng.uniform(45, 80), rng.uniform(1.5, 15)
        bounds = ltp_height_bounds(k, e)
        if bounds is None:
            continue
        y, x = rng.uniform(*bounds), rng.uniform(-0.3, 0.3)
        if rng.integers(0, 2) == 0:
            kw = dict(k_hat=k, energy_hat=e, phi0_deg=phi0)
        else:
            kw = dict(k_hat=k, energy_hat=e, policy="attack", alpha0_deg=rng.uniform(30, 70))
        a = poincare_map(x, y, **kw)
        b = poincare_map(x, y, path="reference", **kw)
        assert a.status == b.status, (x, y, kw)
        assert [ev[0] for ev in a.events] == [ev[0] for ev in b.events], (x, y, kw)
        if a.status == C.OK:
            assert abs(a.x_rel_hat - b.x_rel_hat) < 1e-8 and abs(a.y_hat - b.y_hat) < 1e-8
        compared += 1
