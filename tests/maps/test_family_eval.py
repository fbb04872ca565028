"""The BSLIP-family scan evaluator: contract, agreement with the balanced fixed point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.bslip.family.fixed_point import balanced_fixed_point
from pipeline.bslip.family.model import FamilyParams
from pipeline.maps.family_eval import VARIABLES, VERSION, evaluate_chunk

POINTS = np.array(
    [
        [5.3, math.radians(65.0), 10.0],  # an orbit
        [2.0, math.radians(45.0), 1.5],  # no conservative orbit
        [6.5, math.radians(62.0), 9.0],  # an orbit
    ]
)


def test_evaluator_returns_its_variables_and_agrees_with_the_balanced_fixed_point():
    out = evaluate_chunk(POINTS, policy="aperture", options={"epsilon": 0.07})
    assert isinstance(VERSION, str) and VERSION
    assert set(VARIABLES) <= set(out)
    for name, values in out.items():
        assert values.shape == (3,), name
    assert list(out["exists"]) == [True, False, True]
    assert out["status"][1] == "no_conservative_seed"
    fp = balanced_fixed_point(FamilyParams(5.3, epsilon=0.07), angle_deg=65.0, energy_hat=10.0)
    assert out["c_hat"][0] == pytest.approx(fp.params.c_hat, abs=1e-8)
    assert out["y_hat"][0] == pytest.approx(fp.z[1], abs=1e-8)
    assert out["stability"][0] == fp.stability
    assert out["conservative_exists"][0] and not out["conservative_exists"][1]


def test_evaluator_is_deterministic_and_epsilon_zero_needs_no_damping():
    a = evaluate_chunk(POINTS[:1], policy="aperture", options={"epsilon": 0.0})
    b = evaluate_chunk(POINTS[:1], policy="aperture", options={"epsilon": 0.0})
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
    assert abs(a["c_hat"][0]) < 1e-9
