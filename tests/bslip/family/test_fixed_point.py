"""Fixed points of the family: the conservative limit, the two paths, the energy balance."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.bslip import constants as C
from pipeline.bslip import fixed_point as conservative_fixed_point
from pipeline.bslip.family.fixed_point import balanced_fixed_point, classify, fixed_point
from pipeline.bslip.family.model import FamilyParams

POINTS = [
    # (k̂, policy, angle, Ê)
    (5.3, "aperture", 65.0, 10.0),
    (8.0, "aperture", 68.0, 14.0),
    (4.0, "aperture", 60.0, 6.0),
    (6.5, "aperture", 62.0, 9.0),
]


@pytest.mark.parametrize("k_hat, policy, angle, energy", POINTS)
def test_balanced_orbit_without_lengthening_is_the_conservative_fixed_point(
    k_hat, policy, angle, energy
):
    ref = conservative_fixed_point(k_hat, energy_hat=energy, phi0_deg=angle)
    assert ref.status == C.OK
    fp = balanced_fixed_point(
        FamilyParams(k_hat), policy=policy, angle_deg=angle, energy_hat=energy
    )
    assert fp.status == C.OK
    assert abs(fp.params.c_hat) < 1e-9
    assert fp.z[0] == pytest.approx(ref.x_rel_hat, abs=1e-8)
    assert fp.z[1] == pytest.approx(ref.y_hat, abs=1e-8)
    assert fp.z[2] == pytest.approx(ref.gr, abs=1e-8)
    assert fp.psi == pytest.approx(ref.psi, abs=1e-8)
    # DP: the conservative pair, the neutral energy direction (1) and the inert memory (0)
    lam = sorted(fp.eigenvalues, key=lambda v: (round(abs(v), 6), v.imag))
    assert abs(lam[0]) < 1e-6
    assert any(abs(v - 1.0) < 1e-5 for v in lam)
    for v in ref.eigenvalues:
        assert min(abs(v - w) for w in lam) < 1e-5


@pytest.mark.parametrize("k_hat, policy, angle, energy", [POINTS[0], POINTS[3]])
def test_fast_and_reference_balanced_orbits_agree(k_hat, policy, angle, energy):
    params = FamilyParams(k_hat, epsilon=0.07)
    fast = balanced_fixed_point(params, policy=policy, angle_deg=angle, energy_hat=energy)
    ref = balanced_fixed_point(
        params, policy=policy, angle_deg=angle, energy_hat=energy, path="reference"
    )
    assert fast.status == ref.status == C.OK
    np.testing.assert_allclose(fast.z, ref.z, rtol=0, atol=1e-8)
    assert fast.params.c_hat == pytest.approx(ref.params.c_hat, abs=1e-8)
    np.testing.assert_allclose(np.abs(fast.eigenvalues), np.abs(ref.eigenvalues), atol=1e-5)
    assert fast.stability == ref.stability


def test_balancing_damping_removes_what_the_lengthening_injects():
    fp = balanced_fixed_point(FamilyParams(5.3, epsilon=0.07), angle_deg=65.0, energy_hat=10.0)
    assert fp.status == C.OK
    assert fp.params.c_hat > 0.0
    assert fp.work_actuator > 0.0
    assert fp.work_actuator + fp.work_damper - fp.released == pytest.approx(0.0, abs=1e-9)
    assert fp.energy_hat == pytest.approx(10.0, abs=1e-12)


def test_fixed_point_at_the_balancing_damping_returns_the_balanced_orbit():
    fp = balanced_fixed_point(FamilyParams(5.3, epsilon=0.05), angle_deg=65.0, energy_hat=10.0)
    again = fixed_point(fp.params, angle_deg=65.0, z0=fp.z + np.array([1e-3, -1e-3, 2e-3, 0.0]))
    assert again.status == C.OK
    np.testing.assert_allclose(again.z, fp.z, atol=1e-8)


def test_stiffness_change_alone_is_balanced_by_damping_too():
    fp = balanced_fixed_point(FamilyParams(5.3, eta=0.2), angle_deg=65.0, energy_hat=10.0)
    assert fp.status == C.OK
    assert fp.work_actuator > 0.0 and fp.params.c_hat > 0.0


def test_time_law_gives_a_balanced_orbit_whose_memory_is_the_time_since_touchdown():
    fp = balanced_fixed_point(
        FamilyParams(5.3, epsilon=0.07, profile="time", tau_hat=1.6),
        angle_deg=65.0,
        energy_hat=10.0,
    )
    assert fp.status == C.OK
    # the stance leg touched down one single-support-plus-double-support ago
    assert 0.0 < fp.z[3] < fp.contact_time


def test_stability_type_ignores_the_inert_memory_direction():
    assert classify([0.9 + 0.3j, 0.9 - 0.3j, 0.5, 0.0]) == C.STABLE_SPIRAL
    assert classify([1.2, 0.5, 1e-9]) == C.SADDLE
    assert classify([1.2, 1.1, 0.0]) == C.UNSTABLE_NODE
