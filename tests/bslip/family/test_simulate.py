"""Stance time courses of family orbits: impulse balance over a period and symmetry."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.bslip.family.fixed_point import balanced_fixed_point
from pipeline.bslip.family.model import FamilyParams
from pipeline.bslip.family.simulate import orbit_stance, shape_measures


def _stance(params):
    fp = balanced_fixed_point(params, angle_deg=65.0, energy_hat=10.0)
    assert fp.status == "ok"
    return fp, orbit_stance(fp.params, angle_deg=65.0, z=fp.z, n=801)


@pytest.mark.parametrize(
    "params",
    [FamilyParams(5.3), FamilyParams(5.3, epsilon=0.07), FamilyParams(5.3, epsilon=0.05, eta=-0.2)],
)
def test_one_stance_carries_the_body_weight_of_one_period(params):
    # per step one leg's whole stance happens; on a periodic orbit its vertical impulse is the
    # weight times the period and its fore-aft impulse is zero
    fp, st = _stance(params)
    assert st.status == "ok"
    assert st.contact_time == pytest.approx(fp.contact_time, rel=1e-9)
    assert np.trapezoid(st.fy, st.t) == pytest.approx(fp.period, rel=2e-5)
    assert abs(np.trapezoid(st.fx, st.t)) < 2e-5 * fp.period


def test_conservative_stance_is_symmetric_and_ends_at_rest_length():
    _, st = _stance(FamilyParams(5.3))
    np.testing.assert_allclose(st.fy, st.fy[::-1], atol=1e-7)
    np.testing.assert_allclose(st.fx, -st.fx[::-1], atol=1e-7)
    assert st.length[0] == pytest.approx(5.3, abs=1e-9)
    assert st.length[-1] == pytest.approx(5.3, abs=1e-7)
    m = shape_measures(st.fraction, st.fy)
    assert m["peak_fraction"] == pytest.approx(0.5, abs=1e-3)
    assert abs(m["skewness"]) < 1e-6


def test_lengthened_stance_ends_longer_than_it_began():
    _, st = _stance(FamilyParams(5.3, epsilon=0.07))
    assert st.rest_length[0] == pytest.approx(5.3, abs=1e-9)
    assert st.rest_length[-1] == pytest.approx(5.3 * 1.07, abs=1e-9)
    assert st.length[-1] > st.length[0] * 1.02


def test_shape_measures_of_a_half_sine():
    s = np.linspace(0, 1, 2001)
    m = shape_measures(s, np.sin(np.pi * s))
    assert m["flatness"] == pytest.approx(2 / np.pi, abs=1e-6)
    assert m["skewness"] == pytest.approx(0.0, abs=1e-9)
    early = shape_measures(s, np.sin(np.pi * s) * (1.5 - s))
    assert early["skewness"] > 0 and early["peak_fraction"] < 0.5
