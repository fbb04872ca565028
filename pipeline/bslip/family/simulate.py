"""Time courses of a family orbit: one leg's stance from touch-down to take-off.

On a periodic orbit every leg has the same stance, so one step from the LTP holds all of
it: the new leg from its touch-down to the end of the step, then (shifted by the period)
the stance leg from the start of the step to its take-off. Evaluated on the dense output of
the SciPy reference path (:mod:`pipeline.bslip.family.reference`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.bslip.family import model as M
from pipeline.bslip.family import reference as R
from pipeline.bslip.family.model import FamilyParams
from pipeline.bslip.family.poincare import ATOL, H_MAX, MAX_EVENTS, T_MAX, policy_angle


@dataclass
class Stance:
    """One leg's stance on a periodic orbit (dimensionless; forces in body weights).

    ``t`` time since touch-down, ``fraction`` t / contact time, ``fx`` fore–aft GRF
    (positive forward), ``fy`` vertical GRF, ``length`` leg length, ``rest_length`` λ,
    ``com`` (n, 2) CoM relative to the foot, ``contact_time``; ``status`` ok or why not.
    """

    status: str
    t: np.ndarray
    fraction: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    length: np.ndarray
    rest_length: np.ndarray
    com: np.ndarray
    contact_time: float


def _leg_samples(segments, t_grid, foot_x, p):
    """Force components, length, rest length, CoM rel. foot of the leg on foot ``foot_x``."""
    out = np.full((t_grid.size, 6), np.nan)
    for t0, t1, sol, c in segments:
        for slot in (0, 1):
            o = 4 * slot
            if c[o] < 0.5 or abs(c[o + 1] - foot_x) > 1e-9:
                continue
            mask = (t_grid >= t0 - 1e-9) & (t_grid <= t1 + 1e-9) & np.isnan(out[:, 0])
            for i in np.nonzero(mask)[0]:
                s = sol(min(max(t_grid[i], t0), t1))
                f, ex, ey, _, _, _ = M.leg_terms(
                    t_grid[i], s[0], s[1], s[2], s[3], c[o + 1], c[o + 2], c[o + 3], c[o] > 1.5,
                    p[0], p[1], p[2], p[3], int(p[4]), p[5],
                )  # fmt: skip
                sig, _ = M.progress(
                    t_grid[i], s[0], s[1], s[2], s[3], c[o + 1], c[o + 2], c[o + 3], c[o] > 1.5,
                    int(p[4]), p[5],
                )  # fmt: skip
                out[i] = (
                    f * ex,
                    f * ey,
                    np.hypot(s[0] - c[o + 1], s[1]),
                    p[0] * (1.0 + p[1] * min(sig, 1.0)),
                    s[0] - c[o + 1],
                    s[1],
                )
    return out


def orbit_stance(
    params: FamilyParams, *, policy: str = "aperture", angle_deg: float, z, n: int = 201,
    rtol: float = 1e-10,
) -> Stance:  # fmt: skip
    """One leg's stance on the periodic orbit through the section state ``z`` (a fixed point).

    Parameters
    ----------
    params : FamilyParams
        The member (with its balancing ĉ).
    policy, angle_deg : str, float
    z : array_like, shape (4,)
        The fixed point (x̂_rel, ŷ, x̂', m).
    n : int
        Samples over the stance (touch-down and take-off included).
    """
    code, angle = policy_angle(policy, angle_deg)
    st = R.step(
        z, params, policy_code=code, angle=angle, rtol=rtol, atol=ATOL, t_max=T_MAX, h_max=H_MAX,
        max_events=MAX_EVENTS, dense=True,
    )  # fmt: skip
    kinds = tuple(e[0] for e in st.events)
    empty = np.array([])
    if st.status != 0 or kinds != (1, 2, 5):
        return Stance("not_grounded_running", empty, empty, empty, empty, empty, empty,
                      np.empty((0, 2)), np.nan)  # fmt: skip
    t_td, t_to, period = (e[1] for e in st.events)
    p = params.vector()
    # the new leg: the foot of the touch-down; the old one stands at x = 0
    foot_new = next(c[5] for _, _, _, c in st.segments if c[4] > 0.5)
    contact = (period - t_td) + t_to
    tau = np.linspace(0.0, contact, n)
    first = tau <= period - t_td
    a = _leg_samples(st.segments, t_td + tau[first], foot_new, p)
    b = _leg_samples(st.segments, tau[~first] - (period - t_td), 0.0, p)
    data = np.vstack([a, b])
    return Stance("ok", tau, tau / contact, data[:, 0], data[:, 1], data[:, 2], data[:, 3],
                  data[:, 4:6], float(contact))  # fmt: skip


def shape_measures(fraction, force) -> dict:
    """Skew and flatness of a force curve over the stance fraction.

    ``peak_fraction`` (where the maximum is; 0.5 for a symmetric curve), ``centroid``
    (∫ s F ds / ∫ F ds), ``skewness`` (third standardized moment of F as a distribution over
    s; > 0 = positively skewed, the mass early and a tail late), ``flatness`` (mean / peak:
    2/π = 0.637 for a half-sine, higher = flatter).
    """
    fraction = np.asarray(fraction, float)
    force = np.clip(np.asarray(force, float), 0.0, None)
    w = force / np.trapezoid(force, fraction)
    mean = np.trapezoid(fraction * w, fraction)
    var = np.trapezoid((fraction - mean) ** 2 * w, fraction)
    third = np.trapezoid((fraction - mean) ** 3 * w, fraction)
    return {
        "peak_fraction": float(fraction[np.argmax(force)]),
        "centroid": float(mean),
        "skewness": float(third / var**1.5),
        "flatness": float(np.trapezoid(force, fraction) / force.max()),
    }
