"""Fixed-point searches of the periodic-solution maps: the paper's ten starts and an exhaustive one.

Two searches for the grounded-running fixed points of the Poincaré map P at one
parameter point (k̂, φ0 | α0, Ê) (Andrada et al. 2013, sec. 2.3.2):

Paper seeding
    Ten starts (0, ŷ_i), ŷ_i = ub − (ub − lb)(1.3^(i−1) − 1)/(1.3^9 − 1) between the
    kinetic-energy lower bound lb and ub = k̂ − 1.05, each followed by a
    two-dimensional Newton–Raphson on P(s) − s to 1e-9 (``pipeline.bslip.fast.newton_nb``).
    The first converged candidate that is pure grounded running is the paper's
    answer. With ``newton_all_seeds`` every seed is run, so that Newton also
    reports asymmetric or additional fixed points it can reach.

Exhaustive symmetric search
    By the time-reversal and mirror symmetry of eqs. (3)–(4), the step from the LTP
    (x̂_rel = 0, ŷ) is a symmetric fixed point exactly when ŷ' = 0 as the CoM passes
    the midpoint between the feet in double support, after a touch-down while the
    CoM rises (``pipeline.bslip.fast.symmetric_residual_nb``): a scalar root problem
    r(ŷ) = 0. The admissible heights are the open interval of conditions I and II
    (ψ = k̂ − ŷ > 1, positive kinetic energy, ŷ > 0) intersected with the heights
    from which the touch-down condition can still be met (fixed aperture: swing
    foot above the ground at the LTP, ŷ > k̂ cos φ0; fixed attack: ŷ < k̂ sin α0).
    An empty interval rejects the point at no integration cost. Otherwise r is
    sampled at ``residual_samples`` heights (Chebyshev–Lobatto spaced by default, denser near
    both bounds where the orbits change fastest). A sample is valid when the sequence LTP → TD →
    midpoint is reached; every sign change between neighbouring valid samples is a bracket,
    polished by the Illinois method to ``root_tolerance``. At the edges of the valid runs the
    validity boundary is located by bisection and the residual there checked for a sign
    change, so that a root next to a failure region is not lost; and where |r| has a local
    minimum between samples of one sign, a parabolic search for that minimum looks for a pair
    of close roots (a fold of the fixed points) and splits it into two brackets. Every root is
    verified on the full Poincaré map: the sequence LTP → TD (rising) → TO → LTP,
    closure |P(s) − s| <= ``closure_tolerance``; then DP by the solver's finite
    differences, its eigenvalues and the stability type; and the fixed-attack map
    with α0 equal to the orbit's touch-down angle is linearised on the same orbit.

Energy can also be replaced by the speed: with ``energy_mode = 1`` the third
parameter is GR and each height ŷ gets the energy Ê(ŷ) = ŷ + GR²/2 + (k̂ − ŷ)²/2
of the LTP (x̂_rel = 0, ŷ, GR), so that the roots are the symmetric fixed points
of exactly that speed (used by :mod:`pipeline.maps.slice`).

Everything here is ``@njit(cache=True)``; :func:`search_chunk_nb` evaluates a whole
chunk of points inside numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pipeline.bslip import fast

# --- status codes of a map point (names in STATUS_NAMES) -----------------------------
ST_OK = 0
ST_NO_ADMISSIBLE_LTP = 1
ST_TOUCHDOWN_IMPOSSIBLE = 2
ST_NO_SIGN_CHANGE = 3
ST_TOUCHDOWN_NOT_RISING = 4
ST_NOT_GROUNDED_RUNNING = 5
ST_NEWTON_DIVERGED = 6
ST_NOT_SEARCHED = 7
#: A symmetric root (TD rising, TD -> TO -> LTP) whose map closure |P(s) − s| exceeds
#: ``closure_tolerance`` (or whose ψ is not above ``min_psi``).
ST_CLOSURE_ABOVE_TOLERANCE = 8
#: Codes >= ST_SAMPLE_FAILURE: every residual sample failed; code − ST_SAMPLE_FAILURE is
#: the bslip status (``pipeline.bslip.constants.STATUS_NAMES``) most samples failed with.
ST_SAMPLE_FAILURE = 100

#: Stability type codes, in the order of ``pipeline.bslip.constants.STABILITY_TYPES``.
STAB_NONE = -1
STAB_STABLE_NODE = 0
STAB_STABLE_SPIRAL = 1
STAB_SADDLE = 2
STAB_UNSTABLE_SPIRAL = 3
STAB_UNSTABLE_NODE = 4

SEARCH_PAPER = 1
SEARCH_EXHAUSTIVE = 2
SEARCH_BOTH = 3

ENERGY_MODE_ENERGY = 0
ENERGY_MODE_GR = 1

#: Float outputs of :func:`search_chunk_nb`, columns of ``floats`` (n, N_FLOAT).
FLOAT_NAMES = (
    "y_hat",
    "x_rel_hat",
    "psi",
    "gr",
    "energy_hat",
    "td_angle_deg",
    "period",
    "double_support_time",
    "contact_time",
    "lambda1_re",
    "lambda1_im",
    "lambda2_re",
    "lambda2_im",
    "abs_lambda",
    "closure",
    "y_hat_other",
    "attack_lambda1_re",
    "attack_lambda1_im",
    "attack_lambda2_re",
    "attack_lambda2_im",
    "attack_abs_lambda",
    "attack_closure",
    "paper_y_hat",
    "paper_x_rel_hat",
    "paper_abs_lambda",
    "y_hat_low",
    "y_hat_high",
)
#: Integer outputs, columns of ``ints`` (n, N_INT).
INT_NAMES = (
    "status_code",
    "exhaustive_status_code",
    "paper_status_code",
    "stability_code",
    "attack_stability_code",
    "paper_stability_code",
    "attack_status_code",
    "n_fixed_points",
    "n_newton_solutions",
    "paper_seed_index",
    "n_residual_evaluations",
    "n_rejected_roots",
    "found_by_exhaustive",
    "found_by_paper",
    "newton_asymmetric",
    "newton_extra",
)
N_FLOAT = len(FLOAT_NAMES)
N_INT = len(INT_NAMES)
_F = {name: i for i, name in enumerate(FLOAT_NAMES)}
_I = {name: i for i, name in enumerate(INT_NAMES)}

# column indices as module constants (numba reads globals as compile-time constants)
F_Y, F_XREL, F_PSI, F_GR, F_E, F_TD, F_PERIOD, F_DS, F_CONTACT = range(9)
F_L1R, F_L1I, F_L2R, F_L2I, F_ABS, F_CLOSURE, F_YOTHER = range(9, 16)
F_AL1R, F_AL1I, F_AL2R, F_AL2I, F_AABS, F_ACLOSURE = range(16, 22)
F_PY, F_PX, F_PABS, F_YLOW, F_YHIGH = range(22, 27)
I_STATUS, I_EXH_STATUS, I_PAPER_STATUS, I_STAB, I_ASTAB, I_PSTAB, I_ASTATUS = range(7)
I_NFP, I_NNEWTON, I_SEED, I_NEVAL, I_NREJ, I_FEXH, I_FPAPER, I_ASYM, I_EXTRA = range(7, 16)

#: Integer option vector ``iopt`` and float option vector ``fopt`` of :func:`search_chunk_nb`.
IOPT_NAMES = (
    "search",
    "residual_samples",
    "edge_bisections",
    "root_max_iterations",
    "newton_max_iterations",
    "seed_count",
    "newton_all_seeds",
    "central_jacobian",
    "max_integrator_steps",
    "max_events",
    "energy_mode",
    "cosine_spacing",
    "fold_iterations",
)
FOPT_NAMES = (
    "root_tolerance",
    "closure_tolerance",
    "min_psi",
    "match_tolerance",
    "symmetry_tolerance",
    "newton_tolerance",
    "newton_fd_step",
    "jacobian_step",
    "seed_base",
    "seed_upper_margin",
    "rtol",
    "atol",
    "max_step_time",
    "edge_fraction",
    "max_step_size",
)
(
    IO_SEARCH, IO_SAMPLES, IO_EDGE, IO_ROOTIT, IO_NEWTONIT, IO_SEEDS, IO_ALLSEEDS,
    IO_CENTRAL, IO_MAXSTEPS, IO_MAXEV, IO_EMODE, IO_COSINE, IO_FOLD,
) = range(13)  # fmt: skip
(
    FO_ROOTTOL, FO_CLOSURE, FO_MINPSI, FO_MATCH, FO_SYM, FO_NEWTONTOL, FO_FDSTEP, FO_JSTEP,
    FO_SEEDBASE, FO_SEEDMARGIN, FO_RTOL, FO_ATOL, FO_TMAX, FO_EDGEFRAC, FO_HMAX,
) = range(15)  # fmt: skip


@njit(cache=True)
def energy_for(y, k_hat, third, energy_mode):
    """Energy of the LTP (0, ŷ): Ê itself (mode 0) or ŷ + GR²/2 + (k̂ − ŷ)²/2 at GR = ``third`` (mode 1)."""
    if energy_mode == ENERGY_MODE_ENERGY:
        return third
    psi = k_hat - y
    return y + 0.5 * third * third + 0.5 * psi * psi


@njit(cache=True)
def admissible_interval(k_hat, angle, third, policy, energy_mode):
    """Open interval (ŷ_low, ŷ_high) of LTP heights worth searching, and a status code.

    Conditions I and II of sec. 2.3.2 at x̂_rel = 0 (ψ = k̂ − ŷ > 1; kinetic energy > 0,
    ŷ > k̂ − 1 − √(2Ê − 2k̂ + 1); ŷ > 0), intersected with the heights from which touch-down
    is possible at all: fixed aperture ŷ > k̂ cos φ0 (swing foot above the ground at the
    LTP), fixed attack ŷ < k̂ sin α0 (CoM still below the touch-down height). At fixed GR
    (``energy_mode`` 1) the kinetic energy is GR²/2 > 0 by construction.

    Returns
    -------
    status : int
        ST_OK, ST_NO_ADMISSIBLE_LTP or ST_TOUCHDOWN_IMPOSSIBLE.
    low, high : float
    """
    high = k_hat - 1.0
    low = 0.0
    if energy_mode == ENERGY_MODE_ENERGY:
        disc = 2.0 * third - 2.0 * k_hat + 1.0
        if disc <= 0.0:
            return ST_NO_ADMISSIBLE_LTP, math.nan, math.nan
        low = max(0.0, k_hat - 1.0 - math.sqrt(disc))
    if not high > low:
        return ST_NO_ADMISSIBLE_LTP, math.nan, math.nan
    if policy == 0:
        low = max(low, k_hat * math.cos(angle))
    else:
        high = min(high, k_hat * math.sin(angle))
    if not high > low:
        return ST_TOUCHDOWN_IMPOSSIBLE, math.nan, math.nan
    return ST_OK, low, high


@njit(cache=True)
def classify_code(l1r, l1i, l2r, l2i):
    """Stability code of a 2-D map fixed point (same rule as ``bslip.classify_stability``)."""
    m1 = math.hypot(l1r, l1i)
    m2 = math.hypot(l2r, l2i)
    if l1i != 0.0 or l2i != 0.0:
        return STAB_STABLE_SPIRAL if max(m1, m2) < 1.0 else STAB_UNSTABLE_SPIRAL
    if m1 < 1.0 and m2 < 1.0:
        return STAB_STABLE_NODE
    if m1 > 1.0 and m2 > 1.0:
        return STAB_UNSTABLE_NODE
    return STAB_SADDLE


@njit(cache=True)
def eigen2(J):
    """Eigenvalues (l1r, l1i, l2r, l2i) of a real 2×2 matrix, as ``bslip.eigenvalues_2x2``."""
    tr = J[0, 0] + J[1, 1]
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    disc = tr * tr / 4.0 - det
    if disc >= 0.0:
        r = math.sqrt(disc)
        return tr / 2.0 + r, 0.0, tr / 2.0 - r, 0.0
    r = math.sqrt(-disc)
    return tr / 2.0, r, tr / 2.0, -r


@njit(cache=True)
def _residual(y, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux):
    energy = energy_for(y, k_hat, third, iopt[IO_EMODE])
    st, r, rising = fast.symmetric_residual_nb(
        y, energy, policy, angle, k_hat, fopt[FO_RTOL], fopt[FO_ATOL], fopt[FO_TMAX], fopt[FO_HMAX],
        iopt[IO_MAXSTEPS], ev_kind, ev_t, ev_state, ev_aux,
    )  # fmt: skip
    return st, r, rising


@njit(cache=True)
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


@njit(cache=True)
def _valid(st, rising):
    # r(y) is continuous wherever the sequence LTP -> TD -> midpoint holds, whether the CoM
    # rises at TD or not; rising is required of the verified roots only
    return st == fast.OK


@njit(cache=True)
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
def _verify(y, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux, res):
    """Check a root on the full map and fill ``res`` (N_FLOAT) with its figures.

    Returns 0 if it is a grounded-running fixed point, 1 if the map fails or the sequence is
    not TD -> TO -> LTP, 2 if the CoM is not rising at touch-down, 3 if the closure or ψ fails.
    The figures are written even when the closure fails (3).
    """
    energy = energy_for(y, k_hat, third, iopt[IO_EMODE])
    out = np.empty(2)
    st, n_ev = fast.poincare_map_nb(
        0.0, y, energy, policy, angle, k_hat, True, fopt[FO_RTOL], fopt[FO_ATOL], fopt[FO_TMAX], fopt[FO_HMAX],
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
    res[F_YOTHER] = theta
    if not (closure <= fopt[FO_CLOSURE] and psi > fopt[FO_MINPSI]):
        return 3
    return 0


@njit(cache=True)
def _linearise(x_rel, y, energy, policy, angle, k_hat, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """DP at (x̂_rel, ŷ): (status, l1r, l1i, l2r, l2i, |λ|, stability code)."""
    J = np.empty((2, 2))
    st = fast.jacobian_nb(
        x_rel, y, energy, policy, angle, k_hat, fopt[FO_JSTEP], iopt[IO_CENTRAL] != 0,
        fopt[FO_RTOL], fopt[FO_ATOL], fopt[FO_TMAX], fopt[FO_HMAX], iopt[IO_MAXSTEPS], J,
        ev_kind, ev_t, ev_state, ev_aux,
    )  # fmt: skip
    if st != fast.OK:
        return st, math.nan, math.nan, math.nan, math.nan, math.nan, STAB_NONE
    l1r, l1i, l2r, l2i = eigen2(J)
    mag = max(math.hypot(l1r, l1i), math.hypot(l2r, l2i))
    return st, l1r, l1i, l2r, l2i, mag, classify_code(l1r, l1i, l2r, l2i)


@njit(cache=True)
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
    res = np.empty(N_FLOAT)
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
        why = _verify(y, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux, res)  # fmt: skip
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
    stored = min(n_roots, roots.shape[0])
    roots[:stored] = np.sort(roots[:stored])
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


@njit(cache=True)
def paper_search(k_hat, angle, energy, policy, iopt, fopt, sols, ev_kind, ev_t, ev_state, ev_aux):
    """The paper's ten-start Newton search; accepted solutions (x̂_rel, ŷ) into ``sols`` (m, 2).

    Returns (status code, number of distinct accepted solutions, 1-based index of the
    first seed that gave one, or -1). Stops at the first accepted solution unless
    ``newton_all_seeds``. Acceptance as ``bslip.fixed_point``: pure grounded-running
    sequence, CoM rising at touch-down, ψ > ``min_psi``, closure <= ``closure_tolerance``,
    and DP computable.
    """
    disc = 2.0 * energy - 2.0 * k_hat + 1.0
    if disc <= 0.0:
        return ST_NO_ADMISSIBLE_LTP, 0, -1
    lb = max(0.0, k_hat - 1.0 - math.sqrt(disc))
    ub = k_hat - fopt[FO_SEEDMARGIN]
    if not (k_hat - 1.0 > lb) or not (ub > lb):
        return ST_NO_ADMISSIBLE_LTP, 0, -1
    n_seeds = iopt[IO_SEEDS]
    base = fopt[FO_SEEDBASE]
    out = np.empty(2)
    pmap = np.empty(2)
    n_sol = 0
    first = -1
    any_converged = False
    for i in range(1, n_seeds + 1):
        seed = ub - (ub - lb) * (base ** (i - 1) - 1.0) / (base ** (n_seeds - 1) - 1.0)
        st, iterations, closure = fast.newton_nb(
            0.0, seed, energy, policy, angle, k_hat, fopt[FO_NEWTONTOL], iopt[IO_NEWTONIT],
            fopt[FO_FDSTEP], fopt[FO_RTOL], fopt[FO_ATOL], fopt[FO_TMAX], fopt[FO_HMAX], iopt[IO_MAXSTEPS],
            out, ev_kind, ev_t, ev_state, ev_aux,
        )  # fmt: skip
        if st != fast.OK or iterations < 0:
            continue
        any_converged = True
        xs = out[0]
        ys = out[1]
        st, n_ev = fast.poincare_map_nb(
            xs, ys, energy, policy, angle, k_hat, True, fopt[FO_RTOL], fopt[FO_ATOL],
            fopt[FO_TMAX], fopt[FO_HMAX], iopt[IO_MAXSTEPS], pmap, ev_kind, ev_t, ev_state, ev_aux,
        )  # fmt: skip
        if st != fast.OK or n_ev != 3:
            continue
        if (
            ev_kind[0] != fast.EV_TOUCHDOWN
            or ev_kind[1] != fast.EV_TAKEOFF
            or ev_kind[2] != fast.EV_LTP
        ):
            continue
        if not ev_state[0, 3] > 0.0:
            continue
        if not (k_hat - math.hypot(xs, ys) > fopt[FO_MINPSI] and closure <= fopt[FO_CLOSURE]):
            continue
        lin = _linearise(xs, ys, energy, policy, angle, k_hat, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if lin[0] != fast.OK:
            continue
        duplicate = False
        for m in range(min(n_sol, sols.shape[0])):
            if abs(sols[m, 0] - xs) <= fopt[FO_MATCH] and abs(sols[m, 1] - ys) <= fopt[FO_MATCH]:
                duplicate = True
        if not duplicate:
            if n_sol < sols.shape[0]:
                sols[n_sol, 0] = xs
                sols[n_sol, 1] = ys
            n_sol += 1
        if first < 0:
            first = i
        if iopt[IO_ALLSEEDS] == 0:
            break
    if n_sol > 0:
        return ST_OK, n_sol, first
    return (ST_NOT_GROUNDED_RUNNING if any_converged else ST_NEWTON_DIVERGED), 0, -1


@njit(cache=True)
def _evaluate_point(k_hat, angle, third, policy, iopt, fopt, fl, it, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    search = iopt[IO_SEARCH]
    emode = iopt[IO_EMODE]
    for j in range(N_FLOAT):
        fl[j] = math.nan
    for j in range(N_INT):
        it[j] = 0
    it[I_STAB] = STAB_NONE
    it[I_ASTAB] = STAB_NONE
    it[I_PSTAB] = STAB_NONE
    it[I_SEED] = -1
    it[I_EXH_STATUS] = ST_NOT_SEARCHED
    it[I_PAPER_STATUS] = ST_NOT_SEARCHED
    it[I_ASTATUS] = ST_NOT_SEARCHED
    st_int, low, high = admissible_interval(k_hat, angle, third, policy, emode)
    fl[F_YLOW] = low
    fl[F_YHIGH] = high
    roots = np.full(4, math.nan)
    n_roots = 0
    if search & SEARCH_EXHAUSTIVE:
        if st_int != ST_OK:
            it[I_EXH_STATUS] = st_int
        else:
            n_roots, st, evals, n_rej = exhaustive_roots(
                k_hat, angle, third, policy, iopt, fopt, low, high, roots,
                ev_kind, ev_t, ev_state, ev_aux,
            )  # fmt: skip
            it[I_EXH_STATUS] = st
            it[I_NEVAL] = evals
            it[I_NREJ] = n_rej
        it[I_NFP] = n_roots
        it[I_FEXH] = 1 if n_roots > 0 else 0
    sols = np.full((8, 2), math.nan)
    paper_lin = np.full(4, math.nan)
    n_sol = 0
    if search & SEARCH_PAPER and emode == ENERGY_MODE_ENERGY:
        st, n_sol, first = paper_search(k_hat, angle, third, policy, iopt, fopt, sols, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        it[I_PAPER_STATUS] = st
        it[I_NNEWTON] = n_sol
        it[I_SEED] = first
        it[I_FPAPER] = 1 if n_sol > 0 else 0
        if n_sol > 0:
            fl[F_PX] = sols[0, 0]
            fl[F_PY] = sols[0, 1]
            energy = third
            lin = _linearise(sols[0, 0], sols[0, 1], energy, policy, angle, k_hat, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
            fl[F_PABS] = lin[5]
            it[I_PSTAB] = lin[6]
            paper_lin[0], paper_lin[1], paper_lin[2], paper_lin[3] = lin[1], lin[2], lin[3], lin[4]
        for m in range(min(n_sol, sols.shape[0])):
            if abs(sols[m, 0]) > fopt[FO_SYM]:
                it[I_ASYM] = 1
            elif search & SEARCH_EXHAUSTIVE:
                matched = False
                for q in range(min(n_roots, roots.shape[0])):
                    if abs(roots[q] - sols[m, 1]) <= fopt[FO_MATCH]:
                        matched = True
                if not matched:
                    it[I_EXTRA] = 1
    # the reported solution: the highest symmetric root of the exhaustive search (smallest ψ),
    # else the paper seeding's first accepted one
    res = np.empty(N_FLOAT)
    have = False
    if n_roots > 0:
        stored = min(n_roots, roots.shape[0])
        y_star = roots[stored - 1]
        have = _verify(y_star, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux, res) == 0  # fmt: skip
        if stored > 1:
            fl[F_YOTHER] = roots[stored - 2]
        x_star = 0.0
    elif n_sol > 0:
        x_star = sols[0, 0]
        y_star = sols[0, 1]
        have = _verify(y_star, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux, res) == 0  # fmt: skip
        if not have or abs(x_star) > fopt[FO_SYM]:
            # an asymmetric Newton solution: report its state without the symmetric extras
            have = False
            fl[F_Y] = y_star
            fl[F_XREL] = x_star
            fl[F_PSI] = k_hat - math.hypot(x_star, y_star)
            fl[F_GR] = fast.ltp_speed(x_star, y_star, third, k_hat)
            fl[F_E] = third
            fl[F_ABS] = fl[F_PABS]
            fl[F_L1R], fl[F_L1I], fl[F_L2R], fl[F_L2I] = (
                paper_lin[0],
                paper_lin[1],
                paper_lin[2],
                paper_lin[3],
            )
            it[I_STAB] = it[I_PSTAB]
    if have:
        theta = res[F_YOTHER]
        y_other = fl[F_YOTHER]
        for j in range(F_CLOSURE + 1):
            fl[j] = res[j]
        fl[F_YOTHER] = y_other
        fl[F_XREL] = x_star
        energy = res[F_E]
        lin = _linearise(x_star, y_star, energy, policy, angle, k_hat, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        fl[F_L1R], fl[F_L1I], fl[F_L2R], fl[F_L2I], fl[F_ABS] = (
            lin[1],
            lin[2],
            lin[3],
            lin[4],
            lin[5],
        )
        it[I_STAB] = lin[6]
        if policy == 0:
            # the same orbit under the fixed-angle-of-attack policy with α0 = its TD angle
            out = np.empty(2)
            st, _ = fast.poincare_map_nb(
                x_star, y_star, energy, 1, theta, k_hat, True, fopt[FO_RTOL], fopt[FO_ATOL],
                fopt[FO_TMAX], fopt[FO_HMAX], iopt[IO_MAXSTEPS], out, ev_kind, ev_t, ev_state, ev_aux,
            )  # fmt: skip
            if st == fast.OK:
                fl[F_ACLOSURE] = max(abs(out[0] - x_star), abs(out[1] - y_star))
                lin = _linearise(x_star, y_star, energy, 1, theta, k_hat, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
                it[I_ASTATUS] = ST_OK if lin[0] == fast.OK else ST_SAMPLE_FAILURE + lin[0]
                fl[F_AL1R], fl[F_AL1I], fl[F_AL2R], fl[F_AL2I], fl[F_AABS] = (
                    lin[1],
                    lin[2],
                    lin[3],
                    lin[4],
                    lin[5],
                )
                it[I_ASTAB] = lin[6]
            else:
                it[I_ASTATUS] = ST_SAMPLE_FAILURE + st
    found = n_roots > 0 or n_sol > 0
    if found:
        it[I_STATUS] = ST_OK
    elif search & SEARCH_EXHAUSTIVE:
        it[I_STATUS] = it[I_EXH_STATUS]
    else:
        it[I_STATUS] = it[I_PAPER_STATUS]


@njit(cache=True)
def search_chunk_nb(points, policy, iopt, fopt, floats, ints):
    """Evaluate every row (k̂, angle rad, Ê or GR) of ``points`` (n, 3), in order, inside numba.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
    policy : int
        0 fixed aperture, 1 fixed attack.
    iopt, fopt : ndarray
        Options in the order of :data:`IOPT_NAMES` (int64) and :data:`FOPT_NAMES` (float64).
    floats : ndarray, shape (n, N_FLOAT)
        Receives :data:`FLOAT_NAMES`.
    ints : ndarray, shape (n, N_INT), int64
        Receives :data:`INT_NAMES`.
    """
    m = iopt[IO_MAXEV]
    ev_kind = np.zeros(m, dtype=np.int64)
    ev_t = np.zeros(m)
    ev_state = np.zeros((m, 4))
    ev_aux = np.zeros((m, 2))
    for p in range(points.shape[0]):
        _evaluate_point(
            points[p, 0], points[p, 1], points[p, 2], policy, iopt, fopt, floats[p], ints[p],
            ev_kind, ev_t, ev_state, ev_aux,
        )  # fmt: skip
