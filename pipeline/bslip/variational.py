"""Exact linearization of the Poincaré map: variational equations with saltation matrices.

The finite-difference DP (``fixed_point.linearized_map``, ``fast.jacobian_nb``) is accurate to
~1e-7 at best: the step h = 1e-5 trades truncation error h² against the map's integration
error rtol/h. Here DP is computed from the variational equations of the hybrid flow instead,
to the integrator's tolerance (~1e-11).

Method
    1. The compiled map (:func:`pipeline.bslip.fast.poincare_map_nb`, flight allowed) runs once
       and logs the step's events: their kinds, times and states, and the foot positions.
    2. Between consecutive logged events, the state and its sensitivity S = ∂z/∂p to the two
       map coordinates p = (x̂_rel, ŷ) are integrated together (12 equations: the 4-D state
       and the 4×2 sensitivity, dS/dt = Df(z) S) by DOP853 with error control on all twelve
       components (rtol = atol = ``VARIATIONAL_TOL``), restarting at each logged event state.
    3. At each event with event function g(z) = 0 and reset z⁺ = R(z⁻) the sensitivity jumps
       by the saltation matrix (Aizerman & Gantmacher; Müller 1995):

           S⁺ = [DR + (f⁺ − DR f⁻) ∇gᵀ / (∇g · f⁻)] S⁻.

       The state is extended by the foot positions x̂_A (stance), x̂_B (new foot) and, in
       flight, the fixed-aperture swing angle α and its rate ω (constant in their phases, so
       only the resets move them): touch-down x̂_B = x̂ + l̂0 cos θ(z) with θ = α(z) − φ0 or α0;
       take-off x̂_A ← x̂_B; lift-off α = α(z), ω = α̇(z); flight touch-down x̂_A = x̂ + l̂0 cos θ.
    4. The section: the end time is the LTP ŷ' = 0, so the sensitivity is projected along the
       flow, S ← (I − f e_ŷ'ᵀ / ŷ'') S, and DP is the (x̂ − x̂_A, ŷ) rows.

The start lies on the energy surface: (x̂_rel, ŷ, GR(x̂_rel, ŷ), 0) with GR from Ê
(``fast.ltp_speed``), so ∂x̂'/∂p = ∂GR/∂p is the first sensitivity's third row. This is the
paper's reduction of the 4-D state to the 2-D map (sec. 2.3.2): the section ŷ' = 0 and the
energy constraint.

Checks (``tests/bslip/test_variational.py``): DP equals central finite differences on the
reference path to 1e-6; the end sensitivity is tangent to the energy surface
(∇Ê · S = 0 to ~1e-11, which every saltation matrix must preserve); the 3-D map that keeps x̂'
free has eigenvalues {1, λ1, λ2} (the family of fixed points along Ê gives the eigenvalue 1).

Only flat ground (every foothold at height 0), as the Poincaré map.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pipeline.bslip import _dop853_tableau as _tab
from pipeline.bslip import fast
from pipeline.bslip.poincare import solver_option

#: Integrator tolerance (relative and absolute) of the variational equations.
VARIATIONAL_TOL = 1e-12

_C = _tab.C
_A = _tab.A
_B = _tab.B
_E3 = _tab.E3
_E5 = _tab.E5

_N = 12  # state (4) + sensitivity (4 x 2)
# extended-state indices for the saltation
_X, _Y, _U, _V, _XA, _XB, _AL, _OM = 0, 1, 2, 3, 4, 5, 6, 7

#: Status of a grazing event (∇g · f = 0): the map is not differentiable there.
NOT_DIFFERENTIABLE = -1


@njit(cache=True, inline="always")
def _leg_terms(x, y, xf, l0):
    """Force of one leg (dimensionless) and its Jacobian w.r.t. (dx, dy) = (x − x_F, y)."""
    dx = x - xf
    dy = y
    l2 = dx * dx + dy * dy
    length = math.sqrt(l2)
    c = l0 / length - 1.0
    q = l0 / (l2 * length)
    return dx * c, dy * c, c - q * dx * dx, -q * dx * dy, c - q * dy * dy


@njit(cache=True)
def _var_rhs(w, ca, xa, sa0, sa1, cb, xb, sb0, sb1, l0, out):
    """d/dt of w = (x, y, u, v, Sx0, Sx1, Sy0, Sy1, Su0, Su1, Sv0, Sv1).

    Contacts A and B (flags ``ca``, ``cb``) at x_A, x_B with sensitivities (sa0, sa1), (sb0, sb1).
    """
    x = w[0]
    y = w[1]
    ax = 0.0
    ay = -1.0
    du0 = 0.0
    du1 = 0.0
    dv0 = 0.0
    dv1 = 0.0
    if ca > 0.5:
        fx, fy, jxx, jxy, jyy = _leg_terms(x, y, xa, l0)
        ax += fx
        ay += fy
        ex0 = w[4] - sa0
        ex1 = w[5] - sa1
        du0 += jxx * ex0 + jxy * w[6]
        du1 += jxx * ex1 + jxy * w[7]
        dv0 += jxy * ex0 + jyy * w[6]
        dv1 += jxy * ex1 + jyy * w[7]
    if cb > 0.5:
        fx, fy, jxx, jxy, jyy = _leg_terms(x, y, xb, l0)
        ax += fx
        ay += fy
        ex0 = w[4] - sb0
        ex1 = w[5] - sb1
        du0 += jxx * ex0 + jxy * w[6]
        du1 += jxx * ex1 + jxy * w[7]
        dv0 += jxy * ex0 + jyy * w[6]
        dv1 += jxy * ex1 + jyy * w[7]
    out[0] = w[2]
    out[1] = w[3]
    out[2] = ax
    out[3] = ay
    out[4] = w[8]
    out[5] = w[9]
    out[6] = w[10]
    out[7] = w[11]
    out[8] = du0
    out[9] = du1
    out[10] = dv0
    out[11] = dv1


@njit(cache=True)
def _integrate_to(w, t0, t1, ca, xa, sa0, sa1, cb, xb, sb0, sb1, l0, tol, h_max, max_steps, K, work):  # fmt: skip
    """DOP853 (scipy's controller) on the 12 variational equations from t0 to exactly t1.

    Returns the number of steps, or -1 if the step size underflowed or the budget ran out.
    """
    f = work[0]
    y_new = work[1]
    stage = work[2]
    _var_rhs(w, ca, xa, sa0, sa1, cb, xb, sb0, sb1, l0, f)
    t = t0
    h = min(0.05, h_max, t1 - t0)
    steps = 0
    while t < t1:
        if steps >= max_steps:
            return -1
        h = min(h, h_max)
        last = False
        if t + h >= t1:
            h = t1 - t
            last = True
        if h <= 1e-15 * max(1.0, abs(t)):
            return -1
        for j in range(_N):
            K[0, j] = f[j]
        for s in range(1, 12):
            for j in range(_N):
                acc = 0.0
                for m in range(s):
                    acc += _A[s, m] * K[m, j]
                stage[j] = w[j] + h * acc
            _var_rhs(stage, ca, xa, sa0, sa1, cb, xb, sb0, sb1, l0, K[s])
        for j in range(_N):
            acc = 0.0
            for m in range(12):
                acc += _B[m] * K[m, j]
            y_new[j] = w[j] + h * acc
        _var_rhs(y_new, ca, xa, sa0, sa1, cb, xb, sb0, sb1, l0, K[12])
        e5 = 0.0
        e3 = 0.0
        for j in range(_N):
            sc = tol + max(abs(w[j]), abs(y_new[j])) * tol
            a5 = 0.0
            a3 = 0.0
            for m in range(13):
                a5 += _E5[m] * K[m, j]
                a3 += _E3[m] * K[m, j]
            a5 /= sc
            a3 /= sc
            e5 += a5 * a5
            e3 += a3 * a3
        if e5 == 0.0 and e3 == 0.0:
            err = 0.0
        else:
            err = h * e5 / math.sqrt((e5 + 0.01 * e3) * _N)
        steps += 1
        if err <= 1.0 and err == err:
            t = t1 if last else t + h
            for j in range(_N):
                w[j] = y_new[j]
                f[j] = K[12, j]
            factor = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** (-1.0 / 8.0))
            h = h * factor
        else:
            h = h * (max(0.2, 0.9 * err ** (-1.0 / 8.0)) if err == err else 0.2)
    return steps


@njit(cache=True, inline="always")
def _saltation(S, grad, f_minus, f_plus, DR):
    """S ← [DR + (f⁺ − DR f⁻) ∇gᵀ / (∇g · f⁻)] S on the 8-D extended state; False if grazing."""
    den = 0.0
    for i in range(8):
        den += grad[i] * f_minus[i]
    if not (abs(den) > 1e-300) or not math.isfinite(den):
        return False
    drf = np.zeros(8)
    for i in range(8):
        acc = 0.0
        for j in range(8):
            acc += DR[i, j] * f_minus[j]
        drf[i] = acc
    gs0 = 0.0
    gs1 = 0.0
    for i in range(8):
        gs0 += grad[i] * S[i, 0]
        gs1 += grad[i] * S[i, 1]
    new = np.zeros((8, 2))
    for i in range(8):
        a0 = 0.0
        a1 = 0.0
        for j in range(8):
            a0 += DR[i, j] * S[j, 0]
            a1 += DR[i, j] * S[j, 1]
        c = (f_plus[i] - drf[i]) / den
        new[i, 0] = a0 + c * gs0
        new[i, 1] = a1 + c * gs1
    for i in range(8):
        S[i, 0] = new[i, 0]
        S[i, 1] = new[i, 1]
    return True


@njit(cache=True)
def _accel(x, y, ca, xa, cb, xb, l0):
    ax = 0.0
    ay = -1.0
    if ca > 0.5:
        fx, fy, _, _, _ = _leg_terms(x, y, xa, l0)
        ax += fx
        ay += fy
    if cb > 0.5:
        fx, fy, _, _, _ = _leg_terms(x, y, xb, l0)
        ax += fx
        ay += fy
    return ax, ay


@njit(cache=True, inline="always")
def _angle_terms(x, y, xf):
    """Stance-leg angle α = π − atan2(y, x − x_F) and its partials (∂/∂x, ∂/∂y; ∂/∂x_F = −∂/∂x)."""
    dx = x - xf
    l2 = dx * dx + y * y
    return math.pi - math.atan2(y, dx), y / l2, -dx / l2


@njit(cache=True)
def section_jacobian_nb(x_rel, y, energy, policy, angle, l0, rtol, atol, t_max, h_max, max_steps, tol, J, S_end, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Exact DP of the Poincaré map at (x̂_rel, ŷ) into J (2, 2); flight allowed.

    ``S_end`` (8, 2) receives the projected sensitivity of the extended state
    (x̂, ŷ, x̂', ŷ', x̂_A, x̂_B, α, ω) at the next LTP. ``tol`` is the variational integrator's
    tolerance. Returns (status code, number of events); status ``NOT_DIFFERENTIABLE`` (−1)
    at a grazing event. The event log is left as :func:`fast.poincare_map_nb` wrote it.
    """
    S = np.zeros((8, 2))
    gr = fast.ltp_speed(x_rel, y, energy, l0)
    if gr == gr:
        # start on the section and on the energy surface: x' = GR(x_rel, y)
        length = math.sqrt(x_rel * x_rel + y * y)
        psi = l0 - length
        S[_X, 0] = 1.0
        S[_Y, 1] = 1.0
        S[_U, 0] = psi * x_rel / length / gr
        S[_U, 1] = (-1.0 + psi * y / length) / gr
    return propagate_nb(x_rel, y, energy, policy, angle, l0, rtol, atol, t_max, h_max, max_steps, tol, S, J, S_end, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip


@njit(cache=True, inline="always")
def propagate_nb(x_rel, y, energy, policy, angle, l0, rtol, atol, t_max, h_max, max_steps, tol, S, J, S_end, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Carry two sensitivity directions ``S`` (8, 2) of the start LTP through one step.

    The start state is the map's (x̂_rel, ŷ, GR from ``energy``, 0). ``S`` holds the
    derivatives of the extended start state (x̂, ŷ, x̂', ŷ', x̂_A, x̂_B, α, ω) along two
    directions (overwritten). At the next LTP writes the projected sensitivity into
    ``S_end`` and its (x̂ − x̂_A, ŷ) rows into ``J``. Returns as :func:`section_jacobian_nb`.
    """
    out = np.empty(2)
    for i in range(2):
        for j in range(2):
            J[i, j] = math.nan
    st, n_ev = fast.poincare_map_nb(x_rel, y, energy, policy, angle, l0, fast.FLIGHT_ALLOWED, rtol, atol, t_max, h_max, max_steps, out, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
    if st != fast.OK:
        return st, n_ev
    return _propagate_logged(x_rel, y, energy, policy, angle, l0, h_max, max_steps, tol, S, J, S_end, n_ev, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip


# A kernel of its own, called with the map's event log: it calls no kernel that integrates the
# map, so compiling it does not optimise and generate the integrator again, and the function
# that inlines propagate_nb does not copy this body's IR (numba's inliner copies a function's
# IR block by block, which for this body cost about as long as compiling it).
@njit(cache=True)
def _propagate_logged(x_rel, y, energy, policy, angle, l0, h_max, max_steps, tol, S, J, S_end, n_ev, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """The sensitivity propagation of :func:`propagate_nb` along the map's logged step.

    ``n_ev`` and the event log are those that :func:`pipeline.bslip.fast.poincare_map_nb`
    returned and wrote for the start (x̂_rel, ŷ) (status OK); the other arguments, the
    result and what is written are as in :func:`propagate_nb`.
    """
    n_ev = min(n_ev, ev_kind.shape[0])
    gr = fast.ltp_speed(x_rel, y, energy, l0)
    w = np.zeros(_N)
    K = np.zeros((13, _N))
    work = np.zeros((3, _N))
    grad = np.zeros(8)
    fm = np.zeros(8)
    fp = np.zeros(8)
    DR = np.zeros((8, 8))
    # phase configuration
    ca = 1.0
    xa = 0.0
    cb = 0.0
    xb = 0.0
    t_prev = 0.0
    z0 = x_rel
    z1 = y
    z2 = gr
    z3 = 0.0
    steps_left = max_steps
    for e in range(n_ev):
        # integrate state + sensitivity from the previous event state to this event's time
        w[0] = z0
        w[1] = z1
        w[2] = z2
        w[3] = z3
        w[4] = S[_X, 0]
        w[5] = S[_X, 1]
        w[6] = S[_Y, 0]
        w[7] = S[_Y, 1]
        w[8] = S[_U, 0]
        w[9] = S[_U, 1]
        w[10] = S[_V, 0]
        w[11] = S[_V, 1]
        t_e = ev_t[e]
        if ca < 0.5 and cb < 0.5:
            # flight: ballistic, the sensitivity's closed form; α moves at ω
            dt = t_e - t_prev
            w[4] += dt * S[_U, 0]
            w[5] += dt * S[_U, 1]
            w[6] += dt * S[_V, 0]
            w[7] += dt * S[_V, 1]
            S[_AL, 0] += dt * S[_OM, 0]
            S[_AL, 1] += dt * S[_OM, 1]
        elif t_e > t_prev:
            used = _integrate_to(w, t_prev, t_e, ca, xa, S[_XA, 0], S[_XA, 1], cb, xb, S[_XB, 0], S[_XB, 1], l0, tol, h_max, steps_left, K, work)  # fmt: skip
            if used < 0:
                return fast.INTEGRATION_FAILURE, n_ev
            steps_left -= used
        S[_X, 0] = w[4]
        S[_X, 1] = w[5]
        S[_Y, 0] = w[6]
        S[_Y, 1] = w[7]
        S[_U, 0] = w[8]
        S[_U, 1] = w[9]
        S[_V, 0] = w[10]
        S[_V, 1] = w[11]
        # the logged event state (the map's own trajectory) for the jump
        x = ev_state[e, 0]
        yy = ev_state[e, 1]
        u = ev_state[e, 2]
        v = ev_state[e, 3]
        kind = ev_kind[e]
        for i in range(8):
            grad[i] = 0.0
            fm[i] = 0.0
            fp[i] = 0.0
            for j in range(8):
                DR[i, j] = 1.0 if i == j else 0.0
        fm[_X] = u
        fm[_Y] = v
        fp[_X] = u
        fp[_Y] = v
        if kind == fast.EV_LTP:
            # project along the flow onto the section y' = 0, then read (x - x_A, y)
            ax, ay = _accel(x, yy, ca, xa, cb, xb, l0)
            fm[_U] = ax
            fm[_V] = ay
            if not abs(ay) > 1e-300:
                return NOT_DIFFERENTIABLE, n_ev
            s0 = S[_V, 0]
            s1 = S[_V, 1]
            for i in range(8):
                S[i, 0] -= fm[i] * s0 / ay
                S[i, 1] -= fm[i] * s1 / ay
            for c in range(2):
                J[0, c] = S[_X, c] - S[_XA, c]
                J[1, c] = S[_Y, c]
                for i in range(8):
                    S_end[i, c] = S[i, c]
            return fast.OK, n_ev
        elif kind == fast.EV_TOUCHDOWN:
            ax, ay = _accel(x, yy, ca, xa, 0.0, 0.0, l0)
            fm[_U] = ax
            fm[_V] = ay
            if policy == 0:
                al, dax, day = _angle_terms(x, yy, xa)
                th = al - angle
                # g = l0 sin(α − φ0) − y
                grad[_X] = l0 * math.cos(th) * dax
                grad[_Y] = l0 * math.cos(th) * day - 1.0
                grad[_XA] = -grad[_X]
                # x_B = x + l0 cos θ
                DR[_XB, _XB] = 0.0
                DR[_XB, _X] = 1.0 - l0 * math.sin(th) * dax
                DR[_XB, _Y] = -l0 * math.sin(th) * day
                DR[_XB, _XA] = l0 * math.sin(th) * dax
            else:
                grad[_Y] = 1.0
                DR[_XB, _XB] = 0.0
                DR[_XB, _X] = 1.0
            xb = ev_aux[e, 0]
            cb = 1.0
            ax2, ay2 = _accel(x, yy, ca, xa, cb, xb, l0)
            fp[_U] = ax2
            fp[_V] = ay2
        elif kind == fast.EV_TAKEOFF:
            ax, ay = _accel(x, yy, ca, xa, cb, xb, l0)
            fm[_U] = ax
            fm[_V] = ay
            dx = x - xa
            ll = math.sqrt(dx * dx + yy * yy)
            grad[_X] = dx / ll
            grad[_Y] = yy / ll
            grad[_XA] = -dx / ll
            # the leading foot becomes the stance foot
            DR[_XA, _XA] = 0.0
            DR[_XA, _XB] = 1.0
            xa = xb
            cb = 0.0
            ax2, ay2 = _accel(x, yy, ca, xa, cb, xb, l0)
            fp[_U] = ax2
            fp[_V] = ay2
        elif kind == fast.EV_LIFTOFF:
            ax, ay = _accel(x, yy, ca, xa, 0.0, 0.0, l0)
            fm[_U] = ax
            fm[_V] = ay
            dx = x - xa
            l2 = dx * dx + yy * yy
            ll = math.sqrt(l2)
            grad[_X] = dx / ll
            grad[_Y] = yy / ll
            grad[_XA] = -dx / ll
            al, dax, day = _angle_terms(x, yy, xa)
            num = yy * u - dx * v
            om = num / l2
            DR[_AL, _AL] = 0.0
            DR[_AL, _X] = dax
            DR[_AL, _Y] = day
            DR[_AL, _XA] = -dax
            DR[_OM, _OM] = 0.0
            DR[_OM, _X] = -v / l2 - num * 2.0 * dx / (l2 * l2)
            DR[_OM, _Y] = u / l2 - num * 2.0 * yy / (l2 * l2)
            DR[_OM, _U] = yy / l2
            DR[_OM, _V] = -dx / l2
            DR[_OM, _XA] = -DR[_OM, _X]
            ca = 0.0
            fp[_U] = 0.0
            fp[_V] = -1.0
            fp[_AL] = om
        elif kind == fast.EV_FLIGHT_TOUCHDOWN:
            fm[_U] = 0.0
            fm[_V] = -1.0
            # α and ω of the flight are those logged at the lift-off before this touch-down
            al_to = math.nan
            om = math.nan
            t_to = math.nan
            for q in range(e - 1, -1, -1):
                if ev_kind[q] == fast.EV_LIFTOFF:
                    al_to = ev_aux[q, 0]
                    om = ev_aux[q, 1]
                    t_to = ev_t[q]
                    break
            fm[_AL] = om
            if policy == 0:
                th = al_to + om * (t_e - t_to) - angle
                # g = l0 sin(α − φ0) − y
                grad[_Y] = -1.0
                grad[_AL] = l0 * math.cos(th)
                DR[_XA, _XA] = 0.0
                DR[_XA, _X] = 1.0
                DR[_XA, _AL] = -l0 * math.sin(th)
            else:
                grad[_Y] = -1.0
                DR[_XA, _XA] = 0.0
                DR[_XA, _X] = 1.0
            xa = ev_aux[e, 0]
            ca = 1.0
            cb = 0.0
            ax2, ay2 = _accel(x, yy, ca, xa, cb, xb, l0)
            fp[_U] = ax2
            fp[_V] = ay2
        else:
            return fast.INTEGRATION_FAILURE, n_ev
        if not _saltation(S, grad, fm, fp, DR):
            return NOT_DIFFERENTIABLE, n_ev
        z0 = x
        z1 = yy
        z2 = u
        z3 = v
        t_prev = t_e
    return fast.NO_LTP, n_ev


@njit(cache=True)
def newton_exact_nb(x_rel, y, energy, policy, angle, l0, tol, max_iter, rtol, atol, t_max, h_max, max_steps, var_tol, out, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Two-dimensional Newton–Raphson on P(s) − s with the exact DP of :func:`section_jacobian_nb`.

    Same arguments (without the finite-difference step, with the variational tolerance
    ``var_tol``), convergence criterion and result as :func:`pipeline.bslip.fast.newton_nb`.
    """
    p = np.empty(2)
    J = np.empty((2, 2))
    S_end = np.empty((8, 2))
    sx = x_rel
    sy = y
    closure = math.inf
    for it in range(max_iter + 1):
        out[0] = sx
        out[1] = sy
        st, _ = fast.poincare_map_nb(sx, sy, energy, policy, angle, l0, fast.FLIGHT_ALLOWED, rtol, atol, t_max, h_max, max_steps, p, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if st != fast.OK:
            return st, it, closure
        f0 = p[0] - sx
        f1 = p[1] - sy
        closure = max(abs(f0), abs(f1))
        if closure < tol:
            return fast.OK, it, closure
        if it == max_iter:
            break
        st, _ = section_jacobian_nb(sx, sy, energy, policy, angle, l0, rtol, atol, t_max, h_max, max_steps, var_tol, J, S_end, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if st != fast.OK:
            # grazing or failure of the linearization: a Newton failure, not a map failure
            break
        a = J[0, 0] - 1.0
        b = J[0, 1]
        c = J[1, 0]
        d = J[1, 1] - 1.0
        det = a * d - b * c
        if det == 0.0 or not math.isfinite(det):
            break
        sx += (d * -f0 - b * -f1) / det
        sy += (-c * -f0 + a * -f1) / det
        if not math.isfinite(sx + sy):
            break
    return fast.OK, -1, closure


def _log_arrays(n):
    return np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros((n, 4)), np.zeros((n, 2))


def exact_jacobian(x_rel_hat, y_hat, *, k_hat, energy_hat, policy_code, angle, tol=VARIATIONAL_TOL, rtol=None, atol=None, max_step_time=None, max_steps=None, max_events=None, max_step_size=None):  # fmt: skip
    """Exact DP of the Poincaré map at (x̂_rel, ŷ) from the variational equations.

    Parameters
    ----------
    x_rel_hat, y_hat : float
        Point of the section (LTP, ŷ' = 0), dimensionless; x̂' follows from ``energy_hat``.
    k_hat, energy_hat : float
        Dimensionless stiffness (= leg rest length) and energy.
    policy_code, angle : int, float
        0 = fixed aperture (``angle`` = φ0), 1 = fixed attack (α0), radians.
    tol : float
        Relative and absolute tolerance of the variational integration (default 1e-12).
    rtol, atol, max_step_time, max_steps, max_events, max_step_size : optional
        The compiled map's options (``[solver]`` settings by default).

    Returns
    -------
    status : int
        0 (ok), a map status code, or ``NOT_DIFFERENTIABLE`` (−1) at a grazing event.
    J : ndarray, shape (2, 2)
        ∂(x̂_rel, ŷ)_{i+1} / ∂(x̂_rel, ŷ)_i (NaN unless ok).
    S_end : ndarray, shape (8, 2)
        Sensitivity of (x̂, ŷ, x̂', ŷ', x̂_A, x̂_B, α, ω) at the next LTP.
    """
    n = solver_option("max_events", max_events)
    J = np.full((2, 2), np.nan)
    S_end = np.full((8, 2), np.nan)
    st, _ = section_jacobian_nb(
        float(x_rel_hat), float(y_hat), float(energy_hat), int(policy_code), float(angle),
        float(k_hat), float(solver_option("fast_rtol", rtol)), float(solver_option("fast_atol", atol)),
        float(solver_option("max_step_time", max_step_time)),
        float(solver_option("max_step_size", max_step_size)),
        int(solver_option("max_integrator_steps", max_steps)), float(tol), J, S_end, *_log_arrays(n),
    )  # fmt: skip
    return int(st), J, S_end


def section_map_3d_jacobian(x_rel_hat, y_hat, *, k_hat, energy_hat, policy_code, angle, tol=VARIATIONAL_TOL, **map_options):  # fmt: skip
    """Jacobian (3, 3) of the section map (x̂_rel, ŷ, x̂') → (x̂_rel, ŷ, x̂') with x̂' free.

    Off the energy surface: the 4-D state reduced by the section ŷ' = 0 only. Energy is
    conserved, so at a fixed point this map has the eigenvalue 1 (along the family of fixed
    points in Ê) beside the two eigenvalues of the 2-D map (an invariant of the exact DP).
    Returns (status, J3).
    """
    n = solver_option("max_events", map_options.get("max_events"))
    args = (
        float(x_rel_hat), float(y_hat), float(energy_hat), int(policy_code), float(angle),
        float(k_hat), float(solver_option("fast_rtol", map_options.get("rtol"))),
        float(solver_option("fast_atol", map_options.get("atol"))),
        float(solver_option("max_step_time", map_options.get("max_step_time"))),
        float(solver_option("max_step_size", map_options.get("max_step_size"))),
        int(solver_option("max_integrator_steps", map_options.get("max_steps"))), float(tol),
    )  # fmt: skip
    J3 = np.full((3, 3), np.nan)
    columns = []
    for pair in ((_X, _Y), (_U, _U)):
        S = np.zeros((8, 2))
        S[pair[0], 0] = 1.0
        S[pair[1], 1] = 1.0
        J = np.empty((2, 2))
        S_end = np.empty((8, 2))
        st, _ = propagate_nb(*args, S, J, S_end, *_log_arrays(n))
        if st != 0:
            return int(st), J3
        for c in range(2):
            columns.append((S_end[_X, c] - S_end[_XA, c], S_end[_Y, c], S_end[_U, c]))
    J3[:, 0], J3[:, 1], J3[:, 2] = columns[0], columns[1], columns[2]
    return 0, J3
