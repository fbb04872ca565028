"""Compiled path of the BSLIP family: a DOP853 stepper over a right-hand side, events, the map.

Integrator
    Dormand–Prince 8(5,3) with scipy's step-size controller and the 7th-order dense output
    (tableau :mod:`pipeline.bslip._dop853_tableau`), written for any state dimension
    against two model functions with fixed signatures::

        rhs(t, s, p, c, out)                       # out = ds/dt
        events(t, s, p, c, phase, policy, angle, g)  # g[slot], an event where g rises through 0

    ``p`` holds the model parameters (:mod:`pipeline.bslip.family.model`), ``c`` the contact
    configuration. The stepper (:func:`integrate_phase`) calls them by name: numba 0.61 cannot
    cache a function that takes another as an argument (it recompiles per process), and a scan
    worker cannot afford that, so another model reuses the stepper by giving its module these
    two functions. After each accepted step the event functions are evaluated; a rise from
    negative to non-negative brackets an event, located on the dense output by the Illinois
    method (bracket below 1e-13 in time or |g| <= 1e-14), as in :mod:`pipeline.bslip.fast`.

State (6,)
    (x̂, ŷ, x̂', ŷ', W_act, W_damp): the CoM and the work done on it so far by the actuators
    (rest-length and stiffness modulation) and by the dampers, so that the energy balance
    Ê(t) − Ê(0) = W_act + W_damp − (spring energy released at take-offs) is checkable.

Contacts ``c`` (8,)
    (contact A, x̂_A, t̂_TD,A, α_TD,A, contact B, x̂_B, t̂_TD,B, α_TD,B): flat ground; a
    contact flag is 0 (no contact), 1 (contact, profile running) or 2 (contact, profile ended
    at σ = 1, see :func:`pipeline.bslip.family.model.progress`).

Section and map
    A step runs from a single-support lower turning point (LTP, ŷ' rising through 0) over
    touch-down (TD), double support and take-off (TO: the hind leg's force falls to zero) to
    the next LTP. The section state is z = (x̂_rel, ŷ, x̂', m) with m the stance leg's memory:
    its touch-down angle α_TD (angle law) or the time since its touch-down (time law). With
    ε = η = 0 the memory does not act and the map's m-column is zero.

Flight is not part of the family (status ``flight_not_allowed`` where the single-support leg
force reaches zero).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pipeline.bslip import _dop853_tableau as _tab
from pipeline.bslip import constants as _C_
from pipeline.bslip.family import model as _model

_C = _tab.C
_A = _tab.A
_B = _tab.B
_E3 = _tab.E3
_E5 = _tab.E5
_D = _tab.D

N_STATE = 6

# status codes and event kinds: the conservative solver's (integers, frozen into the kernels)
OK = _C_.STATUS_CODES[_C_.OK]
FALL = _C_.STATUS_CODES[_C_.FALL]
FLIGHT_NOT_ALLOWED = _C_.STATUS_CODES[_C_.FLIGHT_NOT_ALLOWED]
NO_TOUCHDOWN = _C_.STATUS_CODES[_C_.NO_TOUCHDOWN]
TOUCHDOWN_IMPOSSIBLE = _C_.STATUS_CODES[_C_.TOUCHDOWN_IMPOSSIBLE]
TENSION_AT_TOUCHDOWN = _C_.STATUS_CODES[_C_.TENSION_AT_TOUCHDOWN]
INTEGRATION_FAILURE = _C_.STATUS_CODES[_C_.INTEGRATION_FAILURE]
NO_LTP = _C_.STATUS_CODES[_C_.NO_LTP]
LEADING_LEG_UNLOADED = _C_.STATUS_CODES[_C_.LEADING_LEG_UNLOADED]
INADMISSIBLE_STATE = _C_.STATUS_CODES[_C_.INADMISSIBLE_STATE]
EV_TOUCHDOWN = _C_.EV_TOUCHDOWN
EV_TAKEOFF = _C_.EV_TAKEOFF
EV_LIFTOFF = _C_.EV_LIFTOFF
EV_LTP = _C_.EV_LTP

PHASE_SINGLE = _C_.PHASE_SINGLE
PHASE_DOUBLE = _C_.PHASE_DOUBLE

# event slots
S_TD = 0
S_FORCE_A = 1
S_FORCE_B = 2
S_LTP = 3
S_GROUND = 4
S_REVERSE = 5
S_PROFILE_A = 6  # a leg's rest-length/stiffness profile ends (σ = 1): restart, same phase
S_PROFILE_B = 7
N_SLOTS = 8

_TIME_EXHAUSTED = -1
_FAILED = -2

#: Length of the energy-account output of :func:`poincare_map_nb`.
N_ACCOUNT = 4  # W_act, W_damp, released spring energy, Ê at the start

leg_terms = _model.leg_terms


@njit(cache=True)
def rhs(t, s, p, c, out):
    """ds/dt of the family for state ``s`` (6,), parameters ``p`` and contacts ``c``."""
    ax = 0.0
    ay = -1.0
    pa = 0.0
    pd = 0.0
    for leg in range(2):
        o = 4 * leg
        if c[o] > 0.5:
            f, ex, ey, p_act, p_damp, _ = leg_terms(
                t, s[0], s[1], s[2], s[3], c[o + 1], c[o + 2], c[o + 3], c[o] > 1.5,
                p[0], p[1], p[2], p[3], int(p[4]), p[5],
            )  # fmt: skip
            ax += f * ex
            ay += f * ey
            pa += p_act
            pd += p_damp
    out[0] = s[2]
    out[1] = s[3]
    out[2] = ax
    out[3] = ay
    out[4] = pa
    out[5] = pd


@njit(cache=True)
def leg_force(t, s, p, c, leg):
    """(F̂, spring energy) of leg 0 (A) or 1 (B) of contacts ``c``."""
    o = 4 * leg
    f, _, _, _, _, spring = leg_terms(
        t, s[0], s[1], s[2], s[3], c[o + 1], c[o + 2], c[o + 3], c[o] > 1.5,
        p[0], p[1], p[2], p[3], int(p[4]), p[5],
    )  # fmt: skip
    return f, spring


@njit(cache=True)
def energy(t, s, p, c):
    """Ê = ŷ + (x̂'² + ŷ'²)/2 + Σ spring energies of the legs in contact."""
    e = s[1] + 0.5 * (s[2] * s[2] + s[3] * s[3])
    for leg in range(2):
        if c[4 * leg] > 0.5:
            e += leg_force(t, s, p, c, leg)[1]
    return e


@njit(cache=True)
def set_stance(s, p, c, m):
    """Contacts ``c`` of a section state: stance foot at 0 with memory m, no other leg."""
    for j in range(8):
        c[j] = 0.0
    if int(p[4]) == _model.PROFILE_TIME:
        c[2] = -m
    else:
        c[3] = m
    profiled = p[1] != 0.0 or p[2] != 0.0
    ended = (
        profiled and _model.progress_end(0.0, s[0], s[1], 0.0, c[2], c[3], int(p[4]), p[5]) >= 0.0
    )
    c[0] = 2.0 if ended else 1.0


@njit(cache=True)
def section_progress(x_rel, y, m, p):
    """Stance progress σ (clipped to [0, 1]) of the stance leg at the section state."""
    s = np.zeros(N_STATE)
    c = np.zeros(8)
    s[0] = x_rel
    s[1] = y
    set_stance(s, p, c, m)
    sigma, _ = _model.progress(
        0.0, x_rel, y, 0.0, 0.0, 0.0, c[2], c[3], c[0] > 1.5, int(p[4]), p[5]
    )
    return min(sigma, 1.0)


@njit(cache=True)
def events(t, s, p, c, phase, policy, angle, g):
    """Event functions of a phase into ``g`` (slots ``S_*``), each rising through 0 at its event."""
    for j in range(N_SLOTS):
        g[j] = -1.0
    x = s[0]
    y = s[1]
    k_hat = p[0]
    g[S_GROUND] = -y
    g[S_REVERSE] = -s[2]
    g[S_FORCE_A] = -leg_force(t, s, p, c, 0)[0]
    profiled = p[1] != 0.0 or p[2] != 0.0
    if profiled and c[0] < 1.5:
        g[S_PROFILE_A] = _model.progress_end(t, x, y, c[1], c[2], c[3], int(p[4]), p[5])
    if phase == PHASE_SINGLE:
        dx = x - c[1]
        length = math.sqrt(dx * dx + y * y)
        if policy == 0:
            # swing foot height ŷ − k̂ sin(α − φ0), α = π − atan2(ŷ, dx)
            g[S_TD] = k_hat * (y * math.cos(angle) + dx * math.sin(angle)) / length - y
        else:
            g[S_TD] = y - k_hat * math.sin(angle)
        g[S_LTP] = s[3]
    else:
        g[S_FORCE_B] = -leg_force(t, s, p, c, 1)[0]
        if profiled and c[4] < 1.5:
            g[S_PROFILE_B] = _model.progress_end(t, x, y, c[5], c[6], c[7], int(p[4]), p[5])


@njit(cache=True)
def _rk_step(t, s, f, h, p, c, K, y_new, tmp, n):
    """One DOP853 step of size h from (t, s) with f = rhs(t, s); stages in K, K[12] = f_new."""
    for j in range(n):
        K[0, j] = f[j]
    for st in range(1, 12):
        for j in range(n):
            acc = 0.0
            for m in range(st):
                acc += _A[st, m] * K[m, j]
            tmp[j] = s[j] + h * acc
        rhs(t + _C[st] * h, tmp, p, c, K[st])
    for j in range(n):
        acc = 0.0
        for m in range(12):
            acc += _B[m] * K[m, j]
        y_new[j] = s[j] + h * acc
    rhs(t + h, y_new, p, c, K[12])


@njit(cache=True)
def _error_norm(s, y_new, h, K, rtol, atol, n):
    """scipy's DOP853 error norm of the last step."""
    e5 = 0.0
    e3 = 0.0
    for j in range(n):
        inv = 1.0 / (atol + max(abs(s[j]), abs(y_new[j])) * rtol)
        a5 = 0.0
        a3 = 0.0
        for m in range(13):
            a5 += _E5[m] * K[m, j]
            a3 += _E3[m] * K[m, j]
        a5 *= inv
        a3 *= inv
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


@njit(cache=True)
def _dense_coefficients(t, s, y_new, h, p, c, K, F, tmp, n):
    """The 7th-order dense output of the last step (scipy's Dop853DenseOutput) into F (7, n)."""
    for st in range(13, 16):
        for j in range(n):
            acc = 0.0
            for m in range(st):
                acc += _A[st, m] * K[m, j]
            tmp[j] = s[j] + h * acc
        rhs(t + _C[st] * h, tmp, p, c, K[st])
    for j in range(n):
        dy = y_new[j] - s[j]
        F[0, j] = dy
        F[1, j] = h * K[0, j] - dy
        F[2, j] = 2.0 * dy - h * (K[12, j] + K[0, j])
        for r in range(4):
            acc = 0.0
            for m in range(16):
                acc += _D[r, m] * K[m, j]
            F[3 + r, j] = h * acc


@njit(cache=True)
def dense_eval(F, y_old, theta, out):
    """Evaluate the dense output ``F`` (7, n) of a step starting at ``y_old`` at fraction theta."""
    for j in range(y_old.shape[0]):
        acc = 0.0
        for i in range(7):
            acc += F[6 - i, j]
            if i % 2 == 0:
                acc *= theta
            else:
                acc *= 1.0 - theta
        out[j] = acc + y_old[j]


@njit(cache=True)
def integrate_phase(t0, s, h, t_end, h_max, p, c, phase, policy, angle, rtol, atol, budget, work):
    """Integrate one contact phase from (t0, s) until its first event, ``t_end`` or failure.

    ``s`` is overwritten with the state at the end; ``work`` is scratch, shape
    (>= 30, >= max(n, N_SLOTS)).
    Returns (slot or ``_TIME_EXHAUSTED``/``_FAILED``, time, next step size, steps used).
    """
    n = s.shape[0]
    K = work[0:16, :n]
    F = work[16:23, :n]
    f = work[23, :n]
    y_new = work[24, :n]
    tmp = work[25, :n]
    probe = work[26, :n]
    g_old = work[27, :N_SLOTS]
    g_new = work[28, :N_SLOTS]
    g_tmp = work[29, :N_SLOTS]
    rhs(t0, s, p, c, f)
    if h <= 0.0:
        h = 0.5 * h_max
    t = t0
    events(t, s, p, c, phase, policy, angle, g_old)
    # an event function at zero at the start (the LTP the step starts from, a leg that just
    # touched down with no damping) is not an event: it must first go negative
    for j in range(N_SLOTS):
        if -1e-12 <= g_old[j] <= 0.0:
            g_old[j] = 0.0
    steps = 0
    while True:
        if t >= t_end:
            return _TIME_EXHAUSTED, t, h, steps
        min_step = 10.0 * 2.220446049250313e-16 * max(abs(t), 1e-300)
        rejected = False
        while True:
            if steps >= budget or h < min_step:
                return _FAILED, t, h, steps
            h_try = min(h, h_max)
            if t + h_try > t_end:
                h_try = t_end - t
            _rk_step(t, s, f, h_try, p, c, K, y_new, tmp, n)
            err = _error_norm(s, y_new, h_try, K, rtol, atol, n)
            steps += 1
            finite = True
            for j in range(n):
                if not math.isfinite(y_new[j]):
                    finite = False
            if not (err == err) or not finite:
                h = 0.2 * h_try
                rejected = True
                continue
            if err < 1.0:
                if err == 0.0:
                    factor = 10.0
                else:
                    factor = min(10.0, 0.9 * err ** (-1.0 / 8.0))
                if rejected:
                    factor = min(1.0, factor)
                h_used = h_try
                h = h_try * factor
                break
            h = h_try * max(0.2, 0.9 * err ** (-1.0 / 8.0))
            rejected = True
        t_new = t + h_used
        events(t_new, y_new, p, c, phase, policy, angle, g_new)
        best = -1
        best_theta = 2.0
        have_dense = False
        for slot in range(N_SLOTS):
            if not (g_old[slot] < 0.0 and g_new[slot] >= 0.0):
                continue
            if not have_dense:
                _dense_coefficients(t, s, y_new, h_used, p, c, K, F, tmp, n)
                have_dense = True
            a = 0.0
            fa = g_old[slot]
            b = 1.0
            fb = g_new[slot]
            side = 0
            x = 1.0
            for _ in range(200):
                x = (a * fb - b * fa) / (fb - fa)
                dense_eval(F, s, x, probe)
                events(t + x * h_used, probe, p, c, phase, policy, angle, g_tmp)
                fx = g_tmp[slot]
                if fx == 0.0:
                    break
                if fx > 0.0:
                    b = x
                    fb = fx
                    if side == -1:
                        fa *= 0.5
                    side = -1
                else:
                    a = x
                    fa = fx
                    if side == 1:
                        fb *= 0.5
                    side = 1
                if (b - a) * h_used <= 1e-13 or abs(fx) <= 1e-14:
                    break
            if x < best_theta:
                best_theta = x
                best = slot
        if best >= 0:
            dense_eval(F, s, best_theta, probe)
            for j in range(n):
                s[j] = probe[j]
            return best, t + best_theta * h_used, h, steps
        t = t_new
        for j in range(n):
            s[j] = y_new[j]
            f[j] = K[12, j]
        for j in range(N_SLOTS):
            g_old[j] = g_new[j]


@njit(cache=True)
def _log(ev_kind, ev_t, ev_state, n, kind, t, s):
    if n < ev_kind.shape[0]:
        ev_kind[n] = kind
        ev_t[n] = t
        for j in range(N_STATE):
            ev_state[n, j] = s[j]
    return n + 1


@njit(cache=True)
def step(z, p, policy, angle, rtol, atol, t_max, h_max, max_steps, out, account, ev_kind, ev_t, ev_state):  # fmt: skip
    """One step of the family from the section state ``z`` to the next single-support LTP.

    Parameters
    ----------
    z : ndarray, shape (4,)
        (x̂_rel, ŷ, x̂', m) at the start (an LTP, ŷ' = 0; stance foot at x̂ = 0), m the
        stance leg's touch-down angle (angle law, rad) or time since touch-down (time law).
    p : ndarray, shape (6,)
        Model parameters (:meth:`pipeline.bslip.family.model.FamilyParams.vector`).
    policy, angle : int, float
        0 = fixed aperture (angle = φ0), 1 = fixed attack (angle = α0), radians.
    rtol, atol, t_max, h_max, max_steps
        Integrator tolerances, time bound, largest step, step budget.
    out : ndarray, shape (4,)
        Receives z at the next LTP (NaN unless status OK), x̂_rel relative to the new foot.
    account : ndarray, shape (N_ACCOUNT,)
        Receives W_act, W_damp, the spring energy released at take-off, Ê at the start.
    ev_kind, ev_t, ev_state : ndarray
        Event log (kinds ``EV_*``, times, states (6,)); capacity ``len(ev_kind)``.

    Returns
    -------
    status, n_events : int
    """
    for j in range(4):
        out[j] = math.nan
    for j in range(N_ACCOUNT):
        account[j] = math.nan
    work = np.zeros((30, max(N_STATE, N_SLOTS)))
    s = np.zeros(N_STATE)
    c = np.zeros(8)
    s[0] = z[0]
    s[1] = z[1]
    s[2] = z[2]
    s[3] = 0.0
    k_hat = p[0]
    if not (math.isfinite(z[0] + z[1] + z[2] + z[3]) and z[1] > 0.0 and z[2] > 0.0):
        return INADMISSIBLE_STATE, 0
    set_stance(s, p, c, z[3])
    f0, _ = leg_force(0.0, s, p, c, 0)
    if not f0 > 0.0:
        return INADMISSIBLE_STATE, 0
    account[3] = energy(0.0, s, p, c)
    if policy == 0:
        alpha = math.pi - math.atan2(s[1], s[0])
        g0 = k_hat * math.sin(alpha - angle) - s[1]
    else:
        g0 = s[1] - k_hat * math.sin(angle)
    if g0 >= 0.0:
        return TOUCHDOWN_IMPOSSIBLE, 0
    phase = PHASE_SINGLE
    t = 0.0
    h = -1.0
    touched = False
    released = 0.0
    n_ev = 0
    steps_left = max_steps
    max_events = ev_kind.shape[0]
    alpha_new = 0.0
    while True:
        slot, t, h, used = integrate_phase(
            t, s, h, t_max, h_max, p, c, phase, policy, angle, rtol, atol, steps_left, work
        )
        steps_left -= used
        if slot == _FAILED:
            return INTEGRATION_FAILURE, n_ev
        if slot == _TIME_EXHAUSTED:
            return NO_LTP if touched else NO_TOUCHDOWN, n_ev
        if slot == S_GROUND or slot == S_REVERSE:
            return FALL, n_ev
        if slot == S_PROFILE_A or slot == S_PROFILE_B:
            # the leg's profile ends here (σ = 1): from now on it is held at 1; the
            # integration restarts at the kink, same phase
            c[0 if slot == S_PROFILE_A else 4] = 2.0
            continue
        if n_ev >= max_events:
            return NO_LTP, n_ev
        if phase == PHASE_SINGLE:
            if slot == S_LTP:
                n_ev = _log(ev_kind, ev_t, ev_state, n_ev, EV_LTP, t, s)
                out[0] = s[0] - c[1]
                out[1] = s[1]
                out[2] = s[2]
                if int(p[4]) == _model.PROFILE_TIME:
                    out[3] = t - c[2]
                else:
                    out[3] = c[3]
                account[0] = s[4]
                account[1] = s[5]
                account[2] = released
                return OK, n_ev
            if slot == S_TD:
                if policy == 0:
                    alpha_new = math.pi - math.atan2(s[1], s[0] - c[1]) - angle
                else:
                    alpha_new = angle
                xf = s[0] + k_hat * math.cos(alpha_new)
                n_ev = _log(ev_kind, ev_t, ev_state, n_ev, EV_TOUCHDOWN, t, s)
                if (s[0] - xf) * s[2] + s[1] * s[3] > 0.0:
                    return TENSION_AT_TOUCHDOWN, n_ev
                c[4] = 1.0
                c[5] = xf
                c[6] = t
                c[7] = alpha_new
                phase = PHASE_DOUBLE
                touched = True
                continue
            if slot == S_FORCE_A:
                n_ev = _log(ev_kind, ev_t, ev_state, n_ev, EV_LIFTOFF, t, s)
                return FLIGHT_NOT_ALLOWED, n_ev
        else:
            if slot == S_FORCE_A:
                n_ev = _log(ev_kind, ev_t, ev_state, n_ev, EV_TAKEOFF, t, s)
                released += leg_force(t, s, p, c, 0)[1]
                c[0] = c[4]
                c[1] = c[5]
                c[2] = c[6]
                c[3] = c[7]
                c[4] = 0.0
                phase = PHASE_SINGLE
                continue
            if slot == S_FORCE_B:
                return LEADING_LEG_UNLOADED, n_ev
        return INTEGRATION_FAILURE, n_ev
    return INTEGRATION_FAILURE, n_ev  # unreachable; keeps numba's type inference simple


@njit(cache=True)
def ltp_speed(x_rel, y, m, energy_hat, p):
    """x̂' at the LTP (x̂_rel, ŷ, ·, m) of energy Ê (stance foot at 0); NaN where none."""
    s = np.zeros(N_STATE)
    c = np.zeros(8)
    s[0] = x_rel
    s[1] = y
    set_stance(s, p, c, m)
    kinetic = energy_hat - energy(0.0, s, p, c)
    if not kinetic > 0.0:
        return math.nan
    return math.sqrt(2.0 * kinetic)


@njit(cache=True)
def poincare_map_nb(z, p, policy, angle, rtol, atol, t_max, h_max, max_steps, out, account, ev_kind, ev_t, ev_state):  # fmt: skip
    """The Poincaré map P(z) of the family; see :func:`step` (which it is, on flat ground)."""
    return step(
        z, p, policy, angle, rtol, atol, t_max, h_max, max_steps, out, account, ev_kind, ev_t,
        ev_state,
    )  # fmt: skip
