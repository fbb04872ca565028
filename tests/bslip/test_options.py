"""The solver-options object: one field per ``[solver]`` key, overrides, and its use by the solver."""

from __future__ import annotations

import dataclasses

import pytest

from pipeline.bslip.fixed_point import fixed_point
from pipeline.bslip.options import GROUPS, SolverOptions
from pipeline.errors import DataError
from pipeline.settings import default_settings


def test_fields_are_exactly_the_solver_settings_keys():
    assert set(SolverOptions.keys()) == set(default_settings()["solver"])
    assert SolverOptions.default().to_dict() == dict(default_settings()["solver"])


def test_groups_partition_the_keys_in_field_order():
    by_group = [key for group in GROUPS for key in SolverOptions.keys(group)]
    assert by_group == list(SolverOptions.keys())
    assert SolverOptions.keys("step") == (
        "max_step_time",
        "max_step_size",
        "max_integrator_steps",
        "max_events",
    )
    with pytest.raises(DataError):
        SolverOptions.keys("no_such_group")


def test_from_settings_reads_an_overridden_value():
    settings = default_settings().with_overrides({"solver": {"min_psi": 1.2}}, source="test")
    assert SolverOptions.from_settings(settings).min_psi == 1.2


def test_overrides_replace_given_values_and_keep_the_rest():
    base = SolverOptions.default()
    changed = base.with_overrides(seed_count=4, min_psi=None)
    assert changed.seed_count == 4 and changed.min_psi == base.min_psi
    assert base.with_overrides(seed_count=None) is base
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.seed_count = 3  # type: ignore[misc]


def test_integrator_tolerances_follow_the_path():
    options = SolverOptions.default()
    assert options.integrator_tolerances("fast") == (options.fast_rtol, options.fast_atol)
    assert options.integrator_tolerances("reference") == (
        options.reference_rtol,
        options.reference_atol,
    )


def test_fixed_point_with_an_options_object_equals_the_keywords():
    # the paper's one-sided differences change DP, so the options must reach the search
    # (finite-difference derivatives: the default exact DP has no scheme)
    fd = {"derivatives": "finite_difference"}
    options = SolverOptions.default().with_overrides(jacobian_scheme="forward", jacobian_step=1e-4)
    by_object = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, options=options, **fd)
    by_keywords = fixed_point(
        5.3, energy_hat=10.0, phi0_deg=65.0, jacobian_scheme="forward", jacobian_step=1e-4, **fd
    )
    default = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, **fd)
    assert by_object == by_keywords
    assert by_object.jacobian_scheme == "forward" and by_object.jacobian != default.jacobian
    # a keyword overrides the object's field
    again = fixed_point(
        5.3, energy_hat=10.0, phi0_deg=65.0, options=options, jacobian_scheme="central",
        jacobian_step=1e-5, **fd,
    )  # fmt: skip
    assert again == default


def test_path_keywords_set_and_read_the_chosen_paths_fields():
    base = SolverOptions.default()
    fast = base.with_integrator("fast", rtol=1e-9, max_steps=500)
    assert (fast.fast_rtol, fast.fast_atol, fast.max_integrator_steps) == (
        1e-9,
        base.fast_atol,
        500,
    )
    assert fast.reference_rtol == base.reference_rtol
    reference = base.with_integrator("reference", rtol=1e-8, max_steps=500)
    assert reference.reference_rtol == 1e-8
    assert reference.max_integrator_steps == base.max_integrator_steps  # scipy has no step budget
    keywords = fast.map_keywords("fast")
    assert (keywords["rtol"], keywords["max_steps"]) == (1e-9, 500)
    assert reference.map_keywords("reference")["rtol"] == 1e-8
