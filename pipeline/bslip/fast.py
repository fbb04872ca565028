"""Compiled fast path of the BSLIP solver: numba kernels callable from other numba code.

Everything here is ``@njit(cache=True)`` and nopython-callable, so that the map
scans and the perturbation runs can call the kernels from
their own jitted loops. The Python API in :mod:`pipeline.bslip.poincare`,
:mod:`pipeline.bslip.fixed_point` and :mod:`pipeline.bslip.simulate` wraps them.

Integrator
    Dormand–Prince 8(5,3) (DOP853, the same tableau and step-size controller as
    ``scipy.integrate.DOP853``) with its 7th-order dense output. After each
    accepted step the event functions are evaluated; a sign change from negative
    to non-negative brackets an event, whose time is found on the dense output by
    the Illinois method (bracket below 1e-13 in time, or |g| <= 1e-14); the state
    there is the dense output's value. The phase then switches and integration restarts from it.

Equations (paper, sec. 2.2, eqs. 3–4), dimensionless, leg rest length l̂0 = k̂::

    x'' = Σ_i (x - x_Fi) (l̂0 / l̂_i - 1),   y'' = -1 + Σ_i (y - h_Fi) (l̂0 / l̂_i - 1)

over the legs in contact, l̂_i = |(x - x_Fi, y - h_Fi)|, where ``h_Fi`` is the
ground height of foothold i (0 on flat ground).

Kernel arguments shared by most functions
    ``policy`` 0 = fixed aperture (``angle`` = φ0), 1 = fixed attack (``angle`` = α0),
    radians. ``l0`` = k̂. ``h_next`` = ground height of every touch-down in this call.
    ``rtol``, ``atol`` integrator tolerances; ``t_max`` the time bound of one call;
    ``h_max`` the largest integrator step; ``max_steps`` the step budget of one call.

Event log (returned through preallocated arrays, ``max_events = len(ev_kind)``)
    ``ev_kind[i]`` one of :data:`pipeline.bslip.constants.EV_*`, ``ev_t[i]`` the time,
    ``ev_state[i]`` (x, y, x', y') at the event, ``ev_aux[i]`` two numbers: the new
    foot (x, h) for touch-downs, the new stance foot for take-off, the stance foot for
    an LTP, (α at lift-off, its rate) for a lift-off, (x midpoint, 0) for a midpoint.

Fixed points
    :func:`newton_nb` is the paper's 2-D Newton–Raphson from any start (what
    :func:`pipeline.bslip.fixed_point.fixed_point` runs per seed). :func:`symmetric_newton_nb`
    is a faster alternative from a seed (0, ŷ): a secant iteration on the symmetric residual
    first, its root handed to :func:`newton_nb`, else :func:`newton_nb` from the seed. Where
    the paper's Newton converges it gives the same fixed point (126 of 126 grid points,
    both policies, within 1e-9), but it also converges from seeds where the paper's Newton
    does not (an earlier ``seed_index`` at 20 of them; a fixed point where the paper's
    search finds none at 15 of 588 grid points), so it is not the default.

Reference counting
    Array arguments read across branches of a compiled function cost an atomic reference
    count increment/decrement per call (numba's pruning keeps them): the per-stage and
    per-step helpers (:func:`_accel_scalar`, :func:`_event_values_scalar`) take scalars,
    and their array wrappers are straight-line (the map's time fell by about a third).

Compile time
    A fresh installation compiles these kernels at its first solve, so they are written
    to compile once each and briefly: a constant that compiled code passes to another
    kernel is a numpy scalar (:data:`MODE_MAP`, :data:`FLIGHT_ALLOWED`, ...; numba types a
    Python ``int`` or ``bool`` constant as a literal and compiles the callee once more per
    literal value), and so is a counter that starts at a constant (``locals``); small
    helpers and helpers with a single caller are ``inline="always"`` (every compiled
    function costs its own compile and a machine-code generation of everything it calls),
    except the array wrappers of the per-step loop (:func:`rhs`, :func:`_event_values`,
    :func:`_error_norm`), which stay straight-line functions of their own;
    :func:`_rk_step` calls :func:`_accel_scalar` rather than inlining it thirteen times
    (LLVM inlines it: the same code, half the compile). A large helper with one caller is
    not inlined where that can be avoided (:func:`_initial_step`; the maps' per-point
    evaluation, written out in its loop; the exact DP's propagation along the logged step):
    numba's inliner copies the callee's IR block by block with all its variables, which
    for such a helper costs about as long as compiling it. Numba's typing and lowering cost
    about a millisecond per statement, so the compiled code is short: :func:`_rk_step`
    loops over the stages and the tableau's non-zero coefficients (the written-out stages
    were a thousand statements; the arithmetic, and so every result, is the same).
    :func:`step` and :func:`integrate_phase` each have one exit and no ``break`` out of
    their main loop (a loop runs while no status is set), and :func:`step` one event-log
    write: numba releases every array argument and scratch view on each path out of a
    function or loop (13 to 18 reference-count decrements per path). :func:`newton_nb`,
    whose one compiled caller on the way of a search is the paper's, is inlined there. Every kernel that
    calls another also optimises and generates again the machine code of everything it
    calls (numba links the callee's code into the caller's), so the per-step kernels'
    size counts once for each kernel above them (nine kernels of ``groundrun run`` hold a
    copy).

Step recording (for :func:`pipeline.bslip.simulate.simulate`)
    If ``rec_t0`` has length > 0, every accepted integrator step up to the last event is
    stored: start time ``rec_t0``, size ``rec_h``, start state ``rec_y0`` (n, 4),
    dense-output coefficients ``rec_F`` (n, 7, 4), and ``rec_cfg`` (n, 8) = the contact
    configuration (contact A, x_A, h_A, contact B, x_B, h_B, l0) and the time where the
    record ends (the step end, or the event inside it). Evaluate a record at time t with
    :func:`dense_eval` at theta = (t − t0) / h.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from pipeline.bslip import _dop853_tableau as _tab

_C = _tab.C
_A = _tab.A
_B = _tab.B
_E3 = _tab.E3
_E5 = _tab.E5
_D = _tab.D


def _nonzero_rows(a):
    """The non-zero entries of the rows of ``a``, row by row in column order.

    Returns (start, columns, values): row ``i``'s entries are ``columns[start[i]:start[i + 1]]``
    and ``values[...]`` (numba reads these module arrays as compile-time constants)."""
    start = [0]
    columns = []
    values = []
    for row in a:
        for m, value in enumerate(row):
            if value != 0.0:
                columns.append(m)
                values.append(value)
        start.append(len(columns))
    return np.array(start, dtype=np.int64), np.array(columns, dtype=np.int64), np.array(values)


_NZ_START, _NZ_M, _NZ_C = _nonzero_rows(_A)

# integer status codes (same order as constants.STATUS_NAMES)
OK = 0
FALL = 1
FLIGHT_NOT_ALLOWED = 2
NO_TOUCHDOWN = 3
TOUCHDOWN_IMPOSSIBLE = 4
TENSION_AT_TOUCHDOWN = 5
INTEGRATION_FAILURE = 6
NO_LTP = 7
LEADING_LEG_UNLOADED = 8
NO_MIDPOINT = 9
INADMISSIBLE_STATE = 10
# step's status while it runs (never returned)
RUNNING = -1

EV_TOUCHDOWN = 1
EV_TAKEOFF = 2
EV_LIFTOFF = 3
EV_FLIGHT_TOUCHDOWN = 4
EV_LTP = 5
EV_MIDPOINT = 6

# Constants that compiled code passes to other kernels are numpy scalars: numba types a
# Python int or bool constant at a call site as a literal (Literal[int](0)) and compiles the
# callee once more for every literal value it sees; np.int64 / np.bool_ are plain int64 / bool.
PHASE_FLIGHT = np.int64(0)
PHASE_SINGLE = np.int64(1)
PHASE_DOUBLE = np.int64(2)

MODE_MAP = np.int64(0)  # stop at the next single-support LTP
# stop where the CoM passes the midpoint between the feet in double support
MODE_RESIDUAL = np.int64(1)

POLICY_APERTURE = np.int64(0)
POLICY_ATTACK = np.int64(1)
FLIGHT_ALLOWED = np.bool_(True)
NO_FLIGHT = np.bool_(False)

# event slots of integrate_phase (one event function each)
SLOT_TD = 0
SLOT_REST_A = 1
SLOT_REST_B = 2
SLOT_LTP = 3
SLOT_GROUND = 4
SLOT_REVERSE = 5
SLOT_MID = 6
N_SLOTS = 7

# integrate_phase's return when no event happened
PHASE_TIME_EXHAUSTED = -1
PHASE_FAILED = -2
PHASE_RUNNING = -3  # while integrate_phase runs (never returned)


@njit(cache=True)
def rhs(s, cfg, out):
    """Right-hand side of eqs. (3)–(4) for state ``s`` = (x, y, x', y') and contacts ``cfg``.

    ``cfg`` = (contact A, x_A, h_A, contact B, x_B, h_B, l0) with contact flags 0/1.
    Writes (x', y', x'', y'') into ``out``.
    """
    ax, ay = _accel_scalar(s[0], s[1], cfg[0], cfg[1], cfg[2], cfg[3], cfg[4], cfg[5], cfg[6])
    out[0] = s[2]
    out[1] = s[3]
    out[2] = ax
    out[3] = ay


@njit(cache=True)
def _accel_scalar(x, y, ca, xa, ha, cb, xb, hb, l0):
    """(x'', y'') of eqs. (3)–(4) with the contacts as scalars (LLVM inlines it into the stages).

    Scalars only: an array argument of an inlined function costs an atomic reference
    count increment and decrement per call (with the contacts as an array, 12 per step
    and a quarter of the map's time)."""
    ax = 0.0
    ay = -1.0
    if ca > 0.5:
        dx = x - xa
        dy = y - ha
        c = l0 / math.sqrt(dx * dx + dy * dy) - 1.0
        ax += dx * c
        ay += dy * c
    if cb > 0.5:
        dx = x - xb
        dy = y - hb
        c = l0 / math.sqrt(dx * dx + dy * dy) - 1.0
        ax += dx * c
        ay += dy * c
    return ax, ay


@njit(cache=True, inline="always")
def leg_angle(x, y, x_foot, h_foot):
    """Stance-leg angle α with the ground on the forward side (rad): π − atan2(y − h, x − x_F).

    90° at midstance, > 90° once the foot is behind the CoM.
    """
    return math.pi - math.atan2(y - h_foot, x - x_foot)


@njit(cache=True, inline="always")
def leg_angle_rate(s, x_foot, h_foot):
    """dα/dt of the leg to foot (x_foot, h_foot) for state ``s`` (rad per unit time)."""
    dx = s[0] - x_foot
    dy = s[1] - h_foot
    return (dy * s[2] - dx * s[3]) / (dx * dx + dy * dy)


@njit(cache=True)
def _event_values_scalar(t, x, y, u, v, phase, ca, xa, ha, cb, xb, hb, l0, policy, angle, sin_a, cos_a, h_next, alpha_to, omega, t_to, mode):  # fmt: skip
    """The event functions of :func:`_event_values` as a 7-tuple (slots ``_S_*``), scalars only."""
    g_td = -1.0
    g_rest_a = -1.0
    g_rest_b = -1.0
    g_ltp = -1.0
    g_ground = -1.0
    g_reverse = -1.0
    g_mid = -1.0
    if phase == PHASE_SINGLE:
        dx = x - xa
        dy = y - ha
        length = math.sqrt(dx * dx + dy * dy)
        if policy == 0:
            # sin(alpha - phi0) with alpha = pi - atan2(dy, dx): (dy cos phi0 + dx sin phi0) / l
            g_td = l0 * (dy * cos_a + dx * sin_a) / length - (y - h_next)
        else:
            g_td = (y - h_next) - l0 * sin_a
        g_rest_a = length - l0
        g_ltp = v
        g_ground = ha - y
        g_reverse = -u
    elif phase == PHASE_DOUBLE:
        dx = x - xa
        dy = y - ha
        g_rest_a = math.sqrt(dx * dx + dy * dy) - l0
        dx = x - xb
        dy = y - hb
        g_rest_b = math.sqrt(dx * dx + dy * dy) - l0
        g_ground = min(ha, hb) - y
        g_reverse = -u
        if mode == MODE_RESIDUAL:
            g_mid = x - 0.5 * (xa + xb)
    else:
        if policy == 0:
            sin_theta = math.sin(alpha_to + omega * (t - t_to) - angle)
        else:
            sin_theta = sin_a
        g_td = l0 * sin_theta - (y - h_next)
        g_ground = h_next - y
        g_reverse = -u
    return g_td, g_rest_a, g_rest_b, g_ltp, g_ground, g_reverse, g_mid


@njit(cache=True)
def _event_values(
    t, s, phase, cfg, policy, angle, sin_a, cos_a, h_next, alpha_to, omega, t_to, mode, g
):
    # straight-line array access around a scalar kernel: array arguments used across
    # branches cost atomic reference counting at every call (this runs at every step)
    vals = _event_values_scalar(
        t, s[0], s[1], s[2], s[3], phase, cfg[0], cfg[1], cfg[2], cfg[3], cfg[4], cfg[5],
        cfg[6], policy, angle, sin_a, cos_a, h_next, alpha_to, omega, t_to, mode,
    )  # fmt: skip
    g[0] = vals[0]
    g[1] = vals[1]
    g[2] = vals[2]
    g[3] = vals[3]
    g[4] = vals[4]
    g[5] = vals[5]
    g[6] = vals[6]


@njit(cache=True, inline="always")
def _rms_scaled(v, scale):
    total = 0.0
    for j in range(4):
        q = v[j] / scale[j]
        total += q * q
    return math.sqrt(total / 4.0)


# compiled on its own rather than inlined: it runs only without a step-size cap, and numba's
# inliner copies a function's IR block by block (its three inlined norms included)
@njit(cache=True)
def _initial_step(s, f, cfg, rtol, atol, work):
    scale = work[0]
    y1 = work[1]
    f1 = work[2]
    diff = work[3]
    for j in range(4):
        scale[j] = atol + abs(s[j]) * rtol
    d0 = _rms_scaled(s, scale)
    d1 = _rms_scaled(f, scale)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    for j in range(4):
        y1[j] = s[j] + h0 * f[j]
    rhs(y1, cfg, f1)
    for j in range(4):
        diff[j] = f1[j] - f[j]
    d2 = _rms_scaled(diff, scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1)


@njit(cache=True)
def _rk_step(s, f, h, cfg, K, y_new, stage):
    """One DOP853 step from (s, f) of size h into y_new; K[0..12] hold the stages (K[12] = f_new).

    A loop over the stages and the tableau's non-zero coefficients (:data:`_NZ_M`,
    :data:`_NZ_C`), each stage's sum in the order of the tableau's columns, so that the
    arithmetic is that of the written-out stages; ``stage`` is unused scratch kept for
    the interface."""
    ca = cfg[0]
    xa = cfg[1]
    ha = cfg[2]
    cb = cfg[3]
    xb = cfg[4]
    hb = cfg[5]
    l0 = cfg[6]
    x = s[0]
    y = s[1]
    u = s[2]
    v = s[3]
    for j in range(4):
        K[0, j] = f[j]
    px = x
    py = y
    pu = u
    pv = v
    for st in range(1, 13):
        # every stage's first non-zero coefficient is that of stage 0
        first = _NZ_START[st]
        c = _NZ_C[first]
        a0 = c * K[0, 0]
        a1 = c * K[0, 1]
        a2 = c * K[0, 2]
        a3 = c * K[0, 3]
        for q in range(first + 1, _NZ_START[st + 1]):
            m = _NZ_M[q]
            c = _NZ_C[q]
            a0 += c * K[m, 0]
            a1 += c * K[m, 1]
            a2 += c * K[m, 2]
            a3 += c * K[m, 3]
        px = x + h * a0
        py = y + h * a1
        pu = u + h * a2
        pv = v + h * a3
        ax, ay = _accel_scalar(px, py, ca, xa, ha, cb, xb, hb, l0)
        K[st, 0] = pu
        K[st, 1] = pv
        K[st, 2] = ax
        K[st, 3] = ay
    # stage 12 is the new state (the tableau's row 12 is B)
    y_new[0] = px
    y_new[1] = py
    y_new[2] = pu
    y_new[3] = pv


@njit(cache=True)
def _error_norm(s, y_new, h, K, rtol, atol):
    """scipy's DOP853 error norm of the last step (stages K, scale from s and y_new).

    Only the eight non-zero entries of E5 and E3 (stages 0, 5..11) are used, and each
    component is divided by its scale once: this norm runs at every step."""
    e5 = 0.0
    e3 = 0.0
    for j in range(4):
        inv = 1.0 / (atol + max(abs(s[j]), abs(y_new[j])) * rtol)
        k0 = K[0, j]
        k5 = K[5, j]
        k6 = K[6, j]
        k7 = K[7, j]
        k8 = K[8, j]
        k9 = K[9, j]
        k10 = K[10, j]
        k11 = K[11, j]
        a5 = (
            _E5[0] * k0
            + _E5[5] * k5
            + _E5[6] * k6
            + _E5[7] * k7
            + _E5[8] * k8
            + _E5[9] * k9
            + _E5[10] * k10
            + _E5[11] * k11
        ) * inv
        a3 = (
            _E3[0] * k0
            + _E3[5] * k5
            + _E3[6] * k6
            + _E3[7] * k7
            + _E3[8] * k8
            + _E3[9] * k9
            + _E3[10] * k10
            + _E3[11] * k11
        ) * inv
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * 4.0)


@njit(cache=True)
def _dense_coefficients(s, y_new, h, cfg, K, F, stage):
    """The 7th-order dense output of the last step (scipy's Dop853DenseOutput) into F (7, 4)."""
    for st in range(13, 16):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        for m in range(st):
            c = _A[st, m]
            if c != 0.0:
                a0 += c * K[m, 0]
                a1 += c * K[m, 1]
                a2 += c * K[m, 2]
                a3 += c * K[m, 3]
        ax, ay = _accel_scalar(
            s[0] + h * a0, s[1] + h * a1, cfg[0], cfg[1], cfg[2], cfg[3], cfg[4], cfg[5], cfg[6]
        )
        K[st, 0] = s[2] + h * a2
        K[st, 1] = s[3] + h * a3
        K[st, 2] = ax
        K[st, 3] = ay
    for j in range(4):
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
    """Evaluate the dense output ``F`` (7, 4) of a step starting at ``y_old`` at fraction ``theta``."""
    for j in range(4):
        acc = 0.0
        for i in range(7):
            acc += F[6 - i, j]
            if i % 2 == 0:
                acc *= theta
            else:
                acc *= 1.0 - theta
        out[j] = acc + y_old[j]


@njit(cache=True)
def integrate_phase(
    t0,
    s,
    h_start,
    t_end,
    h_max,
    phase,
    cfg,
    policy,
    angle,
    h_next,
    alpha_to,
    omega,
    t_to,
    mode,
    rtol,
    atol,
    budget,
    K,
    F,
    work,
    g_old,
    g_new,
    g_tmp,
    rec_t0,
    rec_h,
    rec_y0,
    rec_F,
    rec_cfg,
    n_rec,
    sin_a=math.nan,
    cos_a=math.nan,
):
    """Integrate one contact phase from (t0, s) until an event, ``t_end`` or failure.

    ``s`` is overwritten with the state at the end. Returns (slot or negative code,
    time, next step size, steps used, records used). ``budget`` bounds the steps.
    ``sin_a``, ``cos_a`` = sin/cos of ``angle`` (computed here when omitted).
    """
    if not (sin_a == sin_a):
        sin_a = math.sin(angle)
        cos_a = math.cos(angle)
    f = work[4]
    y_new = work[5]
    stage = work[6]
    probe = work[7]
    rhs(s, cfg, f)
    h = h_start
    if h <= 0.0:
        # the step-size cap is a good first guess (accepted steps are ~0.1 at 1e-11); the
        # Hairer heuristic starts far too small at an LTP and costs three extra steps
        h = 0.5 * h_max if math.isfinite(h_max) else _initial_step(s, f, cfg, rtol, atol, work)
    t = t0
    _event_values(
        t, s, phase, cfg, policy, angle, sin_a, cos_a, h_next, alpha_to, omega, t_to, mode, g_old
    )
    # a phase that starts at an LTP found on the dense output may carry ŷ' = -1e-16:
    # that LTP is the start, not an event
    if -1e-9 < g_old[SLOT_LTP] < 0.0:
        g_old[SLOT_LTP] = 0.0
    # a leg that starts the phase at rest length (just touched down) may dip and return
    # to rest length inside the first step: arm its event from zero (as scipy's g <= 0)
    zero_start_a = phase != PHASE_FLIGHT and abs(g_old[SLOT_REST_A]) <= 1e-12
    zero_start_b = phase == PHASE_DOUBLE and abs(g_old[SLOT_REST_B]) <= 1e-12
    if zero_start_a:
        g_old[SLOT_REST_A] = -0.0
    if zero_start_b:
        g_old[SLOT_REST_B] = -0.0
    first = True
    steps = 0
    rec_cap = rec_t0.shape[0]
    # one exit, at the loop's end: numba releases the array arguments and views at each
    # path out of the loop (16 reference-count decrements per path), which is code to
    # compile again in every kernel above this one
    outcome = PHASE_RUNNING
    while outcome == PHASE_RUNNING:
        if t >= t_end:
            outcome = PHASE_TIME_EXHAUSTED
        elif steps >= budget:
            outcome = PHASE_FAILED
        else:
            min_step = 10.0 * 2.220446049250313e-16 * max(abs(t), 1e-300)
            rejected = False
            while True:
                if h < min_step:
                    outcome = PHASE_FAILED
                    break
                h_try = min(h, h_max)
                if t + h_try > t_end:
                    h_try = t_end - t
                _rk_step(s, f, h_try, cfg, K, y_new, stage)
                err = _error_norm(s, y_new, h_try, K, rtol, atol)
                steps += 1
                if not (err == err) or not math.isfinite(y_new[0] + y_new[1] + y_new[2] + y_new[3]):
                    # non-finite: shrink hard
                    h = 0.2 * h_try
                    rejected = True
                    if steps >= budget:
                        outcome = PHASE_FAILED
                        break
                    continue
                if err < 1.0:
                    if not rejected and 10.0 * h_try >= h_max and err <= (0.9 * h_try / h_max) ** 8:
                        # the next step is capped at h_max anyway (h_try * factor >= h_max): a
                        # branch instead of the 8th root keeps err off the next step's critical path
                        h_used = h_try
                        h = h_max
                        break
                    if err == 0.0:
                        factor = 10.0
                    else:
                        # 0.9 err^(-1/8) by square roots (cheaper than pow)
                        factor = min(10.0, 0.9 / math.sqrt(math.sqrt(math.sqrt(err))))
                    if rejected:
                        factor = min(1.0, factor)
                    h_used = h_try
                    h = h_try * factor
                    break
                h = h_try * max(0.2, 0.9 / math.sqrt(math.sqrt(math.sqrt(err))))
                rejected = True
                if steps >= budget:
                    outcome = PHASE_FAILED
                    break
            if outcome == PHASE_RUNNING:
                t_new = t + h_used
                _event_values(
                    t_new, y_new, phase, cfg, policy, angle, sin_a, cos_a, h_next, alpha_to, omega, t_to,
                    mode, g_new,
                )  # fmt: skip
                best = -1
                best_theta = 2.0
                have_dense = False
                for slot in range(N_SLOTS):
                    from_zero = first and (
                        (slot == SLOT_REST_A and zero_start_a)
                        or (slot == SLOT_REST_B and zero_start_b)
                    )
                    grazing = False
                    if (
                        slot == SLOT_LTP
                        and phase == PHASE_SINGLE
                        and g_old[slot] < 0.0
                        and g_new[slot] < 0.0
                        and K[0, 3] > 0.0
                        and K[12, 3] < 0.0
                    ):
                        # y' has a maximum inside the step: it may touch zero there (grazing LTP)
                        if not have_dense:
                            _dense_coefficients(s, y_new, h_used, cfg, K, F, stage)
                            have_dense = True
                        for j in range(1, 16):
                            dense_eval(F, s, j / 16.0, probe)
                            if probe[3] >= 0.0:
                                grazing = True
                                break
                    if (g_old[slot] < 0.0 or from_zero or grazing) and (
                        g_new[slot] >= 0.0 or grazing
                    ):
                        if not have_dense:
                            _dense_coefficients(s, y_new, h_used, cfg, K, F, stage)
                            have_dense = True
                        a = 0.0
                        fa = g_old[slot]
                        b = 1.0
                        fb = g_new[slot]
                        if grazing:
                            b = j / 16.0
                            fb = probe[3]
                        if from_zero:
                            # find where the leg is compressed inside the step, if anywhere
                            fa = 0.0
                            for j in range(1, 16):
                                dense_eval(F, s, j / 16.0, probe)
                                _event_values(
                                    t + j / 16.0 * h_used, probe, phase, cfg, policy, angle, sin_a,
                                    cos_a, h_next, alpha_to, omega, t_to, mode, g_tmp,
                                )  # fmt: skip
                                if g_tmp[slot] < 0.0:
                                    a = j / 16.0
                                    fa = g_tmp[slot]
                                elif fa < 0.0:
                                    b = j / 16.0
                                    fb = g_tmp[slot]
                                    break
                            if not fa < 0.0:
                                # never compressed: it unloads at once
                                if 0.0 < best_theta:
                                    best_theta = 0.0
                                    best = slot
                                continue
                        # Illinois on the dense output
                        side = 0
                        c = 1.0
                        for _ in range(200):
                            c = (a * fb - b * fa) / (fb - fa)
                            dense_eval(F, s, c, probe)
                            _event_values(
                                t + c * h_used,
                                probe,
                                phase,
                                cfg,
                                policy,
                                angle,
                                sin_a,
                                cos_a,
                                h_next,
                                alpha_to,
                                omega,
                                t_to,
                                mode,
                                g_tmp,
                            )
                            fc = g_tmp[slot]
                            if fc == 0.0:
                                break
                            if fc > 0.0:
                                b = c
                                fb = fc
                                if side == -1:
                                    fa *= 0.5
                                side = -1
                            else:
                                a = c
                                fa = fc
                                if side == 1:
                                    fb *= 0.5
                                side = 1
                            # bracket below 1e-13 in time, or the event function at rounding level
                            if (b - a) * h_used <= 1e-13 or abs(fc) <= 1e-14:
                                break
                        if c < best_theta:
                            best_theta = c
                            best = slot
                if rec_cap > 0 and n_rec < rec_cap:
                    if not have_dense:
                        _dense_coefficients(s, y_new, h_used, cfg, K, F, stage)
                    rec_t0[n_rec] = t
                    rec_h[n_rec] = h_used
                    for j in range(4):
                        rec_y0[n_rec, j] = s[j]
                        for i in range(7):
                            rec_F[n_rec, i, j] = F[i, j]
                    for j in range(7):
                        rec_cfg[n_rec, j] = cfg[j]
                    rec_cfg[n_rec, 7] = t_new if best < 0 else t + best_theta * h_used
                    n_rec += 1
                if best >= 0:
                    dense_eval(F, s, best_theta, probe)
                    for j in range(4):
                        s[j] = probe[j]
                    outcome = best
                    t = t + best_theta * h_used
                else:
                    t = t_new
                    first = False
                    for j in range(4):
                        s[j] = y_new[j]
                        f[j] = K[12, j]
                    for j in range(N_SLOTS):
                        g_old[j] = g_new[j]
    return outcome, t, h, steps, n_rec


@njit(cache=True, inline="always")
def log_event(ev_kind, ev_t, ev_state, ev_aux, n, kind, t, s, a0, a1):
    """Record event ``n`` (kind, time, state, two auxiliary values) if the log has room."""
    if n < ev_kind.shape[0]:
        ev_kind[n] = kind
        ev_t[n] = t
        for j in range(4):
            ev_state[n, j] = s[j]
        ev_aux[n, 0] = a0
        ev_aux[n, 1] = a1
    return n + 1


# n_rec starts as the constant 0 and is passed to integrate_phase: typed int64 from the
# start, so that numba does not first compile integrate_phase for the literal 0
@njit(cache=True, locals={"n_rec": types.int64})
def step(
    state,
    x_foot,
    h_foot,
    h_next,
    policy,
    angle,
    l0,
    allow_flight,
    mode,
    rtol,
    atol,
    t_max,
    h_max,
    max_steps,
    out_state,
    ev_kind,
    ev_t,
    ev_state,
    ev_aux,
    rec_t0,
    rec_h,
    rec_y0,
    rec_F,
    rec_cfg,
):
    """Integrate one step from a single-support state to the next single-support LTP.

    Parameters
    ----------
    state : ndarray, shape (4,)
        (x, y, x', y') at the start, normally an LTP (y' = 0), on one leg whose foot is
        at (``x_foot``, ``h_foot``).
    x_foot, h_foot : float
        Stance foot position and ground height there.
    h_next : float
        Ground height of the next foothold(s): every touch-down in this call lands there.
    policy, angle, l0 : int, float, float
        0 = fixed aperture (angle = φ0), 1 = fixed attack (angle = α0), radians; l0 = k̂.
    allow_flight : bool
        Whether a flight phase may begin (else status FLIGHT_NOT_ALLOWED).
    mode : int
        MODE_MAP: stop at the next single-support LTP; MODE_RESIDUAL: stop where the
        CoM passes the midpoint between the feet in double support.
    rtol, atol, t_max, h_max, max_steps : float, float, float, float, int
        Tolerances, time bound of the call, largest integrator step (so that an event
        function cannot cross zero twice inside one step unseen), step budget of the call.
    out_state : ndarray, shape (4,)
        Receives the state at the end.
    ev_kind, ev_t, ev_state, ev_aux, rec_* : ndarray
        Event log and step recording, see the module docstring.

    Returns
    -------
    status : int
        One of the integer status codes (``constants.STATUS_NAMES`` order).
    n_events : int
        Number of events (may exceed the log's capacity; then status NO_LTP).
    t_end : float
        Time at the end.
    n_rec : int
        Number of recorded integrator steps.
    """
    max_events = ev_kind.shape[0]
    # one allocation for all scratch arrays (views into it): step() is called per map
    buf = np.empty(64 + 28 + 32 + 3 * N_SLOTS + 7 + 4)
    K = buf[0:64].reshape((16, 4))
    F = buf[64:92].reshape((7, 4))
    work = buf[92:124].reshape((8, 4))
    o = 124
    g_old = buf[o : o + N_SLOTS]
    g_new = buf[o + N_SLOTS : o + 2 * N_SLOTS]
    g_tmp = buf[o + 2 * N_SLOTS : o + 3 * N_SLOTS]
    o += 3 * N_SLOTS
    cfg = buf[o : o + 7]
    cfg[:] = 0.0
    s = buf[o + 7 : o + 11]
    for j in range(4):
        s[j] = state[j]
        out_state[j] = state[j]
    n_ev = 0
    n_rec = 0
    # One exit: every status is set inside one loop, which ends when a status is set
    # (no return or break). Numba releases the scratch views at each path out of the
    # loop (18 reference-count decrements per path), so a break per status was code to
    # compile again in every kernel above this one.
    status = RUNNING
    # admissibility of the start
    dx = s[0] - x_foot
    dy = s[1] - h_foot
    if not (
        math.isfinite(s[0] + s[1] + s[2] + s[3])
        and dy > 0.0
        and s[2] > 0.0
        and math.sqrt(dx * dx + dy * dy) <= l0
    ):
        status = INADMISSIBLE_STATE
    cfg[0] = 1.0
    cfg[1] = x_foot
    cfg[2] = h_foot
    cfg[3] = 0.0
    cfg[6] = l0
    # the swing foot must be on the near side of the ground at the start
    if status == RUNNING:
        if policy == 0:
            g0 = l0 * math.sin(leg_angle(s[0], s[1], x_foot, h_foot) - angle) - (s[1] - h_next)
        else:
            g0 = (s[1] - h_next) - l0 * math.sin(angle)
        if g0 >= 0.0:
            status = TOUCHDOWN_IMPOSSIBLE
    phase = PHASE_SINGLE
    sin_a = math.sin(angle)
    cos_a = math.cos(angle)
    t = 0.0
    h = -1.0
    alpha_to = 0.0
    omega = 0.0
    t_to = 0.0
    touched = False
    steps_left = max_steps
    while status == RUNNING:
        slot, t_new, h, used, n_rec = integrate_phase(
            t, s, h, t_max, h_max, phase, cfg, policy, angle, h_next, alpha_to, omega, t_to,
            mode, rtol, atol, steps_left, K, F, work, g_old, g_new, g_tmp, rec_t0, rec_h,
            rec_y0, rec_F, rec_cfg, n_rec, sin_a, cos_a,
        )  # fmt: skip
        steps_left -= used
        t = t_new
        for j in range(4):
            out_state[j] = s[j]
        if slot == PHASE_FAILED:
            status = INTEGRATION_FAILURE
        elif slot == PHASE_TIME_EXHAUSTED:
            if phase == PHASE_FLIGHT or (phase == PHASE_SINGLE and not touched):
                status = NO_TOUCHDOWN
            else:
                status = NO_LTP
        elif slot == SLOT_GROUND or slot == SLOT_REVERSE:
            status = FALL
        elif n_ev >= max_events:
            status = NO_LTP
        else:
            # the event that ended the phase, and its two auxiliary values
            kind = 0
            a0 = 0.0
            a1 = 0.0
            if phase == PHASE_SINGLE:
                if slot == SLOT_LTP:
                    kind = EV_LTP
                    a0 = cfg[1]
                    a1 = cfg[2]
                elif slot == SLOT_TD:
                    if policy == 0:
                        theta = leg_angle(s[0], s[1], cfg[1], cfg[2]) - angle
                    else:
                        theta = angle
                    kind = EV_TOUCHDOWN
                    a0 = s[0] + l0 * math.cos(theta)
                    a1 = h_next
                elif slot == SLOT_REST_A:
                    alpha_to = leg_angle(s[0], s[1], cfg[1], cfg[2])
                    omega = leg_angle_rate(s, cfg[1], cfg[2])
                    kind = EV_LIFTOFF
                    a0 = alpha_to
                    a1 = omega
            elif phase == PHASE_DOUBLE:
                if slot == SLOT_MID:
                    kind = EV_MIDPOINT
                    a0 = 0.5 * (cfg[1] + cfg[4])
                elif slot == SLOT_REST_A:
                    kind = EV_TAKEOFF
                    a0 = cfg[4]
                    a1 = cfg[5]
                elif slot == SLOT_REST_B:
                    status = LEADING_LEG_UNLOADED
            elif slot == SLOT_TD:
                if policy == 0:
                    theta = alpha_to + omega * (t - t_to) - angle
                else:
                    theta = angle
                kind = EV_FLIGHT_TOUCHDOWN
                a0 = s[0] + l0 * math.cos(theta)
                a1 = h_next
            if status == RUNNING and kind == 0:
                status = INTEGRATION_FAILURE
            if status == RUNNING:
                n_ev = log_event(ev_kind, ev_t, ev_state, ev_aux, n_ev, kind, t, s, a0, a1)
                # what follows the event
                if kind == EV_LTP:
                    status = NO_MIDPOINT if mode == MODE_RESIDUAL else OK
                elif kind == EV_MIDPOINT:
                    status = OK
                elif kind == EV_TOUCHDOWN or kind == EV_FLIGHT_TOUCHDOWN:
                    # the new foot at (a0, h_next)
                    if (s[0] - a0) * s[2] + (s[1] - h_next) * s[3] > 0.0:
                        status = TENSION_AT_TOUCHDOWN
                    else:
                        touched = True
                        if kind == EV_TOUCHDOWN:
                            cfg[3] = 1.0
                            cfg[4] = a0
                            cfg[5] = h_next
                            phase = PHASE_DOUBLE
                        else:
                            cfg[0] = 1.0
                            cfg[1] = a0
                            cfg[2] = h_next
                            cfg[3] = 0.0
                            phase = PHASE_SINGLE
                elif kind == EV_LIFTOFF:
                    if not allow_flight:
                        status = FLIGHT_NOT_ALLOWED
                    else:
                        t_to = t
                        cfg[0] = 0.0
                        cfg[3] = 0.0
                        phase = PHASE_FLIGHT
                elif mode == MODE_RESIDUAL:
                    # take-off: the end of a residual evaluation's double support
                    status = NO_MIDPOINT
                else:
                    # take-off: the leading leg becomes the stance leg
                    cfg[0] = 1.0
                    cfg[1] = cfg[4]
                    cfg[2] = cfg[5]
                    cfg[3] = 0.0
                    phase = PHASE_SINGLE
    return status, n_ev, t, n_rec


@njit(cache=True, inline="always")
def ltp_speed(x_rel, y, energy, l0):
    """Forward speed GR at an LTP (x̂_rel, ŷ) with energy Ê; NaN where the kinetic energy < 0.

    x̂' = √(2(Ê − ŷ − (l̂0 − l̂)²/2)), l̂ = √(x̂_rel² + ŷ²) (paper sec. 2.3.2, flat ground).
    """
    length = math.sqrt(x_rel * x_rel + y * y)
    kinetic = energy - y - 0.5 * (l0 - length) ** 2
    if kinetic <= 0.0:
        return math.nan
    return math.sqrt(2.0 * kinetic)


@njit(cache=True)
def poincare_map_nb(x_rel, y, energy, policy, angle, l0, allow_flight, rtol, atol, t_max, h_max, max_steps, out, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Poincaré map P(x̂_rel, ŷ) on flat ground: writes (x̂_rel, ŷ) of the next LTP into ``out``.

    The start state is (x̂_rel, ŷ, GR, 0) with GR from the energy, foot at x = 0.
    Returns (status code, number of events). ``out`` is NaN unless status is OK.
    """
    out[0] = math.nan
    out[1] = math.nan
    speed = ltp_speed(x_rel, y, energy, l0)
    if not (speed == speed):
        return INADMISSIBLE_STATE, 0
    # one allocation: start and end state, and zero-length views for "no step recording"
    buf = np.empty(8)
    s = buf[0:4]
    s[0] = x_rel
    s[1] = y
    s[2] = speed
    s[3] = 0.0
    end = buf[4:8]
    empty1 = buf[0:0]
    empty2 = empty1.reshape((0, 4))
    empty3 = empty1.reshape((0, 7, 4))
    empty4 = empty1.reshape((0, 8))
    status, n_ev, _, _ = step(
        s, 0.0, 0.0, 0.0, policy, angle, l0, allow_flight, MODE_MAP, rtol, atol, t_max,
        h_max, max_steps, end, ev_kind, ev_t, ev_state, ev_aux, empty1, empty1, empty2, empty3, empty4,
    )  # fmt: skip
    if status == OK:
        n = min(n_ev, ev_kind.shape[0]) - 1
        out[0] = end[0] - ev_aux[n, 0]
        out[1] = end[1]
    return status, n_ev


@njit(cache=True)
def symmetric_residual_nb(y, energy, policy, angle, l0, rtol, atol, t_max, h_max, max_steps, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Symmetric-orbit residual r(ŷ) = ŷ' where the CoM passes the midpoint between the feet.

    Starts from the LTP (x̂_rel = 0, ŷ) with GR from the energy. By time-reversal and mirror
    symmetry, ŷ is a symmetric fixed point exactly when r(ŷ) = 0, provided the sequence up
    to there is LTP → touch-down while rising → double support (check ``rising``).

    Returns
    -------
    status : int
        OK, or why no midpoint was reached (flight is never allowed here).
    residual : float
        ŷ' at the midpoint (NaN unless OK).
    rising : bool
        Whether the CoM was rising (ŷ' > 0) at touch-down.
    """
    speed = ltp_speed(0.0, y, energy, l0)
    if not (speed == speed):
        return INADMISSIBLE_STATE, math.nan, False
    buf = np.empty(8)
    s = buf[0:4]
    s[0] = 0.0
    s[1] = y
    s[2] = speed
    s[3] = 0.0
    end = buf[4:8]
    empty1 = buf[0:0]
    empty2 = empty1.reshape((0, 4))
    empty3 = empty1.reshape((0, 7, 4))
    empty4 = empty1.reshape((0, 8))
    status, n_ev, _, _ = step(
        s, 0.0, 0.0, 0.0, policy, angle, l0, NO_FLIGHT, MODE_RESIDUAL, rtol, atol, t_max,
        h_max, max_steps, end, ev_kind, ev_t, ev_state, ev_aux, empty1, empty1, empty2, empty3, empty4,
    )  # fmt: skip
    if status != OK:
        return status, math.nan, False
    rising = n_ev >= 2 and ev_kind[0] == EV_TOUCHDOWN and ev_state[0, 3] > 0.0
    return OK, end[3], rising


@njit(cache=True, inline="always")
def _solve2(a, b, c, d, r0, r1):
    det = a * d - b * c
    return (d * r0 - b * r1) / det, (-c * r0 + a * r1) / det


@njit(cache=True, inline="always")
def jacobian_nb(x_rel, y, energy, policy, angle, l0, step_size, central, rtol, atol, t_max, h_max, max_steps, J, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Linearized Poincaré map DP at (x̂_rel, ŷ) by finite differences into J (2, 2).

    ``central`` True: (P(s + h e_j) − P(s − h e_j)) / 2h; False: the paper's one-sided
    (P(s + h e_j) − P(s)) / h. Flight is allowed (the map is defined there).
    Returns the status code (OK only if every evaluation succeeded).
    """
    out_p = np.empty(2)
    out_m = np.empty(2)
    base = np.empty(2)
    if not central:
        st, _ = poincare_map_nb(x_rel, y, energy, policy, angle, l0, FLIGHT_ALLOWED, rtol, atol, t_max, h_max, max_steps, base, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if st != OK:
            return st
    for col in range(2):
        dxp = step_size if col == 0 else 0.0
        dyp = step_size if col == 1 else 0.0
        st, _ = poincare_map_nb(x_rel + dxp, y + dyp, energy, policy, angle, l0, FLIGHT_ALLOWED, rtol, atol, t_max, h_max, max_steps, out_p, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if st != OK:
            return st
        if central:
            st, _ = poincare_map_nb(x_rel - dxp, y - dyp, energy, policy, angle, l0, FLIGHT_ALLOWED, rtol, atol, t_max, h_max, max_steps, out_m, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
            if st != OK:
                return st
            J[0, col] = (out_p[0] - out_m[0]) / (2.0 * step_size)
            J[1, col] = (out_p[1] - out_m[1]) / (2.0 * step_size)
        else:
            J[0, col] = (out_p[0] - base[0]) / step_size
            J[1, col] = (out_p[1] - base[1]) / step_size
    return OK


# inlined: its one compiled caller on the way of `groundrun run` and `map` is the paper's search
# (paper_search_linearised), which compiles no kernel above step more by it
@njit(cache=True, inline="always")
def newton_nb(x_rel, y, energy, policy, angle, l0, tol, max_iter, fd_step, rtol, atol, t_max, h_max, max_steps, out, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Two-dimensional Newton–Raphson on P(s) − s from s = (x̂_rel, ŷ) (paper sec. 2.3.2).

    The Jacobian of each iteration is by forward differences of size ``fd_step``.
    Converged when max|P(s) − s| < ``tol``. Writes the last iterate into ``out``.

    Returns
    -------
    status : int
        OK unless a map evaluation failed (then that map's status).
    iterations : int
        Newton iterations used; -1 if it did not converge within ``max_iter`` (or the
        linear system became singular or the iterate non-finite).
    closure : float
        max|P(s) − s| at the last iterate.
    """
    p = np.empty(2)
    px = np.empty(2)
    py = np.empty(2)
    sx = x_rel
    sy = y
    closure = math.inf
    for it in range(max_iter + 1):
        out[0] = sx
        out[1] = sy
        st, _ = poincare_map_nb(sx, sy, energy, policy, angle, l0, FLIGHT_ALLOWED, rtol, atol, t_max, h_max, max_steps, p, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if st != OK:
            return st, it, closure
        f0 = p[0] - sx
        f1 = p[1] - sy
        closure = max(abs(f0), abs(f1))
        if closure < tol:
            return OK, it, closure
        if it == max_iter:
            break
        st, _ = poincare_map_nb(sx + fd_step, sy, energy, policy, angle, l0, FLIGHT_ALLOWED, rtol, atol, t_max, h_max, max_steps, px, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if st != OK:
            return st, it, closure
        st, _ = poincare_map_nb(sx, sy + fd_step, energy, policy, angle, l0, FLIGHT_ALLOWED, rtol, atol, t_max, h_max, max_steps, py, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if st != OK:
            return st, it, closure
        a = (px[0] - p[0]) / fd_step - 1.0
        c = (px[1] - p[1]) / fd_step
        b = (py[0] - p[0]) / fd_step
        d = (py[1] - p[1]) / fd_step - 1.0
        if a * d - b * c == 0.0:
            break
        ddx, ddy = _solve2(a, b, c, d, -f0, -f1)
        sx += ddx
        sy += ddy
        if not math.isfinite(sx + sy):
            break
    return OK, -1, closure


@njit(cache=True)
def symmetric_newton_nb(y, energy, policy, angle, l0, tol, max_iter, fd_step, rtol, atol, t_max, h_max, max_steps, out, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Fixed point of P from the seed (0, ŷ), using the orbit's symmetry first.

    Same arguments, result and convergence criterion (max|P(s) − s| < ``tol``) as
    :func:`newton_nb` from (0, ŷ); cheaper where the seed leads to a symmetric orbit.

    1. Secant iteration on the symmetric residual r(ŷ) of :func:`symmetric_residual_nb`
       (half a step per evaluation; the first slope by a forward difference of size
       ``fd_step``), while every iterate reaches the double-support midpoint, until the
       correction is below max(1e-11, 10 rtol)·max(1, ŷ); the last iterate must touch down
       rising.
    2. :func:`newton_nb` from (0, ŷ_r) with the remaining iteration budget: it returns at
       once when the map already closes there to ``tol`` (the root of r is a fixed point
       of P up to the integrator's error), else it polishes in 2-D.
    3. If step 1 leaves the symmetric-residual domain or does not converge, or step 2
       fails, the plain :func:`newton_nb` from the seed (the paper's algorithm) decides.

    Returns
    -------
    status, iterations, closure
        As :func:`newton_nb`; ``iterations`` counts the secant steps plus the 2-D Newton
        iterations of step 2, or only the 2-D iterations of the fallback in step 3.
    """
    y_cur = y
    st, r_cur, rising = symmetric_residual_nb(y_cur, energy, policy, angle, l0, rtol, atol, t_max, h_max, max_steps, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
    converged = False
    steps = 0
    if st == OK:
        y_prev = y_cur + fd_step
        st, r_prev, _ = symmetric_residual_nb(y_prev, energy, policy, angle, l0, rtol, atol, t_max, h_max, max_steps, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if st == OK:
            for _ in range(max_iter):
                if r_cur == 0.0:
                    converged = rising
                    break
                slope = (r_cur - r_prev) / (y_cur - y_prev)
                if not (math.isfinite(slope) and slope != 0.0):
                    break
                dy = -r_cur / slope
                y_prev = y_cur
                r_prev = r_cur
                y_cur = y_cur + dy
                steps += 1
                if not math.isfinite(y_cur):
                    break
                if abs(dy) <= max(1e-11, 10.0 * rtol) * max(1.0, abs(y_cur)):
                    # touch-down direction of the last evaluated iterate, ~1e-8 away (the
                    # acceptance checks it again on the full map at the fixed point)
                    converged = rising
                    break
                st, r_cur, rising = symmetric_residual_nb(y_cur, energy, policy, angle, l0, rtol, atol, t_max, h_max, max_steps, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
                if st != OK:
                    break
    if converged and steps < max_iter:
        st, it, closure = newton_nb(0.0, y_cur, energy, policy, angle, l0, tol, max_iter - steps, fd_step, rtol, atol, t_max, h_max, max_steps, out, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if st == OK and it >= 0:
            return OK, steps + it, closure
    return newton_nb(0.0, y, energy, policy, angle, l0, tol, max_iter, fd_step, rtol, atol, t_max, h_max, max_steps, out, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
