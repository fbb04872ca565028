"""Reference path: the BSLIP step on ``scipy.integrate.solve_ivp`` (DOP853, terminal events).

What a modeller would write, kept simple and in absolute coordinates, as the
yardstick for the compiled path in :mod:`pipeline.bslip.fast`. One ``solve_ivp`` call
per contact phase (single support, double support, flight); each phase ends at the
first terminal event (scipy finds it on the dense output with ``brentq``). The hybrid
rules are the same as the fast path's (see ``docs/bslip.md``) and are written here
independently, so that agreement of the two paths tests both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.bslip import constants as C


@dataclass
class ReferenceStep:
    """Outcome of :func:`step`: integer status code, event log, end state and phase solutions."""

    status: int
    events: list = field(default_factory=list)  # (kind, t, state (4,), aux (2,))
    state: np.ndarray | None = None
    t_end: float = 0.0
    segments: list = field(default_factory=list)  # (t0, t1, OdeSolution or None, cfg (7,))
    n_rhs: int = 0


def _rhs_factory(cfg, counter):
    contact_a, xa, ha, contact_b, xb, hb, l0 = cfg

    def rhs(t, s):
        counter[0] += 1
        x, y, vx, vy = s
        ax = 0.0
        ay = -1.0
        if contact_a:
            dx, dy = x - xa, y - ha
            c = l0 / math.hypot(dx, dy) - 1.0
            ax += dx * c
            ay += dy * c
        if contact_b:
            dx, dy = x - xb, y - hb
            c = l0 / math.hypot(dx, dy) - 1.0
            ax += dx * c
            ay += dy * c
        return np.array([vx, vy, ax, ay])

    return rhs


def _event(fun, tag):
    fun.terminal = True
    fun.direction = 1.0
    fun.tag = tag
    return fun


def step(
    state,
    x_foot,
    h_foot,
    h_next,
    *,
    policy_code,
    angle,
    l0,
    allow_flight,
    mode,
    rtol=1e-10,
    atol=1e-12,
    t_max=30.0,
    max_events=16,
    h_max=np.inf,
    dense=False,
):
    """One step from a single-support state to the next single-support LTP, with scipy.

    Same arguments and meaning as :func:`pipeline.bslip.fast.step` (``mode`` 0 = map,
    1 = symmetric residual). Returns a :class:`ReferenceStep`; ``segments`` holds each
    phase's dense solution when ``dense`` is True.
    """
    from scipy.integrate import solve_ivp

    s = np.array(state, dtype=float)
    out = ReferenceStep(status=C.STATUS_CODES[C.OK], state=s.copy())
    refused = _start_refused(s, x_foot, h_foot, h_next, policy_code, angle, l0)
    if refused is not None:
        out.status = C.STATUS_CODES[refused]
        return out

    code = C.STATUS_CODES
    phase = C.PHASE_SINGLE
    stance = (x_foot, h_foot)  # hind / single-support foot
    front = None
    t = 0.0
    touched = False
    flight = (0.0, 0.0, 0.0)  # alpha at lift-off, its rate, lift-off time
    counter = [0]

    def log(kind, t_ev, s_ev, a0, a1):
        out.events.append((kind, t_ev, s_ev.copy(), np.array([a0, a1])))

    while True:
        cfg = _contacts(phase, stance, front, l0)
        events = _phase_events(phase, cfg, policy_code, angle, h_next, flight, mode, t)
        sol = solve_ivp(
            _rhs_factory(cfg, counter),
            (t, t_max),
            s,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            max_step=h_max,
            events=events,
            dense_output=dense,
        )
        out.n_rhs = counter[0]
        if sol.status == -1:
            out.status = code[C.INTEGRATION_FAILURE]
            out.state = sol.y[:, -1].copy()
            return out
        hit, t_hit, s_hit = _first_event(events, sol)
        t_phase_end = t_hit if hit is not None else sol.t[-1]
        if dense:
            out.segments.append((t, t_phase_end, sol.sol, np.array(cfg, dtype=float)))
        if hit is None:
            out.state = sol.y[:, -1].copy()
            out.t_end = sol.t[-1]
            if phase == C.PHASE_FLIGHT or (phase == C.PHASE_SINGLE and not touched):
                out.status = code[C.NO_TOUCHDOWN]
            else:
                out.status = code[C.NO_LTP]
            return out
        t = t_hit
        s = np.array(s_hit, dtype=float)
        out.state = s.copy()
        out.t_end = t
        if hit in ("ground", "reverse"):
            out.status = code[C.FALL]
            return out
        if len(out.events) >= max_events:
            out.status = code[C.NO_LTP]
            return out
        if phase == C.PHASE_SINGLE:
            if hit == "ltp":
                log(C.EV_LTP, t, s, stance[0], stance[1])
                out.status = code[C.NO_MIDPOINT] if mode == 1 else code[C.OK]
                return out
            if hit == "td":
                if policy_code == 0:
                    theta = math.pi - math.atan2(s[1] - stance[1], s[0] - stance[0]) - angle
                else:
                    theta = angle
                xf = s[0] + l0 * math.cos(theta)
                log(C.EV_TOUCHDOWN, t, s, xf, h_next)
                if (s[0] - xf) * s[2] + (s[1] - h_next) * s[3] > 0.0:
                    out.status = code[C.TENSION_AT_TOUCHDOWN]
                    return out
                front = (xf, h_next)
                phase = C.PHASE_DOUBLE
                touched = True
                continue
            if hit == "rest_a":
                dxs, dys = s[0] - stance[0], s[1] - stance[1]
                alpha = math.pi - math.atan2(dys, dxs)
                omega = (dys * s[2] - dxs * s[3]) / (dxs * dxs + dys * dys)
                log(C.EV_LIFTOFF, t, s, alpha, omega)
                if not allow_flight:
                    out.status = code[C.FLIGHT_NOT_ALLOWED]
                    return out
                flight = (alpha, omega, t)
                phase = C.PHASE_FLIGHT
                continue
        elif phase == C.PHASE_DOUBLE:
            if hit == "mid":
                log(C.EV_MIDPOINT, t, s, 0.5 * (stance[0] + front[0]), 0.0)
                return out
            if hit == "rest_a":
                log(C.EV_TAKEOFF, t, s, front[0], front[1])
                if mode == 1:
                    out.status = code[C.NO_MIDPOINT]
                    return out
                stance, front = front, None
                phase = C.PHASE_SINGLE
                continue
            if hit == "rest_b":
                out.status = code[C.LEADING_LEG_UNLOADED]
                return out
        else:
            if hit == "td":
                alpha_to, omega, t_to = flight
                theta = alpha_to + omega * (t - t_to) - angle if policy_code == 0 else angle
                xf = s[0] + l0 * math.cos(theta)
                log(C.EV_FLIGHT_TOUCHDOWN, t, s, xf, h_next)
                if (s[0] - xf) * s[2] + (s[1] - h_next) * s[3] > 0.0:
                    out.status = code[C.TENSION_AT_TOUCHDOWN]
                    return out
                stance = (xf, h_next)
                phase = C.PHASE_SINGLE
                touched = True
                continue
        out.status = code[C.INTEGRATION_FAILURE]
        return out


def _contacts(phase, stance, front, l0):
    """Contact configuration (A on, x_A, h_A, B on, x_B, h_B, l̂0) of a phase, as the fast path's."""
    if phase == C.PHASE_SINGLE:
        return (True, stance[0], stance[1], False, 0.0, 0.0, l0)
    if phase == C.PHASE_DOUBLE:
        return (True, stance[0], stance[1], True, front[0], front[1], l0)
    return (False, 0.0, 0.0, False, 0.0, 0.0, l0)


def _start_refused(s, x_foot, h_foot, h_next, policy_code, angle, l0):
    """Why a step cannot start from single-support state ``s`` (a status name), or None.

    The state must be finite, above the stance foot, moving forward with the leg not
    longer than its rest length, and the swing foot must still be above the ground.
    """
    dx, dy = s[0] - x_foot, s[1] - h_foot
    if not (np.all(np.isfinite(s)) and dy > 0.0 and s[2] > 0.0 and math.hypot(dx, dy) <= l0):
        return C.INADMISSIBLE_STATE
    if policy_code == 0:
        alpha = math.pi - math.atan2(dy, dx)
        g0 = l0 * math.sin(alpha - angle) - (s[1] - h_next)
    else:
        g0 = (s[1] - h_next) - l0 * math.sin(angle)
    if g0 >= 0.0:
        return C.TOUCHDOWN_IMPOSSIBLE
    return None


def _first_event(events, sol):
    """(tag, time, state) of the earliest terminal event of a ``solve_ivp`` run, or (None, inf, None)."""
    hit, t_hit, s_hit = None, math.inf, None
    for ev, times, states in zip(events, sol.t_events, sol.y_events):
        if len(times) and times[0] < t_hit:
            hit, t_hit, s_hit = ev.tag, times[0], states[0]
    return hit, t_hit, s_hit


def _rest_event(x_foot, h_foot, l0, t_start):
    """Leg length minus rest length; a leg that starts the phase at rest length (it just
    touched down) counts as compressed until it measurably is (1e-6 time units, rounding
    level 1e-12), so that scipy's tiny first step or a dip and return to rest length inside
    the first step is found at the return, not at the start."""

    def rest(t, s):
        value = math.hypot(s[0] - x_foot, s[1] - h_foot) - l0
        if t - t_start <= 1e-6 and abs(value) <= 1e-12:
            return -1e-300
        return value

    return rest


def _phase_events(phase, cfg, policy_code, angle, h_next, flight, mode, t_start):
    """Terminal events of one phase, each crossing from negative to positive."""
    _, xa, ha, _, xb, hb, l0 = cfg
    events = []
    if phase == C.PHASE_SINGLE:
        if policy_code == 0:

            def td(t, s):
                alpha = math.pi - math.atan2(s[1] - ha, s[0] - xa)
                return l0 * math.sin(alpha - angle) - (s[1] - h_next)
        else:

            def td(t, s):
                return (s[1] - h_next) - l0 * math.sin(angle)

        def ltp(t, s):
            # a phase starting at an LTP (ŷ' = 0 up to rounding) does not end there at once;
            # a phase starting while the CoM falls (after take-off) must see the crossing
            return 1.0 if t == t_start and s[3] > -1e-9 else s[3]

        events += [
            _event(td, "td"),
            _event(_rest_event(xa, ha, l0, t_start), "rest_a"),
            _event(ltp, "ltp"),
            _event(lambda t, s: ha - s[1], "ground"),
        ]
    elif phase == C.PHASE_DOUBLE:
        events += [
            _event(_rest_event(xa, ha, l0, t_start), "rest_a"),
            _event(_rest_event(xb, hb, l0, t_start), "rest_b"),
            _event(lambda t, s: min(ha, hb) - s[1], "ground"),
        ]
        if mode == 1:
            events.append(_event(lambda t, s: s[0] - 0.5 * (xa + xb), "mid"))
    else:
        alpha_to, omega, t_to = flight

        def td_flight(t, s):
            theta = alpha_to + omega * (t - t_to) - angle if policy_code == 0 else angle
            return l0 * math.sin(theta) - (s[1] - h_next)

        events += [_event(td_flight, "td"), _event(lambda t, s: h_next - s[1], "ground")]
    events.append(_event(lambda t, s: -s[2], "reverse"))
    return events
