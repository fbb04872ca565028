"""Compiled kernels: equations of motion, energy, translation invariance, nopython callability."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from pipeline.bslip import fast
from pipeline.bslip.model import ltp_speed, total_energy

K, E, PHI0 = 5.3, 10.0, math.radians(65.0)
Y_STAR = 4.020911871704  # near the fixed point; the tests below do not need it exact


def _logs(n=16):
    return np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros((n, 4)), np.zeros((n, 2))


def _no_rec():
    return np.empty(0), np.empty(0), np.empty((0, 4)), np.empty((0, 7, 4)), np.empty((0, 8))


def _step(
    state, x_foot=0.0, h_foot=0.0, h_next=0.0, policy=0, angle=PHI0, flight=True, mode=0, tmax=30.0
):
    out = np.empty(4)
    logs = _logs()
    res = fast.step(
        np.asarray(state, float), x_foot, h_foot, h_next, policy, angle, K, flight, mode,
        1e-11, 1e-12, tmax, 0.1, 100000, out, *logs, *_no_rec(),
    )  # fmt: skip
    return res, out, logs


def _potential(x, y, cfg):
    v = y
    for on, xf, hf in ((cfg[0], cfg[1], cfg[2]), (cfg[3], cfg[4], cfg[5])):
        if on > 0.5:
            v += (cfg[6] - math.hypot(x - xf, y - hf)) ** 2 / 2
    return v


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    x=st.floats(-1.0, 1.0), y=st.floats(3.0, 5.0), xb=st.floats(1.5, 3.0), hb=st.floats(-0.3, 0.3),
    both=st.booleans(),
)  # fmt: skip
def test_rhs_is_minus_gradient_of_the_potential(x, y, xb, hb, both):
    cfg = np.array([1.0, 0.0, 0.0, 1.0 if both else 0.0, xb, hb, K])
    out = np.empty(4)
    fast.rhs(np.array([x, y, 0.7, -0.2]), cfg, out)
    d = 1e-6
    gx = (_potential(x + d, y, cfg) - _potential(x - d, y, cfg)) / (2 * d)
    gy = (_potential(x, y + d, cfg) - _potential(x, y - d, cfg)) / (2 * d)
    assert out[0] == 0.7 and out[1] == -0.2
    assert math.isclose(out[2], -gx, abs_tol=1e-7) and math.isclose(out[3], -gy, abs_tol=1e-7)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(dy=st.floats(-0.3, 0.3), dx=st.floats(-0.05, 0.05))
def test_energy_is_conserved_at_every_event(dy, dx):
    y = Y_STAR + dy
    speed = ltp_speed(dx, y, E, K)
    (status, n_ev, _, _), _out, (kind, _t, state, aux) = _step([dx, y, speed, 0.0])
    assert status == fast.OK
    feet = [[0.0, 0.0]]
    for i in range(n_ev):
        if kind[i] in (fast.EV_TOUCHDOWN, fast.EV_FLIGHT_TOUCHDOWN):
            new_foot = [aux[i, 0], aux[i, 1]]
        # at every event the changing leg is at rest length, so the energy is the same
        # with or without it
        energy = float(total_energy(state[i], feet, K))
        assert math.isclose(energy, E, rel_tol=1e-9), (i, kind[i], energy)
        if kind[i] == fast.EV_TOUCHDOWN:
            feet = [feet[-1], new_foot]
        elif kind[i] == fast.EV_TAKEOFF:
            feet = [feet[-1]]
        elif kind[i] == fast.EV_LIFTOFF:
            feet = np.empty((0, 2))
        elif kind[i] == fast.EV_FLIGHT_TOUCHDOWN:
            feet = [new_foot]


@settings(max_examples=25, deadline=None, derandomize=True)
@given(shift=st.floats(-50.0, 50.0), dy=st.floats(-0.2, 0.2), dx=st.floats(-0.05, 0.05))
def test_step_is_invariant_to_an_x_translation(shift, dy, dx):
    y = Y_STAR + dy
    s0 = [dx, y, ltp_speed(dx, y, E, K), 0.0]
    (st0, n0, t0, _), out0, _logs0 = _step(s0)
    (st1, n1, t1, _), out1, _logs1 = _step([dx + shift, y, s0[2], 0.0], x_foot=shift)
    assert st0 == st1 and n0 == n1
    assert math.isclose(t0, t1, rel_tol=1e-8, abs_tol=1e-8)
    np.testing.assert_allclose(out1[0] - shift, out0[0], atol=1e-8)
    np.testing.assert_allclose(out1[1:], out0[1:], atol=1e-8)


def test_touchdown_on_raised_ground_lands_on_that_height_and_conserves_energy():
    speed = ltp_speed(0.0, Y_STAR, E, K)
    (status, n_ev, _, _), out, (kind, _t, state, aux) = _step([0.0, Y_STAR, speed, 0.0], h_next=0.3)
    assert kind[0] == fast.EV_TOUCHDOWN and aux[0, 1] == 0.3
    td = state[0]
    # the new leg has exactly rest length at touch-down
    assert math.isclose(math.hypot(td[0] - aux[0, 0], td[1] - 0.3), K, rel_tol=1e-12)
    # aperture rule: new leg at alpha - phi0
    alpha = math.pi - math.atan2(td[1], td[0])
    new = math.pi - math.atan2(td[1] - 0.3, td[0] - aux[0, 0])
    assert math.isclose(alpha - new, PHI0, abs_tol=1e-9)
    if status == fast.OK:
        last_foot = [[aux[n_ev - 1, 0], aux[n_ev - 1, 1]]]
        assert math.isclose(float(total_energy(out, last_foot, K)), E, rel_tol=1e-9)


@njit(cache=True)
def _jitted_caller(y):
    # the maps write loops like this one: the kernels must be nopython-callable
    kind = np.zeros(8, dtype=np.int64)
    t = np.zeros(8)
    st = np.zeros((8, 4))
    aux = np.zeros((8, 2))
    total = 0.0
    for i in range(3):
        _status, r, _rising = fast.symmetric_residual_nb(
            y + 0.01 * i,
            10.0,
            0,
            math.radians(65.0),
            5.3,
            1e-11,
            1e-12,
            30.0,
            0.1,
            100000,
            kind,
            t,
            st,
            aux,
        )
        total += r
    return total


def test_kernels_are_callable_from_other_numba_code():
    value = _jitted_caller(Y_STAR)
    assert math.isfinite(value)


def test_dense_output_matches_a_separate_integration():
    # the recorded dense output at an interior time equals a step-by-step integration to that time
    speed = ltp_speed(0.0, Y_STAR, E, K)
    cap = 2000
    rec = (
        np.zeros(cap),
        np.zeros(cap),
        np.zeros((cap, 4)),
        np.zeros((cap, 7, 4)),
        np.zeros((cap, 8)),
    )
    out = np.empty(4)
    logs = _logs()
    _status, _n_ev, _t_end, _n_rec = fast.step(
        np.array([0.0, Y_STAR, speed, 0.0]), 0.0, 0.0, 0.0, 0, PHI0, K, True, 0, 1e-11, 1e-12,
        30.0, 0.1, 100000, out, *logs, *rec,
    )  # fmt: skip
    t0, h, y0, F, cfg = rec
    i = 3  # a single-support step before touch-down
    assert cfg[i, 3] == 0.0
    mid = np.empty(4)
    fast.dense_eval(F[i], y0[i], 0.5, mid)
    from scipy.integrate import solve_ivp

    def f(t, s):
        d = np.empty(4)
        fast.rhs(s, cfg[i, :7], d)
        return d

    ref = solve_ivp(
        f, (t0[i], t0[i] + 0.5 * h[i]), y0[i], method="DOP853", rtol=1e-13, atol=1e-14
    ).y[:, -1]
    np.testing.assert_allclose(mid, ref, atol=1e-10)


def test_one_integrator_step_and_its_dense_output_equal_scipys_dop853():
    # the stage loop over the tableau's non-zero coefficients against scipy's own DOP853
    # (its tableau, stage sums and dense output written independently), in double support
    from scipy.integrate import DOP853

    cfg = np.array([1.0, -0.4, 0.0, 1.0, 0.9, 0.05, K])
    state = np.array([0.1, 4.1, 1.2, -0.3])

    def f(t, s):
        d = np.empty(4)
        fast.rhs(s, cfg, d)
        return d

    h = 0.05
    solver = DOP853(f, 0.0, state, 1.0, rtol=1e-3, atol=1e-3, first_step=h, max_step=h)
    solver.step()
    assert solver.t == h  # accepted at the requested size
    stages = np.zeros((16, 4))
    y_new = np.empty(4)
    fast._rk_step(state, f(0.0, state), h, cfg, stages, y_new, np.empty(4))
    np.testing.assert_allclose(y_new, solver.y, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(stages[:13], solver.K, rtol=1e-13, atol=1e-14)
    coefficients = np.empty((7, 4))
    fast._dense_coefficients(state, y_new, h, cfg, stages, coefficients, np.empty(4))
    dense = solver.dense_output()
    for theta in (0.25, 0.5, 0.9):
        value = np.empty(4)
        fast.dense_eval(coefficients, state, theta, value)
        np.testing.assert_allclose(value, dense(theta * h), rtol=1e-13, atol=1e-14)
