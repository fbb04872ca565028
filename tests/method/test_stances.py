"""Stances and legs: the leg on each plate, the stance samples, the on-plate window, touch-down angles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.method.events import Contact
from pipeline.method.stances import (
    complete_contact,
    index_window,
    infer_leg,
    on_plate_window,
    stance_samples,
    touchdown_angles,
)

TIME = np.linspace(0.0, 1.0, 101)


def _still(point, n=TIME.size):
    return np.tile(np.asarray(point, dtype=float), (n, 1))


def _toes():
    # left toe under the CoP at x = 0.10 m, right toe 0.12 m ahead of it
    return {"left": _still([0.10, 0.0, 0.01]), "right": _still([0.22, 0.0, -0.01])}


def test_the_inferred_leg_is_the_toe_nearest_the_cop_at_mid_contact():
    contact = Contact(1, 0.2, 0.6, 20, 60)
    cop = _still([0.105, 0.0, 0.0])
    assert infer_leg(contact, TIME, cop, _toes(), declared_leg="infer", plate=1) == "left"


def test_a_declared_leg_whose_toe_is_not_on_the_plate_is_refused_naming_the_plate():
    contact = Contact(2, 0.2, 0.6, 20, 60)
    cop = _still([0.105, 0.0, 0.0])
    with pytest.raises(DataError) as error:
        infer_leg(contact, TIME, cop, _toes(), declared_leg="right", plate=2, source="t.json")
    assert error.value.where == "plate 2, key 'leg'" and "swapped" in error.value.problem


def test_the_longest_complete_contact_is_the_stance():
    short, long, open_end = (
        Contact(1, 0.1, 0.15, 10, 15),
        Contact(1, 0.3, 0.6, 30, 60),
        Contact(1, 0.8, math.nan, 80, 100),
    )
    assert complete_contact([short, long, open_end], plate=1, source="t") is long
    with pytest.raises(DataError, match="no complete stance"):
        complete_contact([open_end], plate=1, source="t")


def test_stance_samples_bracket_touchdown_and_takeoff_between_samples():
    mask = stance_samples(Contact(1, 0.205, 0.595, 21, 59), TIME)
    # the sample at or before TD (0.20 s) to the one at or after TO (0.60 s)
    assert np.flatnonzero(mask)[[0, -1]].tolist() == [20, 60]
    assert index_window(TIME, 0.205, 0.595) == (21, 59)


def test_the_on_plate_window_ends_where_an_off_plate_contact_begins():
    first, second = Contact(1, 0.20, 0.50, 20, 50), Contact(2, 0.40, 0.80, 40, 80)
    before = Contact(0, 0.00, 0.25, 0, 25)  # the second leg's previous step, off the plates
    after = Contact(0, 0.70, 0.95, 70, 95)  # the first leg's next step
    start, end, off = on_plate_window(
        first,
        second,
        second_leg_contacts=[before, Contact(0, 0.41, 0.79, 41, 79)],
        first_leg_contacts=[Contact(0, 0.2, 0.5, 20, 50), after],
        td_tolerance_s=0.01,
    )
    assert (start, end) == (0.25, 0.70)
    assert [c.plate for c in off] == [-1, -2]


def test_touchdown_angles_of_a_symmetric_stance_are_the_analytic_ones():
    # CoM 1 m above the midpoint of two feet 1 m apart: each leg at 45 deg, 90 deg between them
    com = _still([0.0, 1.0, 0.0])
    old_foot, new_foot = _still([-1.0, 0.0, 0.0]), _still([1.0, 0.0, 0.0])
    angles = touchdown_angles(
        TIME,
        0.5,
        com=com,
        foot_stance=old_foot,
        foot_swing=new_foot,
        hip_centre=com,
        hip_swing=com,
        toe_stance=old_foot,
        toe_swing=new_foot,
        pre_td_window_s=0.2,
        plateau_tolerance_rad=math.radians(2.0),
    )
    assert math.degrees(angles.alpha0) == pytest.approx(45.0)
    assert math.degrees(angles.phi0) == pytest.approx(90.0)
    assert math.degrees(angles.phi_leg0) == pytest.approx(90.0)
    assert math.degrees(angles.alpha_leg0) == pytest.approx(45.0)
