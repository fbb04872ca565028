"""Touch-down/take-off by threshold with hysteresis, support phases, kinematic TD cross-check."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.method.events import (
    Contact,
    check_touchdown,
    contact_count,
    plate_contacts,
    refine_edges,
    support_phases,
    toe_ground_contacts,
)


def trapezoid_force(time, td, to, peak=2.0, ramp=0.02):
    """Piecewise-linear stance force: rises over ``ramp`` from TD, falls to zero at TO."""
    up = np.clip((time - td) / ramp, 0, 1)
    down = np.clip((to - time) / ramp, 0, 1)
    return peak * np.minimum(up, down)


def test_touchdown_and_takeoff_are_interpolated_exactly_on_a_linear_ramp():
    time = np.arange(0, 0.5, 0.001)
    fz = trapezoid_force(time, 0.1003, 0.3007)
    (c,) = plate_contacts(time, fz, force_threshold_n=0.2, hysteresis_n=0.1, plate=1)
    # on the ramp (slope 100 N/s) the force reaches 0.2 N 2 ms after TD and falls to 0.1 N 1 ms before TO
    assert c.touchdown_s == pytest.approx(0.1003 + 0.002, abs=1e-12)
    assert c.takeoff_s == pytest.approx(0.3007 - 0.001, abs=1e-12)
    assert c.complete and c.plate == 1


def test_hysteresis_keeps_noise_at_the_threshold_from_splitting_a_stance():
    time = np.arange(0, 0.4, 0.001)
    rng = np.random.default_rng(2)
    fz = trapezoid_force(time, 0.1, 0.3, ramp=0.1) + rng.normal(0, 0.05, time.size)
    with_h = plate_contacts(time, fz, force_threshold_n=0.5, hysteresis_n=0.3)
    without = plate_contacts(time, fz, force_threshold_n=0.5, hysteresis_n=0.0)
    assert len(with_h) == 1
    assert len(without) > 1


def test_short_spikes_are_not_stances():
    time = np.arange(0, 0.3, 0.001)
    fz = trapezoid_force(time, 0.1, 0.2)
    fz[20:23] = 5.0
    contacts = plate_contacts(
        time, fz, force_threshold_n=0.2, hysteresis_n=0.05, min_contact_s=0.01
    )
    assert len(contacts) == 1 and contacts[0].touchdown_s > 0.1


def test_contact_open_at_the_record_edges_has_nan_events():
    time = np.arange(0, 0.2, 0.001)
    (c,) = plate_contacts(time, np.full(time.size, 3.0), force_threshold_n=0.2, hysteresis_n=0.05)
    assert math.isnan(c.touchdown_s) and math.isnan(c.takeoff_s) and not c.complete


def test_support_phases_of_grounded_running_and_of_running():
    grounded = [Contact(1, 0.0, 0.3, 0, 0), Contact(2, 0.25, 0.55, 0, 0)]
    phases = support_phases(grounded, start_s=0.0, end_s=0.55)
    assert [(p.kind, p.plates) for p in phases] == [
        ("single", (1,)),
        ("double", (1, 2)),
        ("single", (2,)),
    ]
    assert phases[1].duration_s == pytest.approx(0.05)
    running = [Contact(1, 0.0, 0.2, 0, 0), Contact(2, 0.26, 0.46, 0, 0)]
    phases = support_phases(running, start_s=0.0, end_s=0.46)
    assert [p.kind for p in phases] == ["single", "aerial", "single"]
    assert phases[1].duration_s == pytest.approx(0.06)


def test_contact_count_per_sample():
    time = np.linspace(0, 1, 11)
    count = contact_count(time, [Contact(1, 0.0, 0.55, 0, 0), Contact(2, 0.45, 1.0, 0, 0)])
    assert count.tolist() == [1, 1, 1, 1, 1, 2, 1, 1, 1, 1, 1]


def toe_height(time, td, to, clearance=0.02):
    """Toe at rest height 0.004 m in [td, to], lifted by a parabola outside."""
    height = np.full(time.size, 0.004)
    swing = (time < td) | (time > to)
    distance = np.where(time < td, td - time, time - to)
    height[swing] += clearance * np.minimum(distance[swing] / 0.05, 1.0) ** 2
    return height


def test_kinematic_toe_contact_is_found_from_its_height():
    time = np.arange(0, 0.5, 0.001)
    (c,) = toe_ground_contacts(time, toe_height(time, 0.1, 0.3), toe_contact_height_m=0.002)
    # 0.02 * (d / 0.05)**2 = 0.002  ->  d = 0.05 * sqrt(0.1)
    assert c.touchdown_s == pytest.approx(0.1 - 0.05 * math.sqrt(0.1), abs=2e-4)
    assert c.takeoff_s == pytest.approx(0.3 + 0.05 * math.sqrt(0.1), abs=2e-4)


def test_force_touchdown_agreeing_with_the_toe_passes_and_a_late_one_warns():
    time = np.arange(0, 0.5, 0.001)
    height = toe_height(time, 0.1, 0.3)
    kinematic_td = 0.1 - 0.05 * math.sqrt(0.1)
    good = Contact(1, kinematic_td + 0.002, 0.3, 0, 0)
    check = check_touchdown(good, time, height, toe_contact_height_m=0.002, td_tolerance_s=0.005)
    assert check.within_tolerance and check.warning() is None
    late = Contact(1, kinematic_td + 0.012, 0.3, 0, 0)
    check = check_touchdown(late, time, height, toe_contact_height_m=0.002, td_tolerance_s=0.005)
    assert not check.within_tolerance
    assert "plate 1" in check.warning() and "ms" in check.warning()


@settings(max_examples=30, deadline=None)
@given(shift=st.floats(-50.0, 50.0), td=st.floats(0.05, 0.15), duration=st.floats(0.08, 0.2))
def test_event_times_shift_with_the_time_base(shift, td, duration):
    time = np.arange(0, 0.5, 0.001)
    fz = trapezoid_force(time, td, td + duration)
    (a,) = plate_contacts(time, fz, force_threshold_n=0.2, hysteresis_n=0.05)
    (b,) = plate_contacts(time + shift, fz, force_threshold_n=0.2, hysteresis_n=0.05)
    assert b.touchdown_s - shift == pytest.approx(a.touchdown_s, abs=1e-9)
    assert b.takeoff_s - shift == pytest.approx(a.takeoff_s, abs=1e-9)


def test_linear_ramp_edges_recover_the_true_touchdown_and_takeoff_under_noise():
    # A spring-like stance: force rises linearly from zero at TD and returns to zero at TO.
    rng = np.random.default_rng(3)
    time = np.arange(0.0, 0.3, 0.001)
    true_td, true_to = 0.0504, 0.2207
    force = np.clip(np.minimum(35.0 * (time - true_td), 35.0 * (true_to - time)), 0.0, 2.5)
    noisy = force + rng.normal(0.0, 0.002, time.size)
    contact = plate_contacts(time, noisy, force_threshold_n=0.03, hysteresis_n=0.01)[0]
    # the threshold alone is late at TD and early at TO by about threshold / slope
    assert contact.touchdown_s - true_td > 0.0005 and true_to - contact.takeoff_s > 0.0003
    refined = refine_edges(time, noisy, contact, ramp_upper_n=0.3)
    assert refined.touchdown_s == pytest.approx(true_td, abs=1e-4)
    assert refined.takeoff_s == pytest.approx(true_to, abs=1e-4)


def test_linear_ramp_keeps_the_threshold_time_when_the_ramp_is_too_short():
    time = np.arange(0.0, 0.05, 0.001)
    force = np.where((time > 0.01) & (time < 0.04), 2.0, 0.0)  # a step: no ramp samples
    contact = plate_contacts(time, force, force_threshold_n=0.03, hysteresis_n=0.01)[0]
    refined = refine_edges(time, force, contact, ramp_upper_n=0.3)
    assert (refined.touchdown_s, refined.takeoff_s) == (contact.touchdown_s, contact.takeoff_s)


def test_toe_contact_against_the_standing_height_survives_a_noise_outlier():
    # The synthetic trial S2013_T004: one low noise sample set the "lowest height",
    # the standing toe sat above lowest + 1 mm half the time, its contact broke into
    # pieces shorter than min_contact_s and the next off-plate touch-down was lost (the
    # CoM integration window then ran 40 ms into an unmeasured contact).
    from pipeline.method.events import toe_ground_contacts

    rng = np.random.default_rng(4)
    time = np.arange(400) / 1000.0
    on_ground = (time >= 0.10) & (time < 0.25)
    height = np.where(on_ground, 0.0, 0.01) + rng.normal(0.0, 0.0003, time.size)
    height[150] = -0.0012  # the outlier
    kwargs = {"toe_contact_height_m": 0.001, "min_contact_s": 0.01}
    robust = toe_ground_contacts(
        time, height, ground_height_m=float(np.median(height[on_ground])), **kwargs
    )
    assert len(robust) == 1
    assert robust[0].touchdown_s == pytest.approx(0.10, abs=0.002)
    assert robust[0].takeoff_s == pytest.approx(0.25, abs=0.002)
    fragile = toe_ground_contacts(time, height, **kwargs)  # the lowest-height fallback
    assert not (
        len(fragile) == 1 and abs(fragile[0].touchdown_s - 0.10) < 0.002
        and abs(fragile[0].takeoff_s - 0.25) < 0.002
    )  # fmt: skip
