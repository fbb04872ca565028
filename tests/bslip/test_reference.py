"""scipy reference path: x-translation invariance (absolute coordinates), energy, event log."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.bslip import constants as C
from pipeline.bslip import reference
from pipeline.bslip.model import ltp_speed, total_energy

K, E, PHI0 = 5.3, 10.0, math.radians(65.0)
Y = 4.0209


def _step(state, x_foot=0.0, **kw):
    return reference.step(
        state, x_foot, 0.0, 0.0, policy_code=0, angle=PHI0, l0=K, allow_flight=True, mode=0,
        h_max=0.1, **kw,
    )  # fmt: skip


@settings(max_examples=6, deadline=None, derandomize=True)
@given(shift=st.floats(-40.0, 40.0), dy=st.floats(-0.1, 0.1))
def test_map_is_invariant_to_an_x_translation(shift, dy):
    y = Y + dy
    v = ltp_speed(0.0, y, E, K)
    a = _step([0.0, y, v, 0.0])
    b = _step([shift, y, v, 0.0], x_foot=shift)
    assert a.status == b.status == 0
    assert [e[0] for e in a.events] == [e[0] for e in b.events]
    # relative to the new stance foot the next LTP is the same (rtol 1e-10 of |x| ~ 40)
    assert abs((a.state[0] - a.events[-1][3][0]) - (b.state[0] - b.events[-1][3][0])) < 1e-8
    np.testing.assert_allclose(a.state[1:], b.state[1:], atol=1e-8)


def test_energy_at_the_events_and_the_sequence():
    v = ltp_speed(0.0, Y, E, K)
    r = _step([0.0, Y, v, 0.0])
    assert r.status == C.STATUS_CODES[C.OK]
    assert [e[0] for e in r.events] == [C.EV_TOUCHDOWN, C.EV_TAKEOFF, C.EV_LTP]
    td, to, ltp = r.events
    assert math.isclose(float(total_energy(td[2], [[0.0, 0.0]], K)), E, rel_tol=1e-9)
    assert math.isclose(float(total_energy(to[2], [[to[3][0], 0.0]], K)), E, rel_tol=1e-9)
    assert math.isclose(float(total_energy(ltp[2], [[ltp[3][0], 0.0]], K)), E, rel_tol=1e-9)
    assert abs(ltp[2][3]) < 1e-9  # an LTP: vertical speed zero
    assert r.n_rhs > 100
