"""Shared pieces of the compiled fixed-point searches: status codes, option vectors, small kernels.

The searches of :mod:`pipeline.bslip.symmetric_search` (the exhaustive symmetric
search) and :mod:`pipeline.bslip.paper_search` (the paper's ten-start Newton seeding,
Andrada et al. 2013, sec. 2.3.2) share the status codes of a parameter point, the
stability codes, the integer and float option vectors ``iopt`` / ``fopt`` (one entry
per name of :data:`IOPT_NAMES` / :data:`FOPT_NAMES`), the layout of a verified orbit's
figures (:data:`ORBIT_NAMES`) and the kernels here: the LTP energy of a height, the
admissible LTP heights, the eigenvalues of DP and the stability type.

Energy can be replaced by the speed: with ``energy_mode = 1`` the third parameter is
GR and each height ŷ gets the energy Ê(ŷ) = ŷ + GR²/2 + (k̂ − ŷ)²/2 of the LTP
(x̂_rel = 0, ŷ, GR), so that the roots are the symmetric fixed points of exactly that
speed (used by :mod:`pipeline.maps.slice`).

Everything here is ``@njit(cache=True)`` or a module constant (numba reads globals as
compile-time constants).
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

#: Figures of a verified orbit, the first columns of a search's float output (``res`` of
#: :func:`pipeline.bslip.symmetric_search.verify_root` has at least ``N_ORBIT`` entries; the
#: last one receives the touch-down leg angle θ in rad).
ORBIT_NAMES = (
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
    "td_leg_angle_rad",
)
N_ORBIT = len(ORBIT_NAMES)
F_Y, F_XREL, F_PSI, F_GR, F_E, F_TD, F_PERIOD, F_DS, F_CONTACT = range(9)
F_L1R, F_L1I, F_L2R, F_L2I, F_ABS, F_CLOSURE, F_THETA = range(9, 16)

#: Integer option vector ``iopt`` and float option vector ``fopt`` of the searches.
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
#: ``[maps]`` keys that :func:`option_vectors` reads (the exhaustive search's tuning).
SEARCH_MAPS_KEYS = (
    "residual_samples",
    "residual_samples_attack",
    "sample_spacing",
    "edge_fraction",
    "edge_bisections",
    "fold_iterations",
    "root_tolerance",
    "root_max_iterations",
    "match_tolerance",
    "symmetry_tolerance",
)
#: Solver keys that :func:`option_vectors` reads (``[solver]`` names; ``rtol``/``atol`` are the
#: compiled path's tolerances).
SEARCH_SOLVER_KEYS = (
    "newton_max_iterations",
    "seed_count",
    "jacobian_scheme",
    "max_integrator_steps",
    "max_events",
    "closure_tolerance",
    "min_psi",
    "newton_tolerance",
    "newton_fd_step",
    "jacobian_step",
    "seed_base",
    "seed_upper_margin",
    "rtol",
    "atol",
    "max_step_time",
    "max_step_size",
)


def option_vectors(*, search, maps, solver, policy_code, energy_mode, newton_all_seeds):
    """The searches' option vectors ``(iopt, fopt)`` from the ``[maps]`` and solver options.

    The one place that packs :data:`IOPT_NAMES` / :data:`FOPT_NAMES`, for
    :func:`pipeline.bslip.fixed_point.fixed_point` and the maps' evaluator alike.

    Parameters
    ----------
    search : int
        ``SEARCH_PAPER``, ``SEARCH_EXHAUSTIVE`` or ``SEARCH_BOTH``.
    maps : mapping
        At least :data:`SEARCH_MAPS_KEYS` (``sample_spacing`` "cosine" or "uniform").
    solver : mapping
        At least :data:`SEARCH_SOLVER_KEYS` (``jacobian_scheme`` "central" or "forward").
    policy_code : int
        0 fixed aperture, 1 fixed attack (which ``residual_samples`` applies).
    energy_mode : int
        ``ENERGY_MODE_ENERGY`` (third coordinate Ê) or 1 (GR).
    newton_all_seeds : bool
        Run Newton from every seed (the maps' second-solution check), not only until one converges.

    Returns
    -------
    iopt : ndarray of int64, fopt : ndarray of float64
    """
    ivals = {
        "search": int(search),
        "residual_samples": int(
            maps["residual_samples"] if policy_code == 0 else maps["residual_samples_attack"]
        ),
        "edge_bisections": int(maps["edge_bisections"]),
        "root_max_iterations": int(maps["root_max_iterations"]),
        "newton_max_iterations": int(solver["newton_max_iterations"]),
        "seed_count": int(solver["seed_count"]),
        "newton_all_seeds": int(bool(newton_all_seeds)),
        "central_jacobian": int(solver["jacobian_scheme"] == "central"),
        "max_integrator_steps": int(solver["max_integrator_steps"]),
        "max_events": int(solver["max_events"]),
        "energy_mode": int(energy_mode),
        "cosine_spacing": int(maps["sample_spacing"] == "cosine"),
        "fold_iterations": int(maps["fold_iterations"]),
    }
    fvals = {name: solver[name] for name in FOPT_NAMES if name in SEARCH_SOLVER_KEYS}
    fvals.update({name: maps[name] for name in FOPT_NAMES if name in SEARCH_MAPS_KEYS})
    iopt = np.array([ivals[name] for name in IOPT_NAMES], dtype=np.int64)
    fopt = np.array([float(fvals[name]) for name in FOPT_NAMES], dtype=np.float64)
    return iopt, fopt


(
    IO_SEARCH, IO_SAMPLES, IO_EDGE, IO_ROOTIT, IO_NEWTONIT, IO_SEEDS, IO_ALLSEEDS,
    IO_CENTRAL, IO_MAXSTEPS, IO_MAXEV, IO_EMODE, IO_COSINE, IO_FOLD,
) = range(13)  # fmt: skip
(
    FO_ROOTTOL, FO_CLOSURE, FO_MINPSI, FO_MATCH, FO_SYM, FO_NEWTONTOL, FO_FDSTEP, FO_JSTEP,
    FO_SEEDBASE, FO_SEEDMARGIN, FO_RTOL, FO_ATOL, FO_TMAX, FO_EDGEFRAC, FO_HMAX,
) = range(15)  # fmt: skip


@njit(cache=True, inline="always")
def energy_for(y, k_hat, third, energy_mode):
    """Energy of the LTP (0, ŷ): Ê itself (mode 0) or ŷ + GR²/2 + (k̂ − ŷ)²/2 at GR = ``third`` (mode 1)."""
    if energy_mode == ENERGY_MODE_ENERGY:
        return third
    psi = k_hat - y
    return y + 0.5 * third * third + 0.5 * psi * psi


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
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
def linearise(x_rel, y, energy, policy, angle, k_hat, iopt, fopt, ev_kind, ev_t, ev_state, ev_aux):  # fmt: skip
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
