"""Rules of the experiment: settings round trip, validation, foothold heights."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.perturb.rules import (
    RULE_KEYS,
    Rules,
    foothold_heights,
    height_label,
    perturbation_height,
    rules_from_settings,
)
from pipeline.settings import default_settings


def test_every_rule_is_a_documented_setting_and_the_defaults_agree():
    section = default_settings()["perturb"]
    assert set(RULE_KEYS) <= set(section)
    assert rules_from_settings(section) == Rules()


def test_settings_schema_rejects_an_unknown_rule_value():
    with pytest.raises(DataError, match=r"perturb\.step_rule"):
        default_settings().with_overrides({"perturb": {"step_rule": "footfalls"}})


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("unloading_touchdown", "bounce"),
        ("leading_leg_unloads", "stay"),
        ("swing_foot_below_ground", "lift"),
        ("height_reference", "body_height"),
        ("allow_flight", "yes"),
        ("displaced_footholds", -1),
        ("first_displaced_foothold", 0),
        ("max_steps", 2.5),
    ],
)
def test_bad_rule_values_name_the_rule(field, value):
    with pytest.raises(DataError, match=field):
        Rules(**{field: value})


def test_hole_and_bump_heights():
    np.testing.assert_array_equal(foothold_heights(0.5, "down-up", Rules()), [-0.5])
    np.testing.assert_array_equal(foothold_heights(0.5, "up-down", Rules()), [0.5])
    lasting = foothold_heights(
        0.2, "down-up", Rules(first_displaced_foothold=3, displaced_footholds=4)
    )
    np.testing.assert_array_equal(lasting, [0.0, 0.0, -0.2, -0.2, -0.2, -0.2])
    assert len(foothold_heights(0.2, "down-up", Rules(displaced_footholds=0))) == 0


def test_codes_follow_the_option_order():
    assert Rules().codes() == (1, 1, 0, 0, 0)
    assert Rules(step_rule="ltp", allow_flight=False, unloading_touchdown="ignore",
                 leading_leg_unloads="swing", swing_foot_below_ground="wait").codes() == (0, 0, 1, 1, 1)  # fmt: skip


@pytest.mark.parametrize("k_hat", [2.0, 5.3, 10.0])
def test_height_reference_scales_the_level_change_by_the_leg_or_not(k_hat):
    assert perturbation_height(0.1, k_hat, Rules()) == pytest.approx(0.1 * k_hat)
    assert perturbation_height(0.1, k_hat, Rules(height_reference="length_unit")) == 0.1
    assert height_label(0.1, "length_unit") == "0.1 L" and height_label(0.05) == "0.05·l̂0"
