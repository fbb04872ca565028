"""Reference path of the BSLIP family: one step on ``scipy.integrate.solve_ivp`` (DOP853).

The yardstick for :mod:`pipeline.bslip.family.fast`: one ``solve_ivp`` call per contact
phase with terminal events (direction +1, located by scipy's ``brentq`` on the dense
output), the hybrid rules written out again here. The leg force law is the one function
:func:`pipeline.bslip.family.model.leg_terms` both paths use; what the two paths test in
each other is the integration, the event location and the hybrid bookkeeping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.bslip.family import fast as F
from pipeline.bslip.family import model as M


@dataclass
class ReferenceStep:
    """Outcome of :func:`step`.

    ``status`` (integer code, as the fast path), ``events`` [(kind, t, state (6,))],
    ``z_next`` (4,) or NaN, ``account`` (W_act, W_damp, released, Ê at the start) and, with
    ``dense=True``, ``segments`` [(t0, t1, OdeSolution, contacts (8,))].
    """

    status: int
    events: list = field(default_factory=list)
    z_next: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    account: np.ndarray = field(default_factory=lambda: np.full(F.N_ACCOUNT, np.nan))
    segments: list = field(default_factory=list)


def _legs(t, s, p, c):
    out = []
    for leg in range(2):
        o = 4 * leg
        if c[o] > 0.5:
            out.append(
                M.leg_terms(
                    t, s[0], s[1], s[2], s[3], c[o + 1], c[o + 2], c[o + 3], c[o] > 1.5,
                    p[0], p[1], p[2], p[3], int(p[4]), p[5],
                )
            )  # fmt: skip
        else:
            out.append(None)
    return out


def _rhs(p, c):
    def rhs(t, s):
        ax, ay, pa, pd = 0.0, -1.0, 0.0, 0.0
        for terms in _legs(t, s, p, c):
            if terms is not None:
                f, ex, ey, p_act, p_damp, _ = terms
                ax += f * ex
                ay += f * ey
                pa += p_act
                pd += p_damp
        return np.array([s[2], s[3], ax, ay, pa, pd])

    return rhs


def _terminal(fun, tag):
    fun.terminal = True
    fun.direction = 1.0
    fun.tag = tag
    return fun


def _phase_events(phase, p, c, policy, angle, t_start, s_start):
    k_hat = p[0]

    def starting_at_zero(fun):
        # an event function at zero at the start of the phase (the LTP the step starts from,
        # a leg that just touched down without damping) is not that event: it must first
        # go negative (as the fast path's g_old = 0, which cannot bracket a rise)
        g0 = fun(t_start, s_start)

        def wrapped(t, s):
            if t == t_start and -1e-12 <= g0 <= 0.0:
                return 1e-300
            return fun(t, s)

        return wrapped

    def force(leg):
        def g(t, s):
            return -_legs(t, s, p, c)[leg][0]

        return g

    def profile_end(leg):
        o = 4 * leg

        def g(t, s):
            return M.progress_end(t, s[0], s[1], c[o + 1], c[o + 2], c[o + 3], int(p[4]), p[5])

        return g

    evs = [
        _terminal(starting_at_zero(force(0)), "force_a"),
        _terminal(lambda t, s: -s[1], "ground"),
        _terminal(lambda t, s: -s[2], "reverse"),
    ]
    if p[1] != 0.0 or p[2] != 0.0:
        # restart at the kink of the rest-length/stiffness profile (σ = 1), as the fast path
        if c[0] < 1.5:
            evs.append(_terminal(profile_end(0), "profile_a"))
        if phase == F.PHASE_DOUBLE and c[4] < 1.5:
            evs.append(_terminal(profile_end(1), "profile_b"))
    if phase == F.PHASE_SINGLE:
        xa = c[1]
        if policy == 0:

            def td(t, s):
                alpha = math.pi - math.atan2(s[1], s[0] - xa)
                return k_hat * math.sin(alpha - angle) - s[1]
        else:

            def td(t, s):
                return s[1] - k_hat * math.sin(angle)

        evs.append(_terminal(td, "td"))
        evs.append(_terminal(starting_at_zero(lambda t, s: s[3]), "ltp"))
    else:
        evs.append(_terminal(starting_at_zero(force(1)), "force_b"))
    return evs


def step(
    z, params: M.FamilyParams, *, policy_code, angle, rtol=1e-10, atol=1e-12, t_max=30.0,
    h_max=0.1, max_events=16, dense=False,
):  # fmt: skip
    """One step of the family from the section state ``z`` = (x̂_rel, ŷ, x̂', m) with scipy.

    Same meaning as :func:`pipeline.bslip.family.fast.step`; returns a :class:`ReferenceStep`.
    """
    from scipy.integrate import solve_ivp

    p = params.vector()
    z = np.asarray(z, dtype=float)
    out = ReferenceStep(status=F.OK)
    k_hat = p[0]
    if not (np.all(np.isfinite(z)) and z[1] > 0.0 and z[2] > 0.0):
        out.status = F.INADMISSIBLE_STATE
        return out
    s = np.array([z[0], z[1], z[2], 0.0, 0.0, 0.0])
    c = np.zeros(8)
    F.set_stance(s, p, c, z[3])
    legs = _legs(0.0, s, p, c)
    if not legs[0][0] > 0.0:
        out.status = F.INADMISSIBLE_STATE
        return out
    e_start = s[1] + 0.5 * s[2] ** 2 + legs[0][5]
    if policy_code == 0:
        g0 = k_hat * math.sin(math.pi - math.atan2(s[1], s[0]) - angle) - s[1]
    else:
        g0 = s[1] - k_hat * math.sin(angle)
    if g0 >= 0.0:
        out.status = F.TOUCHDOWN_IMPOSSIBLE
        return out
    phase = F.PHASE_SINGLE
    t = 0.0
    touched = False
    released = 0.0
    while True:
        evs = _phase_events(phase, p, c.copy(), policy_code, angle, t, s.copy())
        sol = solve_ivp(
            _rhs(p, c.copy()), (t, t_max), s, method="DOP853", rtol=rtol, atol=atol,
            max_step=h_max, events=evs, dense_output=dense,
        )  # fmt: skip
        if sol.status == -1:
            out.status = F.INTEGRATION_FAILURE
            return out
        hit, t_hit, s_hit = None, math.inf, None
        for ev, times, states in zip(evs, sol.t_events, sol.y_events):
            if len(times) and times[0] < t_hit:
                hit, t_hit, s_hit = ev.tag, times[0], states[0]
        if dense:
            out.segments.append((t, t_hit if hit else sol.t[-1], sol.sol, c.copy()))
        if hit is None:
            out.status = F.NO_LTP if touched else F.NO_TOUCHDOWN
            return out
        t = t_hit
        s = np.array(s_hit, dtype=float)
        if hit in ("profile_a", "profile_b"):
            c[0 if hit == "profile_a" else 4] = 2.0  # held at σ = 1 from here on
            continue
        if hit in ("ground", "reverse"):
            out.status = F.FALL
            return out
        if len(out.events) >= max_events:
            out.status = F.NO_LTP
            return out
        if phase == F.PHASE_SINGLE:
            if hit == "ltp":
                out.events.append((F.EV_LTP, t, s.copy()))
                m = t - c[2] if params.profile == "time" else c[3]
                out.z_next = np.array([s[0] - c[1], s[1], s[2], m])
                out.account = np.array([s[4], s[5], released, e_start])
                return out
            if hit == "td":
                if policy_code == 0:
                    alpha_new = math.pi - math.atan2(s[1], s[0] - c[1]) - angle
                else:
                    alpha_new = angle
                xf = s[0] + k_hat * math.cos(alpha_new)
                out.events.append((F.EV_TOUCHDOWN, t, s.copy()))
                if (s[0] - xf) * s[2] + s[1] * s[3] > 0.0:
                    out.status = F.TENSION_AT_TOUCHDOWN
                    return out
                c[4:8] = (1.0, xf, t, alpha_new)
                phase = F.PHASE_DOUBLE
                touched = True
                continue
            if hit == "force_a":
                out.events.append((F.EV_LIFTOFF, t, s.copy()))
                out.status = F.FLIGHT_NOT_ALLOWED
                return out
        else:
            if hit == "force_a":
                out.events.append((F.EV_TAKEOFF, t, s.copy()))
                released += _legs(t, s, p, c)[0][5]
                c[0:4] = c[4:8]  # the flag keeps whether its profile has ended
                c[4] = 0.0
                phase = F.PHASE_SINGLE
                continue
            if hit == "force_b":
                out.status = F.LEADING_LEG_UNLOADED
                return out
        out.status = F.INTEGRATION_FAILURE
        return out
