"""The --fail variants' gaits: the walk and the run are steady (periodic), the push-off brakes or drives."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.synth.failures import margin_ok, running_model, walking_model
from pipeline.synth.gait import simulate_gait


def test_walking_model_is_a_periodic_vaulting_gait():
    model = walking_model(k_hat=12.0, alpha0_deg=62.0, speed_hat=1.0)
    assert model is not None
    sim = simulate_gait(model, n_touchdowns=3, extra_time_hat=1.0)
    assert sim.status == "ok"
    # single-support apex of the next foot repeats the start: x̂_rel = 0 with ŷ' = 0 and the same height
    from scipy.optimize import brentq

    for foot in (1, 2):
        t = brentq(
            lambda tt, x=sim.feet_x_hat[foot]: sim.state(tt)[0, 0] - x,
            sim.takeoff_hat[foot - 1],
            sim.touchdown_hat[foot + 1],
        )
        s = sim.state(t)[0]
        assert s[1] == pytest.approx(model.start_state[1], abs=1e-7)
        assert s[3] == pytest.approx(0.0, abs=1e-7)
        assert s[2] == pytest.approx(model.start_state[2], abs=1e-7)
    # vaulting: the leg force at the apex is below body weight (psi < 1)
    force = sim.leg_force_hat(0, np.array([0.0]))[0]
    assert force[1] < 1.0


def test_running_model_is_periodic_with_the_requested_flight():
    flight = 0.6
    model = running_model(k_hat=5.0, gr=1.8, flight_hat=flight)
    assert model is not None
    sim = simulate_gait(model, n_touchdowns=3, extra_time_hat=0.5, max_phase_time_hat=20.0)
    assert sim.status == "ok"
    for foot in (0, 1, 2):
        assert sim.touchdown_hat[foot + 1] - sim.takeoff_hat[foot] == pytest.approx(
            flight, abs=1e-7
        )
    steps = np.diff(sim.feet_x_hat[:4])
    assert np.allclose(steps, steps[0], atol=1e-7)


def test_margins_require_exactly_one_clear_violation():
    clean = {
        "cop_outside_plate_m": 0.0,
        "speed_difference": 0.001,
        "aerial_s": 0.0,
        "phase_shift_deg": 2.0,
    }
    assert margin_ok(clean, None)
    assert not margin_ok(clean, "aerial")
    assert margin_ok({**clean, "aerial_s": 0.02}, "aerial")
    assert not margin_ok({**clean, "aerial_s": 0.02, "speed_difference": 0.03}, "aerial")
    assert not margin_ok({**clean, "phase_shift_deg": 60.0}, "speed_change")
