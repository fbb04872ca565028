"""A cheap, exact evaluator: the admissible lower-turning-point states at x̂_rel = 0.

The paper constrains the initial states of its fixed-point search at the
lower turning point (LTP) by two conditions (section 2.3.2): (I) the vertical
leg force exceeds body weight, so that the vertical speed inverts from down
to up, and (II) the kinetic energy is positive. For the symmetric states the
paper's 100³ search uses (x̂_rel = 0, section 2.3.2) the single stance leg is
vertical, its length is l̂ = ŷ and its compression ψ = k̂ − ŷ (l̂0 = k̂,
section 2.2), so with the energy at the LTP (section 2.3.2)

    Ê = ŷ + GR²/2 + (k̂ − ŷ)²/2

the conditions read

- (I)  ψ > 1                        ⇔  ŷ < k̂ − 1,
- (II) GR²/2 = Ê − ŷ − (k̂ − ŷ)²/2 > 0  ⇔  ŷ > k̂ − 1 − √D  with D = 2Ê − 2k̂ + 1
  (no admissible state at all where D <= 0),
- and the CoM above the ground, ŷ > 0.

The admissible heights form the open interval (ŷ_min, ŷ_max) with
ŷ_min = max(0, k̂ − 1 − √D) and ŷ_max = k̂ − 1. On it GR²/2 = (D − (ψ − 1)²)/2
falls as ŷ falls (ψ grows), so the speed is largest at the *highest*
admissible state, GR → √D as ψ → 1, and smallest at the lowest (GR = 0 where
ŷ_min = k̂ − 1 − √D, GR = √(2Ê − k̂²) where the ground bound ŷ > 0 is the active one).
Always GR < √(2Ê).

The leg-placement policy does not enter these conditions (they concern the
LTP only); the evaluator accepts both.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeline.scan.grid import POLICIES
from pipeline.validation import check_option

#: Enters the scan manifest; change it whenever the results may change.
VERSION = "1"

VARIABLES: dict[str, dict[str, str]] = {
    "admissible": {
        "units": "1",
        "long_name": "some LTP state at x_rel = 0 satisfies conditions I, II and y > 0",
    },
    "status": {"units": "1", "long_name": "admissible | no_kinetic_energy | below_ground"},
    "y_hat_min": {"units": "1", "long_name": "lowest admissible LTP height (open bound)"},
    "y_hat_max": {
        "units": "1",
        "long_name": "highest admissible LTP height k_hat - 1 (open bound)",
    },
    "psi_min": {"units": "1", "long_name": "leg compression at y_hat_max (= 1)"},
    "psi_max": {"units": "1", "long_name": "leg compression at y_hat_min"},
    "gr_min": {"units": "1", "long_name": "grounded-running speed at y_hat_min"},
    "gr_max": {"units": "1", "long_name": "grounded-running speed at y_hat_max, sqrt(2E - 2k + 1)"},
}


def admissible_ltp(k_hat: Any, energy_hat: Any) -> dict[str, np.ndarray]:
    """Admissible LTP heights, compressions and speeds at x̂_rel = 0 (section 2.3.2, conditions I-II).

    Parameters
    ----------
    k_hat : array-like, shape (n,)
        Dimensionless stiffness = leg rest length l̂0 (section 2.2).
    energy_hat : array-like, shape (n,)
        Dimensionless system energy Ê.

    Returns
    -------
    dict of str to ndarray, each of shape (n,)
        ``admissible`` (bool), ``status`` (str), and the open bounds
        ``y_hat_min``, ``y_hat_max``, ``psi_min``, ``psi_max``, ``gr_min``,
        ``gr_max`` (dimensionless; NaN where nothing is admissible).

    Examples
    --------
    >>> out = admissible_ltp([4.0], [5.0])   # D = 2*5 - 2*4 + 1 = 3
    >>> float(out["y_hat_min"][0]), float(out["y_hat_max"][0]), float(out["gr_max"][0]) ** 2
    (1.2679491924311228, 3.0, 2.9999999999999996)
    >>> str(admissible_ltp([4.0], [3.0])["status"][0])
    'no_kinetic_energy'
    """
    k_hat = np.asarray(k_hat, dtype=float)
    energy_hat = np.asarray(energy_hat, dtype=float)
    discriminant = 2.0 * energy_hat - 2.0 * k_hat + 1.0
    y_max = k_hat - 1.0
    has_energy = discriminant > 0.0
    root = np.sqrt(np.where(has_energy, discriminant, 0.0))
    y_min = np.maximum(0.0, y_max - root)
    above_ground = y_max > 0.0
    admissible = has_energy & above_ground
    status = np.where(
        ~has_energy, "no_kinetic_energy", np.where(~above_ground, "below_ground", "admissible")
    )

    def speed(y: np.ndarray) -> np.ndarray:
        # GR = sqrt(2 T); T may come out as -1e-16 at the bound where it is exactly 0.
        kinetic = energy_hat - y - 0.5 * (k_hat - y) ** 2
        return np.sqrt(2.0 * np.maximum(kinetic, 0.0))

    nan = np.full(k_hat.shape, np.nan)
    y_min = np.where(admissible, y_min, nan)
    y_max = np.where(admissible, y_max, nan)
    return {
        "admissible": admissible,
        "status": status.astype(str),
        "y_hat_min": y_min,
        "y_hat_max": y_max,
        "psi_min": np.where(admissible, 1.0, nan),
        "psi_max": k_hat - y_min,
        "gr_min": speed(y_min),
        "gr_max": speed(y_max),
    }


def evaluate_chunk(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """Scan evaluator (see :mod:`pipeline.scan.evaluator`): :func:`admissible_ltp` at every point.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
        ``(k_hat, angle_rad, energy_hat)``; the angle does not enter.
    policy : {"aperture", "attack"}
    options : dict
        Must be empty (the conditions have no tolerances).

    Returns
    -------
    dict of str to ndarray, each of shape (n,)
    """
    check_option(policy, tuple(POLICIES), name="policy")
    if options:
        unknown = ", ".join(sorted(options))
        raise ValueError(f"the admissible evaluator takes no options; got {unknown}")
    points = np.asarray(points, dtype=float)
    return admissible_ltp(points[:, 0], points[:, 2])
