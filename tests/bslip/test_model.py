"""Closed-form model pieces: admissible LTP heights, seeds, energy, GR, leg angles."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.bslip.model import (
    acute_angle_deg,
    leg_angle,
    ltp_height_bounds,
    ltp_speed,
    paper_seeds,
    total_energy,
)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(k=st.floats(2.0, 10.0), e=st.floats(1.5, 15.0), u=st.floats(0.001, 0.999))
def test_heights_inside_bounds_satisfy_conditions_one_and_two(k, e, u):
    bounds = ltp_height_bounds(k, e)
    if bounds is None:
        # no height can have psi > 1 and positive kinetic energy
        ys = np.linspace(1e-6, k - 1.0, 2001)
        assert np.all(e - ys - (k - ys) ** 2 / 2 <= 1e-12)
        return
    lo, hi = bounds
    y = lo + u * (hi - lo)
    psi = k - y
    assert psi > 1.0
    assert e - y - psi**2 / 2 > 0.0
    assert y > 0.0


@settings(max_examples=100, deadline=None, derandomize=True)
@given(k=st.floats(2.0, 10.0), e=st.floats(1.5, 15.0))
def test_heights_just_outside_bounds_violate_a_condition(k, e):
    bounds = ltp_height_bounds(k, e)
    if bounds is None:
        return
    lo, hi = bounds
    # above the upper bound: psi <= 1 (condition I fails)
    assert k - (hi + 1e-9) < 1.0
    # below the lower bound (if it is the kinetic-energy bound): negative kinetic energy
    if lo > 0.0:
        y = lo - 1e-7
        assert e - y - (k - y) ** 2 / 2 < 0.0


def test_bounds_analytic_example():
    # k = 5.3, E = 10: 2E - 2k + 1 = 10.4
    lo, hi = ltp_height_bounds(5.3, 10.0)
    assert math.isclose(lo, 4.3 - math.sqrt(10.4), rel_tol=1e-15)
    assert hi == 4.3
    assert ltp_height_bounds(5.0, 4.5) is None  # 2E - 2k + 1 = 0


def test_paper_seeds_follow_the_power_law_spacing():
    k, e = 6.0, 9.0
    seeds = paper_seeds(k, e)
    lo, _ = ltp_height_bounds(k, e)
    ub = k - 1.05
    assert math.isclose(seeds[0], ub) and math.isclose(seeds[-1], lo)
    steps = -np.diff(seeds)
    np.testing.assert_allclose(steps[1:] / steps[:-1], 1.3, rtol=1e-12)  # geometric spacing
    assert len(paper_seeds(10.0, 8.0)) == 0


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    k=st.floats(2.0, 10.0), e=st.floats(1.5, 15.0), u=st.floats(0.0, 1.0), x=st.floats(-0.5, 0.5)
)
def test_gr_never_exceeds_sqrt_two_energy_and_closes_the_energy(k, e, u, x):
    bounds = ltp_height_bounds(k, e)
    if bounds is None:
        return
    y = bounds[0] + u * (bounds[1] - bounds[0])
    gr = ltp_speed(x, y, e, k)
    if math.isnan(gr):
        return
    assert gr <= math.sqrt(2 * e)
    assert math.isclose(float(total_energy([x, y, gr, 0.0], [[0.0, 0.0]], k)), e, rel_tol=1e-12)


def test_leg_angle_convention():
    assert math.isclose(float(leg_angle(0.0, 3.0, 0.0)), math.pi / 2)
    # foot behind the CoM (x_rel > 0): angle above 90 degrees
    assert float(leg_angle(1.0, 3.0, 0.0)) > math.pi / 2
    # foot ahead: below 90 degrees; 45 degrees for x_rel = -y
    assert math.isclose(float(leg_angle(-2.0, 2.0, 0.0)), math.pi / 4)
    assert math.isclose(acute_angle_deg(math.radians(120.0)), 60.0)
    assert math.isclose(acute_angle_deg(math.radians(50.0)), 50.0)


def test_energy_counts_only_legs_in_contact():
    s = [0.0, 4.0, 1.0, 0.5]
    feet = [[0.0, 0.0], [3.0, 0.0]]
    both = float(total_energy(s, feet, 5.3))
    one = float(total_energy(s, feet, 5.3, contact=[True, False]))
    assert math.isclose(both - one, (5.3 - 5.0) ** 2 / 2)
