"""Conversion between the dimensionless BSLIP and a bird in SI units (paper sec. 2.2).

Units: time T = 1/ω0, length L = g/ω0², with ω0 = √(k/m); so speed g/ω0, acceleration
g and force m·g (a dimensionless leg force is in body weights). The leg rest length
l̂0 = l0/L = ω0² l0 / g equals the dimensionless stiffness k̂.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from pipeline.bslip.constants import GRAVITY_M_S2
from pipeline.validation import check_range


@dataclass(frozen=True)
class BirdScale:
    """Unit system of one bird: mass (kg), natural frequency ω0 (rad/s), optional rest length (m).

    Examples
    --------
    >>> s = BirdScale.from_leg(mass_kg=0.2, stiffness_n_m=200.0, rest_length_m=0.0525)
    >>> round(s.omega0_rad_s, 6), round(s.k_hat, 6)
    (31.622777, 5.351682)
    >>> round(float(s.length_m(s.k_hat)), 6)
    0.0525
    """

    mass_kg: float
    omega0_rad_s: float
    rest_length_m: float | None = None

    @classmethod
    def from_leg(cls, *, mass_kg, stiffness_n_m, rest_length_m=None) -> BirdScale:
        """Scale from body mass m (kg), leg stiffness k (N/m) and optionally rest length l0 (m)."""
        m = check_range(mass_kg, name="mass_kg", low=0.0, low_inclusive=False, unit="kg")
        k = check_range(
            stiffness_n_m, name="stiffness_n_m", low=0.0, low_inclusive=False, unit="N/m"
        )
        if rest_length_m is not None:
            rest_length_m = check_range(rest_length_m, name="rest_length_m", low=0.0, low_inclusive=False, unit="m")  # fmt: skip
        return cls(mass_kg=m, omega0_rad_s=math.sqrt(k / m), rest_length_m=rest_length_m)

    @classmethod
    def from_k_hat(cls, *, mass_kg, k_hat, rest_length_m) -> BirdScale:
        """Scale of a bird of mass m and rest length l0 that has dimensionless stiffness k̂."""
        m = check_range(mass_kg, name="mass_kg", low=0.0, low_inclusive=False, unit="kg")
        kh = check_range(k_hat, name="k_hat", low=0.0, low_inclusive=False)
        l0 = check_range(
            rest_length_m, name="rest_length_m", low=0.0, low_inclusive=False, unit="m"
        )
        return cls(mass_kg=m, omega0_rad_s=math.sqrt(kh * GRAVITY_M_S2 / l0), rest_length_m=l0)

    @property
    def stiffness_n_m(self) -> float:
        """Leg stiffness k = m ω0² (N/m)."""
        return self.mass_kg * self.omega0_rad_s**2

    @property
    def time_unit_s(self) -> float:
        """T = 1/ω0 (s)."""
        return 1.0 / self.omega0_rad_s

    @property
    def length_unit_m(self) -> float:
        """L = g/ω0² (m)."""
        return GRAVITY_M_S2 / self.omega0_rad_s**2

    @property
    def speed_unit_m_s(self) -> float:
        """L/T = g/ω0 (m/s)."""
        return GRAVITY_M_S2 / self.omega0_rad_s

    @property
    def force_unit_n(self) -> float:
        """Body weight m g (N)."""
        return self.mass_kg * GRAVITY_M_S2

    @property
    def k_hat(self) -> float:
        """k̂ = l̂0 = ω0² l0 / g (needs ``rest_length_m``)."""
        if self.rest_length_m is None:
            raise ValueError("k_hat needs rest_length_m")
        return self.rest_length_m / self.length_unit_m

    def time_s(self, t_hat):
        """Dimensionless time → s."""
        return np.asarray(t_hat) * self.time_unit_s

    def length_m(self, x_hat):
        """Dimensionless length → m."""
        return np.asarray(x_hat) * self.length_unit_m

    def speed_m_s(self, v_hat):
        """Dimensionless speed → m/s."""
        return np.asarray(v_hat) * self.speed_unit_m_s

    def force_n(self, f_hat):
        """Force in body weights → N."""
        return np.asarray(f_hat) * self.force_unit_n

    def time_hat(self, t_s):
        """s → dimensionless time."""
        return np.asarray(t_s) / self.time_unit_s

    def length_hat(self, x_m):
        """m → dimensionless length."""
        return np.asarray(x_m) / self.length_unit_m

    def speed_hat(self, v_m_s):
        """m/s → dimensionless speed."""
        return np.asarray(v_m_s) / self.speed_unit_m_s

    def force_hat(self, f_n):
        """N → body weights."""
        return np.asarray(f_n) / self.force_unit_n

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)
