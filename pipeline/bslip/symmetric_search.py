"""Exhaustive search for the symmetric grounded-running fixed points at one parameter point.

By the time-reversal and mirror symmetry of eqs. (3)–(4) (Andrada et al. 2013), the step
from the LTP (x̂_rel = 0, ŷ) is a symmetric fixed point exactly when ŷ' = 0 as the CoM
passes the midpoint between the feet in double support, after a touch-down while the CoM
rises (:func:`pipeline.bslip.fast.symmetric_residual_nb`): a scalar root problem
r(ŷ) = 0. The admissible heights (:func:`pipeline.bslip.search_common.admissible_interval`)
are the open interval of conditions I and II (ψ = k̂ − ŷ > 1, positive kinetic energy,
ŷ > 0) intersected with the heights from which the touch-down condition can still be met
(fixed aperture: swing foot above the ground at the LTP, ŷ > k̂ cos φ0; fixed attack:
ŷ < k̂ sin α0). An empty interval rejects the point at no integration cost. Otherwise r is
sampled at ``residual_samples`` heights (Chebyshev–Lobatto spaced by default, denser near
both bounds where the orbits change fastest). A sample is valid when the sequence LTP → TD →
midpoint is reached; every sign change between neighbouring valid samples is a bracket,
polished by the Illinois method to ``root_tolerance``. At the edges of the valid runs the
validity boundary is located by bisection and the residual there checked for a sign
change, so that a root next to a failure region is not lost; and where |r| has a local
minimum between samples of one sign, a parabolic search for that minimum looks for a pair
of close roots (a fold of the fixed points) and splits it into two brackets. Every root is
verified on the full Poincaré map (:func:`verify_root`): the sequence LTP → TD (rising) →
TO → LTP, closure |P(s) − s| <= ``closure_tolerance`` and ψ > ``min_psi``.

Everything here is ``@njit(cache=True)``; options come as the vectors ``iopt`` / ``fopt``
of :mod:`pipeline.bslip.search_common`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pipeline.bslip import fast
from pipeline.bslip.search_common import (
    F_CLOSURE,
    F_CONTACT,
    F_DS,
    F_E,
    F_GR,
    F_PERIOD,
    F_PSI,
    F_TD,
    F_THETA,
    F_XREL,
    F_Y,
    FO_ATOL,
    FO_CLOSURE,
    FO_EDGEFRAC,
    FO_HMAX,
    FO_MATCH,
    FO_MINPSI,
    FO_ROOTTOL,
    FO_RTOL,
    FO_TMAX,
    IO_COSINE,
    IO_EDGE,
    IO_EMODE,
    IO_FOLD,
    IO_MAXSTEPS,
    IO_ROOTIT,
    IO_SAMPLES,
    N_ORBIT,
    ST_CLOSURE_ABOVE_TOLERANCE,
    ST_NO_SIGN_CHANGE,
    ST_NOT_GROUNDED_RUNNING,
    ST_OK,
    ST_SAMPLE_FAILURE,
    ST_TOUCHDOWN_NOT_RISING,
    energy_for,
)


@njit(cache=True, inline="always")
def _residual(y, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux):
    energy = energy_for(y, k_hat, third, iopt[IO_EMODE])
    st, r, rising = fast.symmetric_residual_nb(
        y, energy, policy, angle, k_hat, fopt[FO_RTOL], fopt[FO_ATOL], fopt[FO_TMAX], fopt[FO_HMAX],
        iopt[IO_MAXSTEPS], ev_kind, ev_t, ev_state, ev_aux,
    )  # fmt: skip
    return st, r, rising


@njit(cache=True, inline="always")
def _polish(a, fa, b, fb, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Illinois method on a bracket [a, b] of r with fa·fb < 0; returns (root, |r| there, evals, ok).

    ``ok`` is False when an evaluation inside the bracket was invalid (the residual is not
    continuous there); the bracket then shrinks towards the valid side that keeps the sign change.
    """
    tol = fopt[FO_ROOTTOL]
    side = 0
    evals = 0
    c = a
    fc = fa
    for _ in range(iopt[IO_ROOTIT]):
        if fb == fa:
            c = 0.5 * (a + b)
        else:
            c = (a * fb - b * fa) / (fb - fa)
            if not (a < c < b) and not (b < c < a):
                c = 0.5 * (a + b)
        st, fc, _ = _residual(c, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        evals += 1
        if st != fast.OK:
            return c, math.inf, evals, False
        if fc == 0.0:
            return c, 0.0, evals, True
        if (fc > 0.0) == (fb > 0.0):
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
        if abs(b - a) <= tol * max(1.0, abs(c)):
            break
    return c, abs(fc), evals, True


@njit(cache=True, inline="always")
def _valid(st, rising):
    # r(y) is continuous wherever the sequence LTP -> TD -> midpoint holds, whether the CoM
    # rises at TD or not; rising is required of the verified roots only
    return st == fast.OK


@njit(cache=True, inline="always")
def _edge(y_valid, r_valid, y_invalid, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Bisect between a valid and an invalid sample; return (ŷ, r) of the valid point nearest the edge."""
    yv = y_valid
    rv = r_valid
    yi = y_invalid
    evals = 0
    for _ in range(iopt[IO_EDGE]):
        ym = 0.5 * (yv + yi)
        st, rm, rising = _residual(ym, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        evals += 1
        if _valid(st, rising):
            yv = ym
            rv = rm
            if (rm > 0.0) != (r_valid > 0.0):
                break  # a sign change already found
        else:
            yi = ym
    return yv, rv, evals


@njit(cache=True)
def verify_root(y, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux, res):
    """Check a root on the full map and fill ``res`` (at least N_ORBIT, :data:`~pipeline.bslip.search_common.ORBIT_NAMES`) with its figures.

    Returns 0 if it is a grounded-running fixed point, 1 if the map fails or the sequence is
    not TD -> TO -> LTP, 2 if the CoM is not rising at touch-down, 3 if the closure or ψ fails.
    The figures are written even when the closure fails (3).
    """
    energy = energy_for(y, k_hat, third, iopt[IO_EMODE])
    out = np.empty(2)
    st, n_ev = fast.poincare_map_nb(
        0.0, y, energy, policy, angle, k_hat, fast.FLIGHT_ALLOWED, fopt[FO_RTOL], fopt[FO_ATOL], fopt[FO_TMAX], fopt[FO_HMAX],
        iopt[IO_MAXSTEPS], out, ev_kind, ev_t, ev_state, ev_aux,
    )  # fmt: skip
    # a touch-down while the CoM falls disqualifies the orbit whatever follows (such
    # symmetric walking-like orbits often never reach another single-support LTP)
    if n_ev >= 1 and ev_kind[0] == fast.EV_TOUCHDOWN and not ev_state[0, 3] > 0.0:
        return 2
    if st != fast.OK or n_ev != 3:
        return 1
    if (
        ev_kind[0] != fast.EV_TOUCHDOWN
        or ev_kind[1] != fast.EV_TAKEOFF
        or ev_kind[2] != fast.EV_LTP
    ):
        return 1
    closure = max(abs(out[0]), abs(out[1] - y))
    psi = k_hat - y
    if policy == 0:
        theta = fast.leg_angle(ev_state[0, 0], ev_state[0, 1], 0.0, 0.0) - angle
    else:
        theta = angle
    deg = math.degrees(theta) % 180.0
    res[F_Y] = y
    res[F_XREL] = 0.0
    res[F_PSI] = psi
    res[F_GR] = fast.ltp_speed(0.0, y, energy, k_hat)
    res[F_E] = energy
    res[F_TD] = min(deg, 180.0 - deg)
    res[F_PERIOD] = ev_t[2]
    res[F_DS] = ev_t[1] - ev_t[0]
    res[F_CONTACT] = ev_t[2] + ev_t[1] - ev_t[0]
    res[F_CLOSURE] = closure
    # theta in rad is kept for the attack-policy linearisation
    res[F_THETA] = theta
    if not (closure <= fopt[FO_CLOSURE] and psi > fopt[FO_MINPSI]):
        return 3
    return 0


@njit(cache=True, inline="always")
def _fold(ya, ra, yb, rb, yc, rc, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """Look for a pair of close roots where |r| has a local minimum at sample b (a < b < c).

    Successive parabolic steps towards the minimum of sign·r (Brent-style, bracketed in (a, c));
    as soon as a point with the opposite sign is found, returns it (it splits the interval into
    two brackets). Returns (found, ŷ, r there, evaluations).
    """
    sign = 1.0 if rb > 0.0 else -1.0
    fa, fb, fc = sign * ra, sign * rb, sign * rc
    evals = 0
    for _ in range(iopt[IO_FOLD]):
        den = (yb - ya) * (fb - fc) - (yb - yc) * (fb - fa)
        v = 0.5 * (ya + yb)
        if den != 0.0:
            v = yb - 0.5 * ((yb - ya) ** 2 * (fb - fc) - (yb - yc) ** 2 * (fb - fa)) / den
        width = yc - ya
        if not (ya + 1e-3 * width < v < yc - 1e-3 * width) or abs(v - yb) < 1e-9 * width:
            # fall back to the middle of the larger side
            v = 0.5 * (ya + yb) if (yb - ya) > (yc - yb) else 0.5 * (yb + yc)
        st, rv, _ = _residual(v, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        evals += 1
        if st != fast.OK:
            return False, v, math.nan, evals
        fv = sign * rv
        if fv <= 0.0:
            return True, v, rv, evals
        if fv < fb:
            if v < yb:
                yc, fc = yb, fb
            else:
                ya, fa = yb, fb
            yb, fb = v, fv
        elif v < yb:
            ya, fa = v, fv
        else:
            yc, fc = v, fv
        if yc - ya <= fopt[FO_ROOTTOL] * max(1.0, abs(yb)):
            break
    return False, yb, sign * fb, evals


@njit(cache=True)
def exhaustive_roots(k_hat, angle, third, policy, iopt, fopt, low, high, roots, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """All verified symmetric fixed points ŷ* in (low, high), ascending, written into ``roots``.

    Returns
    -------
    n_roots : int
        Verified roots (at most ``len(roots)``; more are counted but not stored).
    status : int
        ST_OK if any root, else why not (see the module's status codes).
    evals : int
        Residual evaluations used.
    n_rejected : int
        Polished candidates that failed the map verification (or a discontinuity of r).
    """
    n = iopt[IO_SAMPLES]
    ys = np.empty(n)
    rs = np.empty(n)
    ok = np.zeros(n, dtype=np.bool_)
    fail_counts = np.zeros(ST_SAMPLE_FAILURE, dtype=np.int64)
    n_not_rising = 0
    any_rising = False
    evals = 0
    span = high - low
    pad = fopt[FO_EDGEFRAC] * span
    for i in range(n):
        if n == 1:
            y = 0.5 * (low + high)
        elif iopt[IO_COSINE] != 0:
            # Chebyshev-Lobatto spacing: dense near both bounds, where the orbits change
            # fastest (GR -> 0 at the kinetic-energy bound, psi -> 1 at the top)
            y = low + pad + (span - 2.0 * pad) * 0.5 * (1.0 - math.cos(math.pi * i / (n - 1)))
        else:
            y = low + pad + (span - 2.0 * pad) * i / (n - 1)
        ys[i] = y
        st, r, rising = _residual(y, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        evals += 1
        rs[i] = r
        ok[i] = _valid(st, rising)
        if st == fast.OK and not rising:
            n_not_rising += 1
        elif st == fast.OK:
            any_rising = True
        elif st != fast.OK:
            fail_counts[st] += 1
    # candidate brackets (a, fa, b, fb)
    cand = np.empty((3 * n + 2, 4))
    n_cand = 0
    any_valid = False
    for i in range(n):
        if not ok[i]:
            continue
        any_valid = True
        if rs[i] == 0.0:
            cand[n_cand, 0] = ys[i]
            cand[n_cand, 1] = 0.0
            cand[n_cand, 2] = ys[i]
            cand[n_cand, 3] = 0.0
            n_cand += 1
            continue
        if i + 1 < n and ok[i + 1]:
            if (rs[i] > 0.0) != (rs[i + 1] > 0.0) and rs[i + 1] != 0.0:
                cand[n_cand, 0] = ys[i]
                cand[n_cand, 1] = rs[i]
                cand[n_cand, 2] = ys[i + 1]
                cand[n_cand, 3] = rs[i + 1]
                n_cand += 1
        # edges of a valid run inside the interval (the first and last samples sit within
        # edge_fraction of the open bounds, so nothing is left to search beyond them)
        for direction in (-1, 1):
            j = i + direction
            if j < 0 or j >= n or ok[j]:
                continue
            y_out = ys[j]
            ye, re, used = _edge(ys[i], rs[i], y_out, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
            evals += used
            if re == 0.0 or (re > 0.0) != (rs[i] > 0.0):
                a, fa, b, fb = ys[i], rs[i], ye, re
                if a > b:
                    a, fa, b, fb = b, fb, a, fa
                cand[n_cand, 0] = a
                cand[n_cand, 1] = fa
                cand[n_cand, 2] = b
                cand[n_cand, 3] = fb
                n_cand += 1
    # a local minimum of |r| between two samples of the same sign may hide a pair of close roots
    # (a fold of the fixed points): search it, and split it into two brackets if r changes sign
    if iopt[IO_FOLD] > 0:
        for i in range(1, n - 1):
            if not (ok[i - 1] and ok[i] and ok[i + 1]):
                continue
            if (
                rs[i] == 0.0
                or (rs[i - 1] > 0.0) != (rs[i] > 0.0)
                or (rs[i + 1] > 0.0) != (rs[i] > 0.0)
            ):
                continue
            if not (abs(rs[i]) < abs(rs[i - 1]) and abs(rs[i]) <= abs(rs[i + 1])):
                continue
            found, yv, rv, used = _fold(ys[i - 1], rs[i - 1], ys[i], rs[i], ys[i + 1], rs[i + 1], k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
            evals += used
            if found and n_cand + 2 <= cand.shape[0]:
                if rv == 0.0:
                    cand[n_cand, 0] = yv
                    cand[n_cand, 1] = 0.0
                    cand[n_cand, 2] = yv
                    cand[n_cand, 3] = 0.0
                    n_cand += 1
                    continue
                cand[n_cand, 0] = ys[i - 1]
                cand[n_cand, 1] = rs[i - 1]
                cand[n_cand, 2] = yv
                cand[n_cand, 3] = rv
                cand[n_cand + 1, 0] = yv
                cand[n_cand + 1, 1] = rv
                cand[n_cand + 1, 2] = ys[i + 1]
                cand[n_cand + 1, 3] = rs[i + 1]
                n_cand += 2
    n_roots = 0
    n_rejected = 0
    n_falling = 0
    n_closure = 0
    res = np.empty(N_ORBIT)
    for c in range(n_cand):
        a, fa, b, fb = cand[c, 0], cand[c, 1], cand[c, 2], cand[c, 3]
        if fa == 0.0:
            y = a
            good = True
        elif fb == 0.0:
            y = b
            good = True
        else:
            y, _, used, good = _polish(a, fa, b, fb, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
            evals += used
        if not good:
            n_rejected += 1
            continue
        why = verify_root(y, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux, res)  # fmt: skip
        if why == 2:
            n_falling += 1
            continue
        if why == 3:
            n_closure += 1
            continue
        if why != 0:
            n_rejected += 1
            continue
        duplicate = False
        for m in range(min(n_roots, roots.shape[0])):
            if abs(roots[m] - y) <= fopt[FO_MATCH]:
                duplicate = True
        if duplicate:
            continue
        if n_roots < roots.shape[0]:
            roots[n_roots] = y
        n_roots += 1
    # ascending; an insertion sort of at most len(roots) values (np.sort costs seconds to compile)
    stored = min(n_roots, roots.shape[0])
    for i in range(1, stored):
        value = roots[i]
        j = i - 1
        while j >= 0 and roots[j] > value:
            roots[j + 1] = roots[j]
            j -= 1
        roots[j + 1] = value
    if n_roots > 0:
        return n_roots, ST_OK, evals, n_rejected + n_closure
    if n_rejected > 0:
        return 0, ST_NOT_GROUNDED_RUNNING, evals, n_rejected + n_closure
    if n_closure > 0:
        return 0, ST_CLOSURE_ABOVE_TOLERANCE, evals, n_closure
    if n_falling > 0 or (n_not_rising > 0 and not any_rising):
        return 0, ST_TOUCHDOWN_NOT_RISING, evals, n_rejected
    if any_valid:
        return 0, ST_NO_SIGN_CHANGE, evals, n_rejected
    worst = 0
    for s in range(ST_SAMPLE_FAILURE):
        if fail_counts[s] > fail_counts[worst]:
            worst = s
    return 0, ST_SAMPLE_FAILURE + worst, evals, n_rejected
