"""The admissible LTP states at x̂_rel = 0: analytic bounds against the conditions themselves."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.scan.admissible import admissible_ltp, evaluate_chunk


def conditions_hold(k_hat, energy_hat, y_hat):
    """The paper's conditions (section 2.3.2) evaluated directly at a height."""
    psi = k_hat - y_hat
    kinetic = energy_hat - y_hat - 0.5 * psi**2
    return (psi > 1) & (kinetic > 0) & (y_hat > 0)


@given(k_hat=st.floats(1.2, 12), energy_hat=st.floats(0.5, 20))
@settings(max_examples=200, deadline=None)
def test_bounds_match_a_brute_force_search_of_the_conditions(k_hat, energy_hat):
    out = {name: values[0] for name, values in admissible_ltp([k_hat], [energy_hat]).items()}
    heights = np.linspace(-1, k_hat + 1, 20001)
    ok = conditions_hold(k_hat, energy_hat, heights)
    assert bool(out["admissible"]) == bool(ok.any()) or abs(2 * energy_hat - 2 * k_hat + 1) < 1e-3
    if out["admissible"] and ok.any():
        spacing = 1.01 * (heights[1] - heights[0])
        assert abs(heights[ok].min() - out["y_hat_min"]) <= spacing
        assert abs(heights[ok].max() - out["y_hat_max"]) <= spacing
        inside = np.linspace(out["y_hat_min"], out["y_hat_max"], 101)[1:-1]
        assert conditions_hold(k_hat, energy_hat, inside).all()


@given(k_hat=st.floats(1.2, 12), energy_hat=st.floats(0.5, 20))
@settings(max_examples=200, deadline=None)
def test_speeds_and_compressions_at_the_bounds(k_hat, energy_hat):
    out = {name: values[0] for name, values in admissible_ltp([k_hat], [energy_hat]).items()}
    if not out["admissible"]:
        assert 2 * energy_hat - 2 * k_hat + 1 <= 0 and np.isnan(out["gr_max"])
        assert out["status"] == "no_kinetic_energy"
        return
    discriminant = 2 * energy_hat - 2 * k_hat + 1
    assert out["psi_min"] == 1.0 and np.isclose(out["psi_max"], k_hat - out["y_hat_min"])
    # GR is largest as psi -> 1 (the highest state): GR^2 = D there.
    np.testing.assert_allclose(out["gr_max"] ** 2, discriminant, rtol=1e-12, atol=1e-12)
    assert out["gr_min"] <= out["gr_max"] < np.sqrt(2 * energy_hat)
    if (
        k_hat - 1 - np.sqrt(discriminant) > 0
    ):  # kinetic-energy bound active: the lowest state stands still
        assert out["gr_min"] < 1e-6
    else:  # ground bound active
        np.testing.assert_allclose(out["gr_min"], np.sqrt(2 * energy_hat - k_hat**2), rtol=1e-9)


def test_statuses_name_the_failed_condition():
    out = admissible_ltp([4.0, 0.8, 4.0], [5.0, 5.0, 3.4])
    assert out["status"].tolist() == ["admissible", "below_ground", "no_kinetic_energy"]
    assert out["admissible"].tolist() == [True, False, False]


def test_evaluator_ignores_the_angle_and_follows_the_contract():
    points = np.array([[4.0, 0.8, 5.0], [4.0, 1.3, 5.0], [10.0, 1.0, 1.5]])
    out = evaluate_chunk(points, policy="attack", options={})
    assert set(out) >= {"admissible", "status", "y_hat_min", "gr_max"}
    assert all(v.shape == (3,) for v in out.values())
    assert out["y_hat_min"][0] == out["y_hat_min"][1] and not out["admissible"][2]
