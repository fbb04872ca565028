"""The four acceptance criteria with values and thresholds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.method.criteria import (
    Criterion,
    aerial_duration,
    cop_outside_distance,
    evaluate_criteria,
    reject_reasons,
    speed_difference,
)
from pipeline.method.events import SupportPhase

THRESHOLDS = {
    "cop_margin_m": 0.0,
    "max_speed_difference": 0.05,
    "max_aerial_s": 0.0,
    "max_phase_shift_deg": 45.0,
}


def test_cop_inside_the_plate_is_zero_and_outside_is_its_distance_beyond_the_edge():
    origin = np.array([0.3, 0.0, 0.01])
    inside = np.array([[0.3 + 0.044, 0.0, 0.01 - 0.039]])
    assert cop_outside_distance(inside, origin_m=origin, size_m=(0.09, 0.08)) == 0.0
    outside = np.array([[0.3, 0.0, 0.01 + 0.047], [np.nan, np.nan, np.nan]])
    assert cop_outside_distance(outside, origin_m=origin, size_m=(0.09, 0.08)) == pytest.approx(
        0.007
    )


def test_rotated_plate_uses_its_own_axes():
    rotation = np.array(
        [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
    )  # plate x along lab -z
    cop = np.array([[0.0, 0.0, 0.044]])  # 44 mm along the plate's 90 mm length: inside
    assert (
        cop_outside_distance(cop, origin_m=np.zeros(3), size_m=(0.09, 0.08), rotation=rotation)
        == 0.0
    )
    assert cop_outside_distance(cop, origin_m=np.zeros(3), size_m=(0.09, 0.08)) == pytest.approx(
        0.004
    )


def test_speed_difference_is_relative_to_the_mean():
    assert speed_difference(0.6, 0.63) == pytest.approx(0.03 / 0.615)


def test_aerial_duration_sums_aerial_phases():
    phases = [
        SupportPhase("single", 0, 0.2, (1,)),
        SupportPhase("aerial", 0.2, 0.23, ()),
        SupportPhase("single", 0.23, 0.4, (2,)),
    ]
    assert aerial_duration(phases) == pytest.approx(0.03)


def test_each_criterion_fails_on_its_own():
    good = {
        "cop_outside_m": 0.0,
        "speed_difference_value": 0.01,
        "aerial_s": 0.0,
        "phase_shift_value_deg": 10.0,
    }
    assert reject_reasons(evaluate_criteria(**good, **THRESHOLDS)) == []
    for key, bad, name in [
        ("cop_outside_m", 0.002, "cop_outside_plate"),
        ("speed_difference_value", 0.06, "speed_difference"),
        ("aerial_s", 0.01, "aerial_phase"),
        ("phase_shift_value_deg", 50.0, "phase_shift"),
    ]:
        reasons = reject_reasons(evaluate_criteria(**{**good, key: bad}, **THRESHOLDS))
        assert len(reasons) == 1 and reasons[0].startswith(name)


def test_value_that_cannot_be_computed_does_not_pass():
    criterion = Criterion("phase_shift", math.nan, 45.0, "deg")
    assert not criterion.passed and "not computable" in criterion.reason()


def test_value_at_the_threshold_passes():
    assert Criterion("speed_difference", 0.05, 0.05, "").passed
