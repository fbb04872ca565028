"""Mechanical energies of the CoM and their phase shift (paper section 2.1; Cavagna 1975).

``Ep = m g y`` from the CoM height and ``Ek = m (vx**2 + vy**2) / 2`` from its
velocity (horizontal plus vertical, as the paper). The phase shift is the time
between the absolute minima of Ep and Ek, as a fraction of the period times
360° (the paper's criterion 4 rejects shifts above 45°, after Ahn et al. 2004).

Period: the CoM's energies oscillate once per *step*; with ``period="step"``
(the default, ``params.phase_period``) the minima are searched over one step
(plate 1's TD to plate 2's TD) and the shift is taken cyclically on that period,
so in-phase (bouncing) mechanics give 0° and out-of-phase (vaulting) mechanics
180°, Cavagna's convention. ``period="stride"`` divides the same time difference
by the stride (two steps), the paper's literal wording, which halves every value.
"""

from __future__ import annotations

import math

import numpy as np


def potential_energy(com: np.ndarray, mass_kg: float, *, gravity_m_s2: float) -> np.ndarray:
    """``Ep = m g y`` (J), shape (n,), from the CoM (n, 3) in metres (y up)."""
    return mass_kg * gravity_m_s2 * np.asarray(com, dtype=float)[:, 1]


def kinetic_energy(velocity: np.ndarray, mass_kg: float) -> np.ndarray:
    """``Ek = m (vx**2 + vy**2) / 2`` (J), shape (n,), from the CoM velocity (n, 3) in m/s."""
    velocity = np.asarray(velocity, dtype=float)
    return 0.5 * mass_kg * (velocity[:, 0] ** 2 + velocity[:, 1] ** 2)


def phase_shift_deg(
    time: np.ndarray,
    ep: np.ndarray,
    ek: np.ndarray,
    *,
    start_s: float,
    step_s: float,
    period: str = "step",
) -> float:
    """Phase shift between the absolute minima of Ep and Ek (degrees, in [0, 180]).

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    ep, ek : ndarray, shape (n,)
        Potential and kinetic energy (J).
    start_s : float
        Start of the step over which the minima are searched (s).
    step_s : float
        Step duration (s).
    period : {"step", "stride"}
        Divide by the step (cyclic on the step) or by the stride (two steps).

    Examples
    --------
    >>> t = np.linspace(0, 1, 1001)
    >>> ep = np.cos(2 * np.pi * t); ek = np.cos(2 * np.pi * (t - 0.1))
    >>> round(phase_shift_deg(t, ep, ek, start_s=0.0, step_s=1.0), 1)
    36.0
    """
    time = np.asarray(time, dtype=float)
    keep = (time >= start_s) & (time < start_s + step_s)
    if keep.sum() < 3:
        return math.nan
    t = time[keep]
    ep_k, ek_k = np.asarray(ep)[keep], np.asarray(ek)[keep]
    if not (np.any(np.isfinite(ep_k)) and np.any(np.isfinite(ek_k))):
        return math.nan
    difference = abs(float(t[np.nanargmin(ek_k)] - t[np.nanargmin(ep_k)]))
    if period == "step":
        difference = min(difference, step_s - difference)
        return 360.0 * difference / step_s
    if period == "stride":
        return 360.0 * difference / (2.0 * step_s)
    raise ValueError(f"period must be 'step' or 'stride', got {period!r}")
