"""The family's compiled path: the conservative member is the conservative BSLIP, both paths
agree on the variants, and the energy balance closes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.bslip import constants as C
from pipeline.bslip import poincare_map as conservative_map
from pipeline.bslip.family.model import FamilyParams
from pipeline.bslip.family.poincare import FastMap, poincare_map, reference_map


def _random_ltp_states(rng, n, *, policy):
    """Random LTP states (x̂_rel, ŷ, Ê) with ψ between 1 and 1.8 over the paper's domain."""
    rows = []
    while len(rows) < n:
        k_hat = rng.uniform(3.0, 10.0)
        y = k_hat - rng.uniform(1.0, 1.8)
        if policy == "aperture":
            angle = rng.uniform(50.0, 75.0)
        else:
            # touch-down at a height a little above the LTP, where the rising CoM reaches it
            angle = math.degrees(math.asin(min(1.0, (y + rng.uniform(0.05, 0.4)) / k_hat)))
        x_rel = rng.uniform(-0.3, 0.3)
        gr = rng.uniform(1.0, 4.0)
        length = math.hypot(x_rel, y)
        if length >= k_hat or y <= 0:
            continue
        energy = y + gr * gr / 2 + (k_hat - length) ** 2 / 2
        rows.append((k_hat, angle, x_rel, y, gr, energy))
    return rows


@pytest.mark.parametrize("policy", ["aperture", "attack"])
def test_conservative_member_maps_like_the_conservative_solver(policy):
    rng = np.random.default_rng(18)
    n_ok = 0
    # fixed attack flies off from most random states: more of them for enough complete steps
    n = 40 if policy == "aperture" else 100
    for k_hat, angle, x_rel, y, gr, energy in _random_ltp_states(rng, n, policy=policy):
        kw = {"phi0_deg": angle} if policy == "aperture" else {"alpha0_deg": angle}
        ref = conservative_map(
            x_rel, y, k_hat=k_hat, energy_hat=energy, policy=policy, allow_flight=False, **kw
        )
        fam = poincare_map([x_rel, y, gr, 0.9], FamilyParams(k_hat), policy=policy, angle_deg=angle)
        assert fam.status == ref.status, (k_hat, angle, x_rel, y, gr)
        names = tuple(C.EVENT_NAMES[k] for k in fam.events)
        assert names == tuple(e[0] for e in ref.events)
        if ref.status == C.OK:
            n_ok += 1
            assert fam.z[0] == pytest.approx(ref.x_rel_hat, abs=1e-9)
            assert fam.z[1] == pytest.approx(ref.y_hat, abs=1e-9)
            assert fam.work_actuator == 0.0 and fam.work_damper == 0.0
            assert abs(fam.energy_end - energy) <= 1e-9 * energy
    assert n_ok >= 5


def _random_members(rng, n, policy):
    for k_hat, angle, x_rel, y, gr, _ in _random_ltp_states(rng, n, policy=policy):
        params = FamilyParams(
            k_hat,
            epsilon=rng.uniform(0.0, 0.1),
            eta=rng.uniform(-0.2, 0.2),
            c_hat=rng.uniform(0.0, 0.2),
            profile=str(rng.choice(["angle", "time"])),
            tau_hat=rng.uniform(1.5, 3.0),
        )
        memory = (
            math.radians(rng.uniform(45, 60))
            if params.profile == "angle"
            else rng.uniform(0.5, 1.5)
        )
        yield params, angle, np.array([x_rel, y, gr, memory])


@pytest.mark.parametrize("policy", ["aperture", "attack"])
def test_fast_and_reference_paths_agree_on_random_variants(policy):
    rng = np.random.default_rng(1801)
    n_ok = 0
    for params, angle, z in _random_members(rng, 30 if policy == "aperture" else 150, policy):
        fast = FastMap(params, policy, angle)(z)
        ref, _ = reference_map(z, params, policy, angle)
        assert fast.status == ref.status, (params, angle, z)
        assert fast.events == ref.events
        if fast.status == C.OK:
            n_ok += 1
            np.testing.assert_allclose(fast.z, ref.z, rtol=0, atol=1e-8)
            assert fast.work_actuator == pytest.approx(ref.work_actuator, abs=1e-8)
            assert fast.work_damper == pytest.approx(ref.work_damper, abs=1e-8)
    assert n_ok >= 5


@pytest.mark.parametrize("path", ["fast", "reference"])
def test_actuator_and_damper_work_equal_the_energy_change(path):
    rng = np.random.default_rng(1802)
    n_ok = 0
    for params, angle, z in _random_members(rng, 25, "aperture"):
        res = poincare_map(z, params, angle_deg=angle, path=path)
        if res.status != C.OK:
            continue
        n_ok += 1
        scale = abs(res.work_actuator) + abs(res.work_damper) + 1.0
        assert abs(res.energy_balance_error) <= 1e-8 * scale
    assert n_ok >= 5


def test_damper_alone_only_dissipates():
    z = np.array([0.0, 4.02, 3.21, 0.87])
    res = poincare_map(z, FamilyParams(5.3, c_hat=0.1), angle_deg=65.0)
    assert res.status == C.OK
    assert res.work_actuator == 0.0
    assert res.work_damper < 0.0
    assert res.energy_end < res.energy_start


def test_lengthening_a_compressed_leg_does_positive_work():
    z = np.array([0.0, 4.02, 3.21, 0.87])
    res = poincare_map(z, FamilyParams(5.3, epsilon=0.05), angle_deg=65.0)
    assert res.status == C.OK
    assert res.work_actuator > 0.0
    assert res.work_damper == 0.0
    assert res.energy_end > res.energy_start
