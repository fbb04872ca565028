"""SI units of a bird: T = 1/omega0, L = g/omega0^2, k_hat = omega0^2 l0 / g."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.bslip.constants import GRAVITY_M_S2
from pipeline.bslip.units import BirdScale
from pipeline.errors import DataError


def test_paper_units():
    s = BirdScale.from_leg(mass_kg=0.2, stiffness_n_m=500.0, rest_length_m=0.05)
    w = math.sqrt(500.0 / 0.2)
    assert math.isclose(s.omega0_rad_s, w)
    assert math.isclose(s.time_unit_s, 1 / w)
    assert math.isclose(s.length_unit_m, GRAVITY_M_S2 / w**2)
    assert math.isclose(s.k_hat, w**2 * 0.05 / GRAVITY_M_S2)
    # dimensionless stiffness = k / (m g / L) as in the paper (k_hat = T^2 M^-1 k)
    assert math.isclose(
        s.k_hat, 500.0 * s.length_unit_m / (0.2 * GRAVITY_M_S2) * 0.05 / s.length_unit_m
    )
    assert math.isclose(s.stiffness_n_m, 500.0)
    assert math.isclose(s.force_n(1.0), 0.2 * GRAVITY_M_S2)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    m=st.floats(0.05, 5.0), k=st.floats(10.0, 5000.0), l0=st.floats(0.02, 0.5), v=st.floats(-10, 10)
)
def test_conversions_round_trip(m, k, l0, v):
    s = BirdScale.from_leg(mass_kg=m, stiffness_n_m=k, rest_length_m=l0)
    assert math.isclose(float(s.speed_m_s(s.speed_hat(v))), v, rel_tol=1e-12, abs_tol=1e-12)
    assert math.isclose(float(s.length_m(s.length_hat(l0))), l0, rel_tol=1e-12)
    assert math.isclose(float(s.time_s(s.time_hat(0.3))), 0.3, rel_tol=1e-12)
    assert math.isclose(float(s.force_n(s.force_hat(v))), v, rel_tol=1e-12, abs_tol=1e-12)
    same = BirdScale.from_k_hat(mass_kg=m, k_hat=s.k_hat, rest_length_m=l0)
    assert math.isclose(same.omega0_rad_s, s.omega0_rad_s, rel_tol=1e-12)


def test_bad_values_name_the_key():
    with pytest.raises(DataError, match="mass_kg"):
        BirdScale.from_leg(mass_kg=-1.0, stiffness_n_m=100.0)
    with pytest.raises(ValueError):
        _ = BirdScale(mass_kg=0.2, omega0_rad_s=30.0).k_hat
