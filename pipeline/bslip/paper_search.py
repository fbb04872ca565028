"""The paper's fixed-point search, compiled: ten starts and a two-dimensional Newton–Raphson.

Ten starts (0, ŷ_i), ŷ_i = ub − (ub − lb)(1.3^(i−1) − 1)/(1.3^9 − 1) between the
kinetic-energy lower bound lb and ub = k̂ − 1.05, each followed by a two-dimensional
Newton–Raphson on P(s) − s to 1e-9 (:func:`pipeline.bslip.fast.newton_nb`); Andrada et
al. 2013, sec. 2.3.2. The first converged candidate that is pure grounded running is the
paper's answer. With ``newton_all_seeds`` every seed is run, so that Newton also reports
asymmetric or additional fixed points it can reach. The same acceptance as
:func:`pipeline.bslip.fixed_point.fixed_point`, inside numba (options as the vectors
``iopt`` / ``fopt`` of :mod:`pipeline.bslip.search_common`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pipeline.bslip import fast
from pipeline.bslip.search_common import (
    FO_ATOL,
    FO_CLOSURE,
    FO_FDSTEP,
    FO_HMAX,
    FO_MATCH,
    FO_MINPSI,
    FO_NEWTONTOL,
    FO_RTOL,
    FO_SEEDBASE,
    FO_SEEDMARGIN,
    FO_TMAX,
    IO_ALLSEEDS,
    IO_MAXSTEPS,
    IO_NEWTONIT,
    IO_SEEDS,
    ST_NEWTON_DIVERGED,
    ST_NO_ADMISSIBLE_LTP,
    ST_NOT_GROUNDED_RUNNING,
    ST_OK,
    linearise,
)


@njit(cache=True)
def paper_search(k_hat, angle, energy, policy, iopt, fopt, sols, ev_kind, ev_t, ev_state, ev_aux):
    """The paper's ten-start Newton search; accepted solutions (x̂_rel, ŷ) into ``sols`` (m, 2).

    Returns (status code, number of distinct accepted solutions, 1-based index of the
    first seed that gave one, or -1). Stops at the first accepted solution unless
    ``newton_all_seeds``. Acceptance as ``bslip.fixed_point``: pure grounded-running
    sequence, CoM rising at touch-down, ψ > ``min_psi``, closure <= ``closure_tolerance``,
    and DP computable.
    """
    first_lin = np.empty(7)
    return paper_search_linearised(k_hat, angle, energy, policy, iopt, fopt, sols, first_lin, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip


@njit(cache=True)
def paper_search_linearised(k_hat, angle, energy, policy, iopt, fopt, sols, first_lin, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
    """:func:`paper_search`, also returning DP of the first accepted solution ``sols[0]``.

    ``first_lin`` (7) receives :func:`~pipeline.bslip.search_common.linearise` at
    ``sols[0]`` (status, λ1 re/im, λ2 re/im, |λ|, stability code) when a solution was
    accepted, so that a caller reporting it does not integrate DP a second time.
    A converged seed that repeats an accepted solution (within ``match_tolerance``)
    changes nothing that is returned, so its acceptance checks are skipped.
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
        duplicate = False
        for m in range(min(n_sol, sols.shape[0])):
            if abs(sols[m, 0] - xs) <= fopt[FO_MATCH] and abs(sols[m, 1] - ys) <= fopt[FO_MATCH]:
                duplicate = True
        if duplicate:
            # already accepted, and `first` is set: the checks below could change nothing
            continue
        st, n_ev = fast.poincare_map_nb(
            xs, ys, energy, policy, angle, k_hat, fast.FLIGHT_ALLOWED, fopt[FO_RTOL], fopt[FO_ATOL],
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
        lin = linearise(xs, ys, energy, policy, angle, k_hat, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux)  # fmt: skip
        if lin[0] != fast.OK:
            continue
        if n_sol < sols.shape[0]:
            sols[n_sol, 0] = xs
            sols[n_sol, 1] = ys
        n_sol += 1
        if first < 0:
            first = i
            first_lin[0], first_lin[1], first_lin[2], first_lin[3] = lin[0], lin[1], lin[2], lin[3]
            first_lin[4], first_lin[5], first_lin[6] = lin[4], lin[5], lin[6]
        if iopt[IO_ALLSEEDS] == 0:
            break
    if n_sol > 0:
        return ST_OK, n_sol, first
    return (ST_NOT_GROUNDED_RUNNING if any_converged else ST_NEWTON_DIVERGED), 0, -1
