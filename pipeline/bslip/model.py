"""Closed-form pieces of the dimensionless BSLIP model (paper, secs. 2.2 and 2.3.2).

Plain numpy, shared by both integration paths and the result objects: energy, leg
geometry, the LTP speed GR from the energy, the admissible LTP heights and the
paper's ten Newton seeds.
"""

from __future__ import annotations

import math

import numpy as np


def leg_angle(x, y, x_foot, h_foot=0.0):
    """Leg angle α with the ground on the forward side (rad): α = π − atan2(ŷ − h, x̂ − x̂_F).

    90° at midstance, above 90° once the foot is behind the CoM (paper sec. 2.3.1).

    Examples
    --------
    >>> round(math.degrees(leg_angle(0.0, 4.0, 0.0)), 6)
    90.0
    >>> bool(leg_angle(1.0, 4.0, 0.0) > math.pi / 2)
    True
    """
    return np.pi - np.arctan2(np.asarray(y) - h_foot, np.asarray(x) - x_foot)


def leg_lengths(state, feet):
    """Leg lengths l̂_i to each foot for state(s) (..., 4) and feet (n_legs, 2) of (x̂_F, ĥ_F)."""
    state = np.asarray(state, dtype=float)
    feet = np.atleast_2d(np.asarray(feet, dtype=float))
    dx = state[..., 0, None] - feet[:, 0]
    dy = state[..., 1, None] - feet[:, 1]
    return np.hypot(dx, dy)


def total_energy(state, feet, l0, contact=None):
    """Dimensionless energy Ê = ŷ + (x̂'² + ŷ'²)/2 + Σ_contact (l̂0 − l̂_i)²/2.

    Parameters
    ----------
    state : array_like, shape (..., 4)
        (x̂, ŷ, x̂', ŷ').
    feet : array_like, shape (n_legs, 2)
        Foot positions (x̂_F, ĥ_F) of the legs in contact.
    l0 : float
        Leg rest length l̂0 = k̂.
    contact : array_like of bool, shape (..., n_legs), optional
        Which legs are in contact (default: all).

    Examples
    --------
    >>> round(float(total_energy([0.0, 4.0, 3.0, 0.0], [[0.0, 0.0]], 5.3)), 12)
    9.345
    """
    state = np.asarray(state, dtype=float)
    spring = (l0 - leg_lengths(state, feet)) ** 2 / 2.0
    if contact is not None:
        spring = np.where(np.asarray(contact, dtype=bool), spring, 0.0)
    return state[..., 1] + (state[..., 2] ** 2 + state[..., 3] ** 2) / 2.0 + spring.sum(axis=-1)


def ltp_speed(x_rel, y, energy_hat, l0):
    """Grounded-running speed GR = x̂' at an LTP (x̂_rel, ŷ) of energy Ê on flat ground.

    GR = √(2 (Ê − ŷ − ψ²/2)), ψ = l̂0 − √(x̂_rel² + ŷ²) (paper sec. 2.3.2); NaN where the
    kinetic energy would be negative. Always GR <= √(2Ê) for ŷ > 0.

    Examples
    --------
    >>> round(ltp_speed(0.0, 4.0, 10.0, 5.3), 6)  # √(2 (10 − 4 − 1.3²/2))
    3.210919
    """
    psi = l0 - math.hypot(x_rel, y)
    kinetic = energy_hat - y - psi * psi / 2.0
    return math.sqrt(2.0 * kinetic) if kinetic > 0.0 else math.nan


def ltp_height_bounds(k_hat, energy_hat):
    """Open interval of admissible LTP heights ŷ with x̂_rel = 0, or None if it is empty.

    With the leg vertical at the LTP (sin α = 1): condition I, ψ = k̂ − ŷ > 1, gives
    ŷ < k̂ − 1; condition II, positive kinetic energy Ê − ŷ − (k̂ − ŷ)²/2 > 0, gives
    ŷ > k̂ − 1 − √(2Ê − 2k̂ + 1) (no solution when 2Ê − 2k̂ + 1 <= 0; the other root
    k̂ − 1 + √(...) lies above the condition-I bound); and ŷ > 0.

    Returns
    -------
    (lower, upper) : tuple of float or None

    Examples
    --------
    >>> lo, hi = ltp_height_bounds(5.3, 10.0)
    >>> round(lo, 6), round(hi, 6)
    (1.075097, 4.3)
    >>> ltp_height_bounds(10.0, 8.0) is None
    True
    """
    disc = 2.0 * energy_hat - 2.0 * k_hat + 1.0
    if disc <= 0.0:
        return None
    lower = max(0.0, k_hat - 1.0 - math.sqrt(disc))
    upper = k_hat - 1.0
    if upper <= lower:
        return None
    return lower, upper


def paper_seeds(k_hat, energy_hat, *, n_seeds=10, base=1.3, upper_margin=1.05):
    """The paper's Newton starts ŷ_i = ub − (ub − lb)(base^(i−1) − 1)/(base^(n−1) − 1).

    ub = k̂ − ``upper_margin`` (1.05 in the paper), lb the kinetic-energy lower bound of
    :func:`ltp_height_bounds`; i = 1..n (paper sec. 2.3.2). Empty if no admissible height.

    Examples
    --------
    >>> s = paper_seeds(5.3, 10.0)
    >>> len(s), round(float(s[0]), 6), round(float(s[-1]), 6)
    (10, 4.25, 1.075097)
    """
    bounds = ltp_height_bounds(k_hat, energy_hat)
    if bounds is None:
        return np.empty(0)
    lb = bounds[0]
    ub = k_hat - upper_margin
    if ub <= lb:
        return np.empty(0)
    i = np.arange(1, n_seeds + 1)
    return ub - (ub - lb) * (base ** (i - 1) - 1.0) / (base ** (n_seeds - 1) - 1.0)


def touchdown_foot(x, y, stance_foot, *, policy_code, angle, l0):
    """Foot x-position of a touch-down and the acute TD angle (rad) with the ground.

    Fixed aperture: the new leg is at α − φ0 (α of the stance leg), so x̂_F = x̂ + l̂0 cos(α − φ0);
    fixed attack: x̂_F = x̂ + l̂0 cos α0.
    """
    if policy_code == 0:
        theta = float(leg_angle(x, y, stance_foot[0], stance_foot[1])) - angle
    else:
        theta = angle
    return x + l0 * math.cos(theta), theta


def acute_angle_deg(theta):
    """The acute angle (degrees) between a leg at angle ``theta`` (rad) and the ground."""
    deg = math.degrees(theta) % 180.0
    return min(deg, 180.0 - deg)
