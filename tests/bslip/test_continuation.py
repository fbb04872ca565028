"""Pseudo-arclength continuation and event location (pipeline/bslip/continuation.py).

Every located event is checked against independent fixed-point searches just either side of
it: the searches, not the continuation, decide what is on each side.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.bslip import fixed_point, fixed_points, poincare_map
from pipeline.bslip.continuation import continue_branch

E_SLICE = 9.717391304347826
TWO_ROOTS = (2.3478260869565215, 73.91304347826087, 2.0869565217391304)  # k, phi0, E


def _event(branch, kind):
    found = [e for e in branch.events if e.kind == kind]
    assert found, (branch.end, [(e.kind, e.value) for e in branch.events])
    return found[0]


def test_every_branch_point_is_a_fixed_point_on_the_reference_path():
    fp = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0)
    branch = continue_branch(
        5.3, energy_hat=10.0, phi0_deg=65.0, parameter="angle", start=(fp.x_rel_hat, fp.y_hat),
        bounds=(45.0, 80.0), direction=-1,
    )  # fmt: skip
    assert len(branch.points) >= 5
    values = branch.values()
    assert np.all(np.diff(values) < 0)  # no fold here: phi0 decreases monotonically
    for p in branch.points[:: max(1, len(branch.points) // 4)]:
        nxt = poincare_map(
            p.x_rel_hat, p.y_hat, k_hat=5.3, energy_hat=10.0, phi0_deg=p.value, path="reference"
        )
        assert nxt.grounded_running
        assert max(abs(nxt.x_rel_hat - p.x_rel_hat), abs(nxt.y_hat - p.y_hat)) < 1e-8


def test_touchdown_at_the_apex_ends_the_branch_where_the_searches_stop_finding_it():
    fp = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0)
    branch = continue_branch(
        5.3, energy_hat=10.0, phi0_deg=65.0, parameter="angle", start=(fp.x_rel_hat, fp.y_hat),
        bounds=(45.0, 80.0), direction=-1,
    )  # fmt: skip
    assert branch.end == "touchdown_apex"
    ev = _event(branch, "touchdown_apex")
    assert abs(ev.test_value) < 1e-6  # the CoM's vertical speed at touch-down
    inside = fixed_point(5.3, energy_hat=10.0, phi0_deg=ev.value + 2e-4)
    outside = fixed_point(5.3, energy_hat=10.0, phi0_deg=ev.value - 2e-4)
    assert inside.ok and abs(inside.y_hat - ev.y_hat) < 1e-3
    assert not outside.ok and outside.exhaustive_status == "touchdown_not_rising"


def test_fold_is_where_two_symmetric_fixed_points_meet_and_the_branch_turns():
    k, phi0, e = TWO_ROOTS
    both = fixed_points(k, energy_hat=e, phi0_deg=phi0)
    assert len(both.points) == 2
    branch = continue_branch(
        k, energy_hat=e, phi0_deg=phi0, parameter="energy_hat", start=(0.0, both.points[0].y_hat),
        bounds=(1.5, 4.0), direction=-1,
    )  # fmt: skip
    fold = _event(branch, "fold")
    # after the fold the energy increases again: the branch continues on the other root
    values = branch.values()
    turn = int(np.argmin(values))
    assert 0 < turn < len(values) - 1 and values[-1] > values[turn]
    assert abs(values[turn] - fold.value) < 1e-3
    assert len(fixed_points(k, energy_hat=fold.value + 1e-4, phi0_deg=phi0).points) == 2
    assert len(fixed_points(k, energy_hat=fold.value - 1e-4, phi0_deg=phi0).points) == 0


def test_flight_onset_is_where_grounded_running_gives_way_to_flight():
    fp = fixed_point(5.3, energy_hat=E_SLICE, phi0_deg=65.0)
    branch = continue_branch(
        5.3, energy_hat=E_SLICE, phi0_deg=65.0, parameter="k_hat", start=(fp.x_rel_hat, fp.y_hat),
        bounds=(2.0, 10.0), direction=1,
    )  # fmt: skip
    assert branch.end.startswith("flight_onset")
    ev = _event(branch, "flight_onset")
    inside = fixed_point(ev.value - 1e-4, energy_hat=E_SLICE, phi0_deg=65.0)
    outside = fixed_point(ev.value + 1e-4, energy_hat=E_SLICE, phi0_deg=65.0)
    assert inside.ok
    assert not outside.ok and any("flight" in why for _, why in outside.rejected)


def test_stability_type_changes_at_a_located_spiral_node_event():
    fp = fixed_point(5.3, energy_hat=E_SLICE, phi0_deg=65.0)
    branch = continue_branch(
        5.3, energy_hat=E_SLICE, phi0_deg=65.0, parameter="k_hat", start=(fp.x_rel_hat, fp.y_hat),
        bounds=(2.0, 10.0), direction=1,
    )  # fmt: skip
    for kind in ("spiral_node", "period_doubling"):
        ev = _event(branch, kind)
        assert abs(ev.test_value) < 1e-6
        below = fixed_point(ev.value - 1e-4, energy_hat=E_SLICE, phi0_deg=65.0)
        above = fixed_point(ev.value + 1e-4, energy_hat=E_SLICE, phi0_deg=65.0)
        assert below.ok and above.ok and below.stability != above.stability
        if kind == "period_doubling":
            lam = [z.real for z in above.eigenvalues + below.eigenvalues if abs(z.imag) == 0]
            assert any(abs(v + 1.0) < 1e-2 for v in lam)


def test_a_start_that_is_not_a_fixed_point_is_reported_not_raised():
    branch = continue_branch(
        5.3, energy_hat=10.0, phi0_deg=65.0, parameter="angle", start=(0.0, 6.0), bounds=(45, 80)
    )
    assert not branch.points and branch.end


def test_unknown_parameter_is_rejected():
    with pytest.raises(ValueError):
        continue_branch(5.3, energy_hat=10.0, phi0_deg=65.0, parameter="gr", start=(0, 4.0), bounds=(0, 1))  # fmt: skip


def test_continuation_in_the_attack_angle_follows_a_strongly_unstable_saddle():
    fp = fixed_point(5.3, energy_hat=10.0, policy="attack", alpha0_deg=49.85)
    branch = continue_branch(
        5.3, energy_hat=10.0, policy="attack", alpha0_deg=49.85, parameter="angle",
        start=(fp.x_rel_hat, fp.y_hat), bounds=(45.0, 55.0), max_points=20,
    )  # fmt: skip
    assert len(branch.points) >= 3
    assert all(p.stability == "saddle" for p in branch.points[:3])
    p = branch.points[2]
    check = fixed_point(5.3, energy_hat=10.0, policy="attack", alpha0_deg=p.value, seeds=[p.y_hat])
    assert check.ok and abs(check.y_hat - p.y_hat) < 1e-7
    assert math.isfinite(p.tests["fold"])


def test_neimark_sacker_points_bound_a_pocket_of_stable_spirals():
    # a small region of stable fixed-aperture orbits at low energy (the paper: "all locally
    # weakly unstable"); the reference path with finite differences confirms |lambda| < 1
    e, phi0 = 3.847826086956522, 54.130435
    fp = fixed_point(4.135, energy_hat=e, phi0_deg=phi0)
    assert fp.stability == "stable_spiral" and fp.abs_lambda < 0.995
    ref = fixed_point(4.135, energy_hat=e, phi0_deg=phi0, path="reference", seeds=[fp.y_hat])
    assert ref.stability == "stable_spiral" and abs(ref.abs_lambda - fp.abs_lambda) < 1e-6
    sides = []
    for direction in (-1, 1):
        branch = continue_branch(
            4.135, energy_hat=e, phi0_deg=phi0, parameter="k_hat", start=(0.0, fp.y_hat),
            bounds=(2.0, 10.0), direction=direction,
        )  # fmt: skip
        ev = _event(branch, "neimark_sacker")
        assert abs(ev.test_value) < 1e-6  # det DP = 1: |lambda| = 1 of the complex pair
        sides.append(ev.value)
    assert sides[0] < 4.135 < sides[1] and sides[1] - sides[0] < 0.2


def test_fixed_gr_continuation_keeps_the_speed_and_the_orbits_close():
    from pipeline.bslip import fixed_point_at_gr

    fp = fixed_point_at_gr(5.3, gr=3.0, phi0_deg=65.0)
    branch = continue_branch(
        5.3, energy_hat=fp.energy_hat, phi0_deg=65.0, parameter="angle",
        start=(fp.x_rel_hat, fp.y_hat), bounds=(45.0, 80.0), direction=-1, gr=3.0,
    )  # fmt: skip
    assert branch.end == "touchdown_apex" and len(branch.points) > 5
    energies = [p.energy_hat for p in branch.points]
    assert max(energies) - min(energies) > 0.01  # the energy moves to keep GR
    for p in branch.points[::5]:
        check = fixed_point(5.3, energy_hat=p.energy_hat, phi0_deg=p.value, seeds=[p.y_hat])
        assert check.ok and abs(check.gr - 3.0) < 1e-8 and abs(check.y_hat - p.y_hat) < 1e-8
    with pytest.raises(ValueError):
        continue_branch(5.3, energy_hat=9.3, phi0_deg=65.0, parameter="energy_hat", start=(0, 4.0), bounds=(5, 10), gr=3.0)  # fmt: skip
