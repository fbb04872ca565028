"""Both fixed-point searches of the periodic-solution maps over a chunk of points, inside numba.

At every parameter point (k̂, φ0 | α0, Ê) of a chunk, :func:`search_chunk_nb` runs the
exhaustive symmetric search (:func:`pipeline.bslip.symmetric_search.exhaustive_roots`),
the paper's ten-start seeding (:func:`pipeline.bslip.paper_search.paper_search_linearised`), or
both (``iopt[IO_SEARCH]``; Andrada et al. 2013, sec. 2.3.2), and reports per point what
the maps record (:data:`FLOAT_NAMES`, :data:`INT_NAMES`): the reported fixed point (the
highest symmetric root, else the paper seeding's first accepted one), DP by the solver's
finite differences, its eigenvalues and the stability type, the counts of each search and
the flags comparing them; and, for the fixed-aperture policy, the fixed-attack map with
α0 equal to the orbit's touch-down angle linearised on the same orbit.

The searches themselves, their status codes and option vectors live in
:mod:`pipeline.bslip` (:mod:`~pipeline.bslip.search_common`,
:mod:`~pipeline.bslip.symmetric_search`, :mod:`~pipeline.bslip.paper_search`), so that
the solver can use them without this package.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pipeline.bslip import fast
from pipeline.bslip.paper_search import paper_search_linearised
from pipeline.bslip.search_common import (
    ENERGY_MODE_ENERGY,
    F_ABS,
    F_CLOSURE,
    F_E,
    F_GR,
    F_L1I,
    F_L1R,
    F_L2I,
    F_L2R,
    F_PSI,
    F_THETA,
    F_XREL,
    F_Y,
    FO_ATOL,
    FO_HMAX,
    FO_MATCH,
    FO_RTOL,
    FO_SYM,
    FO_TMAX,
    IO_EMODE,
    IO_MAXEV,
    IO_MAXSTEPS,
    IO_SEARCH,
    ORBIT_NAMES,
    SEARCH_EXHAUSTIVE,
    SEARCH_PAPER,
    ST_NOT_SEARCHED,
    ST_OK,
    ST_SAMPLE_FAILURE,
    STAB_NONE,
    admissible_interval,
    linearise,
)
from pipeline.bslip.symmetric_search import exhaustive_roots, verify_root

#: Float outputs of :func:`search_chunk_nb`, columns of ``floats`` (n, N_FLOAT): the verified
#: orbit's figures in the layout of :data:`pipeline.bslip.search_common.ORBIT_NAMES` (whose
#: last slot, the touch-down leg angle, becomes ``y_hat_other`` here), then the maps' own.
FLOAT_NAMES = (
    *ORBIT_NAMES[:-1],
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

# column indices as module constants (numba reads globals as compile-time constants)
F_YOTHER = F_THETA
F_AL1R, F_AL1I, F_AL2R, F_AL2I, F_AABS, F_ACLOSURE = range(16, 22)
F_PY, F_PX, F_PABS, F_YLOW, F_YHIGH = range(22, 27)
I_STATUS, I_EXH_STATUS, I_PAPER_STATUS, I_STAB, I_ASTAB, I_PSTAB, I_ASTATUS = range(7)
I_NFP, I_NNEWTON, I_SEED, I_NEVAL, I_NREJ, I_FEXH, I_FPAPER, I_ASYM, I_EXTRA = range(7, 16)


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
    # the point's evaluation is written out in the loop rather than as an inlined helper:
    # numba's inliner copies a function's IR block by block with all its variables (for a
    # function this size, about as long as compiling it)
    for p in range(points.shape[0]):
        k_hat = points[p, 0]
        angle = points[p, 1]
        third = points[p, 2]
        fl = floats[p]
        it = ints[p]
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
            paper_dp = np.empty(7)
            st, n_sol, first = paper_search_linearised(k_hat, angle, third, policy, iopt, fopt, sols, paper_dp, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
            it[I_PAPER_STATUS] = st
            it[I_NNEWTON] = n_sol
            it[I_SEED] = first
            it[I_FPAPER] = 1 if n_sol > 0 else 0
            if n_sol > 0:
                fl[F_PX] = sols[0, 0]
                fl[F_PY] = sols[0, 1]
                # DP at sols[0], as linearised by the search when it accepted that solution
                fl[F_PABS] = paper_dp[5]
                it[I_PSTAB] = int(paper_dp[6])
                paper_lin[0], paper_lin[1], paper_lin[2], paper_lin[3] = (
                    paper_dp[1],
                    paper_dp[2],
                    paper_dp[3],
                    paper_dp[4],
                )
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
            have = verify_root(y_star, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux, res) == 0  # fmt: skip
            if stored > 1:
                fl[F_YOTHER] = roots[stored - 2]
            x_star = 0.0
        elif n_sol > 0:
            x_star = sols[0, 0]
            y_star = sols[0, 1]
            have = verify_root(y_star, k_hat, angle, third, policy, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux, res) == 0  # fmt: skip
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
            theta = res[F_THETA]
            y_other = fl[F_YOTHER]
            for j in range(F_CLOSURE + 1):
                fl[j] = res[j]
            fl[F_YOTHER] = y_other
            fl[F_XREL] = x_star
            energy = res[F_E]
            lin = linearise(x_star, y_star, energy, policy, angle, k_hat, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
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
                    x_star, y_star, energy, fast.POLICY_ATTACK, theta, k_hat, fast.FLIGHT_ALLOWED,
                    fopt[FO_RTOL], fopt[FO_ATOL],
                    fopt[FO_TMAX], fopt[FO_HMAX], iopt[IO_MAXSTEPS], out, ev_kind, ev_t, ev_state, ev_aux,
                )  # fmt: skip
                if st == fast.OK:
                    fl[F_ACLOSURE] = max(abs(out[0] - x_star), abs(out[1] - y_star))
                    lin = linearise(x_star, y_star, energy, fast.POLICY_ATTACK, theta, k_hat, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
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
