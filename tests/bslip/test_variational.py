"""Exact DP from the variational equations and saltation matrices (pipeline/bslip/variational.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.bslip import fixed_point, poincare_map
from pipeline.bslip.fixed_point import linearized_map
from pipeline.bslip.variational import (
    NOT_DIFFERENTIABLE,
    exact_jacobian,
    section_map_3d_jacobian,
)

TIGHT = {"rtol": 1e-13, "atol": 1e-14}


def _policy(code, angle_deg):
    return {"phi0_deg": angle_deg} if code == 0 else {"policy": "attack", "alpha0_deg": angle_deg}


def _random_states(n, seed):
    """Random LTP states over the paper's domain where the map succeeds (flight allowed)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        k = rng.uniform(2.0, 10.0)
        e = rng.uniform(1.5, 15.0)
        code = int(rng.integers(0, 2))
        ang = rng.uniform(45.0, 80.0) if code == 0 else rng.uniform(25.0, 70.0)
        y = rng.uniform(max(0.1, k - 3.0), k - 0.2)
        xr = rng.uniform(-0.3, 0.3)
        m = poincare_map(xr, y, k_hat=k, energy_hat=e, allow_flight=True, **_policy(code, ang))
        if m.status == "ok":
            out.append((k, e, code, ang, xr, y, m.events))
    return out


def _fd(point, step, **options):
    k, e, code, ang, xr, y = point[:6]
    return linearized_map(
        xr, y, k_hat=k, energy_hat=e, policy_code=code, angle=math.radians(ang), step=step,
        **options,
    )  # fmt: skip


def test_exact_dp_agrees_with_central_differences_on_random_states_including_flight():
    states = _random_states(40, seed=7)
    kinds = {ev[0] if isinstance(ev, tuple) else ev for s in states for ev in s[6]}
    assert "liftoff" in str(kinds) and "flight_touchdown" in str(kinds)
    compared = 0
    for point in states:
        k, e, code, ang, xr, y = point[:6]
        st, J, _ = exact_jacobian(xr, y, k_hat=k, energy_hat=e, policy_code=code, angle=math.radians(ang))  # fmt: skip
        st_fd, J_fd = _fd(point, 1e-5, **TIGHT)
        st_fd2, J_fd2 = _fd(point, 3e-6, **TIGHT)
        if st_fd != 0 or st_fd2 != 0:
            continue  # a perturbed step changed its event sequence: no derivative to compare
        scale = max(1.0, float(np.abs(J_fd).max()))
        if np.abs(J_fd - J_fd2).max() > 1e-7 * scale:
            continue  # finite differences themselves unconverged (map kinked nearby)
        assert st == 0
        assert np.abs(J - J_fd).max() <= 1e-6 * scale, point
        compared += 1
    assert compared >= 30


@pytest.mark.parametrize(
    "k, energy, code, angle",
    [(5.3, 10.0, 0, 65.0), (5.3, 10.0, 1, 49.85), (7.0, 9.0, 0, 55.0)],
)
def test_finite_differences_converge_to_the_exact_dp_at_second_order(k, energy, code, angle):
    fp = fixed_point(k, energy_hat=energy, **_policy(code, angle))
    assert fp.ok
    st, J, _ = exact_jacobian(fp.x_rel_hat, fp.y_hat, k_hat=k, energy_hat=energy, policy_code=code, angle=math.radians(angle), **TIGHT)  # fmt: skip
    assert st == 0
    point = (k, energy, code, angle, fp.x_rel_hat, fp.y_hat)
    errors = []
    for h in (1e-3, 1e-4):
        st_fd, J_fd = _fd(point, h, **TIGHT)
        assert st_fd == 0
        errors.append(np.abs(J_fd - J).max())
    # central differences: error ~ h^2, so a tenth of the step gives ~1/100 of the error
    assert 30.0 < errors[0] / errors[1] < 300.0


def test_exact_dp_does_not_depend_on_the_variational_tolerance_beyond_its_digits():
    fp = fixed_point(5.3, energy_hat=10.0, policy="attack", alpha0_deg=49.85)
    args = dict(k_hat=5.3, energy_hat=10.0, policy_code=1, angle=math.radians(49.85), **TIGHT)
    _, J_loose, _ = exact_jacobian(fp.x_rel_hat, fp.y_hat, tol=1e-10, **args)
    _, J_tight, _ = exact_jacobian(fp.x_rel_hat, fp.y_hat, tol=1e-13, **args)
    assert np.abs(J_loose - J_tight).max() <= 1e-8 * np.abs(J_tight).max()


def _energy_gradient(s, k):
    """∂Ê/∂(x, y, x', y', x_A) in single support on the foot x_A (flat ground)."""
    x, y, u, v, xa = s
    dx = x - xa
    length = math.hypot(dx, y)
    psi = k - length
    return np.array([-psi * dx / length, 1.0 - psi * y / length, u, v, psi * dx / length])


def test_end_sensitivity_stays_on_the_energy_surface_through_every_saltation():
    # each reset (touch-down foot placement, take-off relabelling, lift-off, flight TD)
    # must map tangent vectors of the energy surface to tangent vectors
    for point in _random_states(15, seed=3):
        k, e, code, ang, xr, y = point[:6]
        st, _, S = exact_jacobian(xr, y, k_hat=k, energy_hat=e, policy_code=code, angle=math.radians(ang))  # fmt: skip
        if st != 0:
            continue
        m = poincare_map(xr, y, k_hat=k, energy_hat=e, allow_flight=True, **_policy(code, ang))
        # the end state: LTP at (x_rel', y') relative to the stance foot, speed from energy
        gr = math.sqrt(2.0 * (e - m.y_hat - 0.5 * (k - math.hypot(m.x_rel_hat, m.y_hat)) ** 2))
        grad = _energy_gradient((m.x_rel_hat, m.y_hat, gr, 0.0, 0.0), k)
        rows = S[[0, 1, 2, 3, 4], :]
        assert np.abs(grad @ rows).max() <= 1e-9 * max(1.0, np.abs(S).max())


@pytest.mark.parametrize(
    "k, energy, code, angle",
    [(5.3, 10.0, 0, 65.0), (5.3, 10.0, 1, 49.85), (3.0, 4.0, 0, 70.0)],
)
def test_section_map_with_free_speed_has_eigenvalue_one_and_the_2d_eigenvalues(k, energy, code, angle):  # fmt: skip
    fp = fixed_point(k, energy_hat=energy, **_policy(code, angle))
    if not fp.ok:
        pytest.skip(f"no fixed point: {fp.status}")
    a = math.radians(angle)
    _, J, _ = exact_jacobian(fp.x_rel_hat, fp.y_hat, k_hat=k, energy_hat=energy, policy_code=code, angle=a)  # fmt: skip
    st, J3 = section_map_3d_jacobian(fp.x_rel_hat, fp.y_hat, k_hat=k, energy_hat=energy, policy_code=code, angle=a)  # fmt: skip
    assert st == 0
    lam3 = np.linalg.eigvals(J3)
    one = lam3[np.argmin(np.abs(lam3 - 1.0))]
    assert abs(one - 1.0) <= 1e-8
    # trace and determinant relations: tr J3 = 1 + tr J, det J3 = det J
    assert abs(np.trace(J3) - 1.0 - np.trace(J)) <= 1e-8 * max(1.0, abs(np.trace(J)))
    assert abs(np.linalg.det(J3) - np.linalg.det(J)) <= 1e-8 * max(1.0, abs(np.linalg.det(J)))


def test_map_failure_is_a_status_not_an_exception():
    # stance leg longer than the rest length: inadmissible start
    st, J, _ = exact_jacobian(0.0, 6.0, k_hat=5.0, energy_hat=10.0, policy_code=0, angle=math.radians(65))  # fmt: skip
    assert st == 10 and np.isnan(J).all()
    assert NOT_DIFFERENTIABLE < 0


def test_exact_dp_resolves_a_node_that_finite_differences_at_1e5_misclassify():
    # a strongly unstable fixed-attack orbit (|lambda| ~ 88): the default 1e-5 central
    # differences are off by ~10 % and push the small eigenvalue (~ -0.55) below -1
    from pipeline.bslip.fixed_point import classify_stability, eigenvalues_2x2

    k, e, alpha0 = 2.3478260869565215, 12.06521739130435, 32.81848774614303
    fp = fixed_point(k, energy_hat=e, policy="attack", alpha0_deg=alpha0)
    assert fp.ok and fp.stability == "saddle"
    args = dict(k_hat=k, energy_hat=e, policy_code=1, angle=math.radians(alpha0), **TIGHT)
    _, J, _ = exact_jacobian(fp.x_rel_hat, fp.y_hat, **args)
    errors = []
    for h in (1e-5, 1e-6, 1e-7):
        st, J_fd = linearized_map(fp.x_rel_hat, fp.y_hat, step=h, **args)
        assert st == 0
        errors.append(np.abs(J_fd - J).max() / np.abs(J).max())
        if h == 1e-5:
            assert classify_stability(eigenvalues_2x2(J_fd)) == "unstable_node"
    assert errors[0] > 30 * errors[1] > 900 * errors[2]  # second order towards the exact DP
    assert classify_stability(eigenvalues_2x2(J)) == "saddle"
