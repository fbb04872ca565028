"""Compiled steps-to-fall run: the BSLIP over uneven ground, one foothold height per touch-down.

A thin numba layer over the solver's compiled integrator
(:func:`pipeline.bslip.fast.integrate_phase`: DOP853 with dense output and event
location, the same equations and event functions as :func:`pipeline.bslip.fast.step`).
:func:`pipeline.bslip.fast.step` integrates one LTP-to-LTP step with a single ground
height for every touch-down of the call and fixed failure rules; a perturbation run
needs a ground height per foothold, counts steps over many calls and applies the
configurable rules of :mod:`pipeline.perturb.rules`, so the hybrid phase sequence is
driven here:

- single support: touch-down of the swing leg (fixed aperture: foot at angle α − φ0
  reaches the next foothold's ground; fixed attack: ŷ − h = l̂0 sin α0 rising), lift-off
  of the stance leg at its rest length (flight), the LTP (ŷ' crossing 0 upwards), the
  CoM reaching the stance foothold, the forward speed reversing;
- double support: take-off of the hind leg at rest length, the front leg unloading
  first, ground, reversal;
- flight: the policy is kept (fixed aperture: both legs rotate at the stance leg's
  angular speed just before lift-off, paper sec. 2.3.2); touch-down when the swing
  foot reaches the next foothold's ground.

Energy Ê = ŷ + (x̂'² + ŷ'²)/2 + Σ (l̂0 − l̂_i)²/2 is conserved by the equations whatever
the foothold heights (ŷ is measured from level 0), so a step down and back up
restores the level-ground energy exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pipeline.bslip.fast import (
    MODE_MAP,
    N_SLOTS,
    PHASE_DOUBLE,
    PHASE_FAILED,
    PHASE_FLIGHT,
    PHASE_SINGLE,
    PHASE_TIME_EXHAUSTED,
    SLOT_GROUND,
    SLOT_LTP,
    SLOT_REST_A,
    SLOT_REST_B,
    SLOT_REVERSE,
    SLOT_TD,
    integrate_phase,
    leg_angle,
    leg_angle_rate,
    log_event,
)

# fall reasons (index into pipeline.perturb.rules.FALL_REASONS)
R_NONE = 0
R_GROUND = 1
R_BACKWARD = 2
R_NO_TOUCHDOWN = 3
R_TOUCHDOWN_IMPOSSIBLE = 4
R_TENSION = 5
R_LEADING_UNLOADED = 6
R_FLIGHT_NOT_ALLOWED = 7
R_NO_LTP = 8
R_INTEGRATION_FAILURE = 9
R_INADMISSIBLE = 10

# event kinds of the run log
EV_TOUCHDOWN = 1
EV_TAKEOFF = 2
EV_LIFTOFF = 3
EV_FLIGHT_TOUCHDOWN = 4
EV_LTP = 5
EV_STEP = 7  # a step was counted (aux: steps, foothold)
EV_LEADING_LIFTOFF = 8  # the front leg lifted off in double support (rule "swing")
EV_END = 9  # end of the run (aux: fall reason code, steps)

# indices of the integer result vector
OUT_STEPS = 0
OUT_REASON = 1
OUT_FIRST_FLIGHT_STEP = 2
OUT_FIRST_FLIGHT_FOOTHOLD = 3
OUT_FLIGHTS = 4
OUT_FOOTHOLDS = 5
OUT_EVENTS = 6
OUT_RECORDS = 7
N_OUT = 8


@njit(cache=True)
def _height(footholds, n):
    # ground height of foothold n (1-based); level ground beyond the array
    if 1 <= n <= footholds.shape[0]:
        return footholds[n - 1]
    return 0.0


@njit(cache=True)
def _touchdown_gap(s, cfg, policy, angle, h_next):
    # single-support touch-down function of pipeline.bslip.fast: >= 0 means the swing
    # foot is on the far side of the ground (aperture: below it; attack: CoM above
    # the mathematical touch-down height)
    if policy == 0:
        return cfg[6] * math.sin(leg_angle(s[0], s[1], cfg[1], cfg[2]) - angle) - (s[1] - h_next)
    return (s[1] - h_next) - cfg[6] * math.sin(angle)


@njit(cache=True)
def run_perturbation_nb(
    state,
    footholds,
    policy,
    angle,
    l0,
    max_steps,
    step_rule,
    allow_flight,
    unloading_rule,
    leading_rule,
    below_ground_rule,
    rtol,
    atol,
    max_step_time,
    h_max,
    max_integrator_steps,
    max_events_per_step,
    out,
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
    """Run the BSLIP from a single-support state over per-foothold ground until a fall or the cap.

    Parameters
    ----------
    state : ndarray, shape (4,)
        (x̂, ŷ, x̂', ŷ') at the start (normally the fixed point's LTP), on one leg whose
        foot is at (0, 0).
    footholds : ndarray, shape (m,)
        Ground height of footholds 1..m (touch-down order); level 0 beyond.
    policy, angle, l0 : int, float, float
        0 = fixed aperture (angle = φ0), 1 = fixed attack (angle = α0), radians; l0 = k̂.
    max_steps : int
        Step cap.
    step_rule, allow_flight, unloading_rule, leading_rule, below_ground_rule : int
        Codes of :meth:`pipeline.perturb.rules.Rules.codes`.
    rtol, atol : float
        Integrator tolerances.
    max_step_time : float
        Dimensionless time allowed per step (no count within it ends the run).
    h_max : float
        Largest integrator step (``[solver] max_step_size``).
    max_integrator_steps : int
        Integrator step budget of one phase.
    max_events_per_step : int
        Phase changes allowed per step.
    out : ndarray of int64, shape (N_OUT,)
        Receives steps, fall-reason code, first flight step (-1 none), the foothold its
        flight aimed at (-1), number of flights, touch-downs made, events logged, records.
    ev_kind, ev_t, ev_state, ev_aux : ndarray
        Event log, shapes (E,), (E,), (E, 4), (E, 2); E = 0 for none.
    rec_t0, rec_h, rec_y0, rec_F, rec_cfg : ndarray
        Integrator step records for drawing (see :mod:`pipeline.bslip.fast`); length 0 for none.

    Returns
    -------
    float
        Dimensionless time at the end of the run.
    """
    K = np.empty((16, 4))
    F = np.empty((7, 4))
    work = np.empty((8, 4))
    g_old = np.empty(N_SLOTS)
    g_new = np.empty(N_SLOTS)
    g_tmp = np.empty(N_SLOTS)
    cfg = np.zeros(7)
    s = np.empty(4)
    for j in range(4):
        s[j] = state[j]
    for j in range(N_OUT):
        out[j] = 0
    out[OUT_FIRST_FLIGHT_STEP] = -1
    out[OUT_FIRST_FLIGHT_FOOTHOLD] = -1
    n_ev = 0
    n_rec = 0
    t = 0.0
    dx0 = s[0]
    if not (
        math.isfinite(s[0] + s[1] + s[2] + s[3])
        and s[1] > 0.0
        and s[2] > 0.0
        and math.sqrt(dx0 * dx0 + s[1] * s[1]) <= l0
    ):
        out[OUT_REASON] = R_INADMISSIBLE
        return t
    cfg[0] = 1.0
    cfg[1] = 0.0
    cfg[2] = 0.0
    cfg[6] = l0
    phase = PHASE_SINGLE
    steps = 0
    foothold = 0  # touch-downs made so far
    touched = False  # a new foothold since the last counted step
    check_start = True  # single support just began: apply the below-ground rule
    h = -1.0
    alpha_to = 0.0
    omega = 0.0
    t_to = 0.0
    t_count = 0.0
    events_this_step = 0
    reason = R_NONE
    while True:
        h_next = _height(footholds, foothold + 1)
        if phase == PHASE_SINGLE and check_start:
            check_start = False
            # aperture: checked when single support begins; attack: at the LTP (start of
            # the run, then at every single-support LTP before touch-down), where the CoM
            # starts rising
            if below_ground_rule == 0 and _touchdown_gap(s, cfg, policy, angle, h_next) >= 0.0:
                reason = R_TOUCHDOWN_IMPOSSIBLE
                break
        if events_this_step > max_events_per_step:
            reason = R_NO_LTP
            break
        # keywords, so that a reordering of the solver's private signature cannot shift them
        slot, t_new, h, _, n_rec = integrate_phase(
            t0=t, s=s, h_start=h, t_end=t_count + max_step_time, h_max=h_max, phase=phase,
            cfg=cfg, policy=policy, angle=angle, h_next=h_next, alpha_to=alpha_to,
            omega=omega, t_to=t_to, mode=MODE_MAP, rtol=rtol, atol=atol,
            budget=max_integrator_steps, K=K, F=F, work=work, g_old=g_old, g_new=g_new,
            g_tmp=g_tmp, rec_t0=rec_t0, rec_h=rec_h, rec_y0=rec_y0, rec_F=rec_F,
            rec_cfg=rec_cfg, n_rec=n_rec,
        )  # fmt: skip
        t = t_new
        events_this_step += 1
        if slot == PHASE_FAILED:
            reason = R_INTEGRATION_FAILURE
            break
        if slot == PHASE_TIME_EXHAUSTED:
            reason = R_NO_LTP if touched else R_NO_TOUCHDOWN
            break
        if slot == SLOT_GROUND:
            reason = R_GROUND
            break
        if slot == SLOT_REVERSE:
            reason = R_BACKWARD
            break
        counted = False
        if phase == PHASE_SINGLE:
            if slot == SLOT_LTP:
                n_ev = log_event(
                    ev_kind, ev_t, ev_state, ev_aux, n_ev, EV_LTP, t, s, cfg[1], cfg[2]
                )
                if touched and step_rule == 0:
                    counted = True
                if policy == 1:
                    check_start = True
            elif slot == SLOT_TD:
                if policy == 0:
                    theta = leg_angle(s[0], s[1], cfg[1], cfg[2]) - angle
                else:
                    theta = angle
                xf = s[0] + l0 * math.cos(theta)
                if (s[0] - xf) * s[2] + (s[1] - h_next) * s[3] > 0.0:
                    if unloading_rule == 0:
                        n_ev = log_event(
                            ev_kind, ev_t, ev_state, ev_aux, n_ev, EV_TOUCHDOWN, t, s, xf, h_next
                        )
                        reason = R_TENSION
                        break
                    continue  # the foot passes; it touches down when it next reaches the ground
                foothold += 1
                n_ev = log_event(
                    ev_kind, ev_t, ev_state, ev_aux, n_ev, EV_TOUCHDOWN, t, s, xf, h_next
                )
                cfg[3] = 1.0
                cfg[4] = xf
                cfg[5] = h_next
                phase = PHASE_DOUBLE
                touched = True
            elif slot == SLOT_REST_A:
                alpha_to = leg_angle(s[0], s[1], cfg[1], cfg[2])
                omega = leg_angle_rate(s, cfg[1], cfg[2])
                n_ev = log_event(
                    ev_kind, ev_t, ev_state, ev_aux, n_ev, EV_LIFTOFF, t, s, alpha_to, omega
                )
                if out[OUT_FIRST_FLIGHT_STEP] < 0:
                    out[OUT_FIRST_FLIGHT_STEP] = steps + 1
                    out[OUT_FIRST_FLIGHT_FOOTHOLD] = foothold + 1
                out[OUT_FLIGHTS] += 1
                if allow_flight == 0:
                    reason = R_FLIGHT_NOT_ALLOWED
                    break
                t_to = t
                cfg[0] = 0.0
                cfg[3] = 0.0
                phase = PHASE_FLIGHT
            else:
                reason = R_INTEGRATION_FAILURE
                break
        elif phase == PHASE_DOUBLE:
            if slot == SLOT_REST_A:
                n_ev = log_event(
                    ev_kind, ev_t, ev_state, ev_aux, n_ev, EV_TAKEOFF, t, s, cfg[4], cfg[5]
                )
                cfg[0] = 1.0
                cfg[1] = cfg[4]
                cfg[2] = cfg[5]
                cfg[3] = 0.0
                phase = PHASE_SINGLE
                check_start = policy == 0
                if step_rule == 1:
                    counted = True
            elif slot == SLOT_REST_B:
                n_ev = log_event(
                    ev_kind, ev_t, ev_state, ev_aux, n_ev, EV_LEADING_LIFTOFF, t, s, cfg[4], cfg[5]
                )
                if leading_rule == 0:
                    reason = R_LEADING_UNLOADED
                    break
                cfg[3] = 0.0
                phase = PHASE_SINGLE
                check_start = policy == 0
            else:
                reason = R_INTEGRATION_FAILURE
                break
        else:
            if slot == SLOT_TD:
                if policy == 0:
                    theta = alpha_to + omega * (t - t_to) - angle
                else:
                    theta = angle
                xf = s[0] + l0 * math.cos(theta)
                if (s[0] - xf) * s[2] + (s[1] - h_next) * s[3] > 0.0:
                    if unloading_rule == 0:
                        n_ev = log_event(
                            ev_kind,
                            ev_t,
                            ev_state,
                            ev_aux,
                            n_ev,
                            EV_FLIGHT_TOUCHDOWN,
                            t,
                            s,
                            xf,
                            h_next,
                        )
                        reason = R_TENSION
                        break
                    continue
                foothold += 1
                n_ev = log_event(
                    ev_kind, ev_t, ev_state, ev_aux, n_ev, EV_FLIGHT_TOUCHDOWN, t, s, xf, h_next
                )
                cfg[0] = 1.0
                cfg[1] = xf
                cfg[2] = h_next
                cfg[3] = 0.0
                phase = PHASE_SINGLE
                touched = True
                check_start = policy == 0
                if step_rule == 1:
                    counted = True
            else:
                reason = R_INTEGRATION_FAILURE
                break
        if counted:
            steps += 1
            touched = False
            t_count = t
            events_this_step = 0
            n_ev = log_event(ev_kind, ev_t, ev_state, ev_aux, n_ev, EV_STEP, t, s, steps, foothold)
            if steps >= max_steps:
                break
    n_ev = log_event(ev_kind, ev_t, ev_state, ev_aux, n_ev, EV_END, t, s, reason, steps)
    out[OUT_STEPS] = steps
    out[OUT_REASON] = reason
    out[OUT_FOOTHOLDS] = foothold
    out[OUT_EVENTS] = n_ev
    out[OUT_RECORDS] = n_rec
    return t
