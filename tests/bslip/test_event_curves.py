"""Two-parameter continuation of events (pipeline/bslip/event_curves.py).

The curves are checked against what does not come from them: independent fixed-point searches
either side of a curve point decide that the event is there, one-parameter continuation along a
line decides where the curve crosses it, and the defining condition is re-evaluated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.bslip import fixed_point
from pipeline.bslip.continuation import continue_branch
from pipeline.bslip.event_curves import curve_crossings, trace_event_curve

E = 10.0


@pytest.fixture(scope="module")
def stiff_branch():
    """Fixed points at (φ0 65°, Ê 10) continued to stiffer legs: λ = −1 and spiral ↔ node events."""
    fp = fixed_point(5.3, energy_hat=E, phi0_deg=65.0)
    return continue_branch(
        5.3, energy_hat=E, phi0_deg=65.0, parameter="k_hat", start=(fp.x_rel_hat, fp.y_hat),
        bounds=(2.0, 10.0), direction=1,
    )  # fmt: skip


def _first(branch, kind):
    return next(e for e in branch.events if e.kind == kind)


def _trace(event, **kw):
    return trace_event_curve(
        event.kind, k_hat=event.value, angle_deg=65.0, y_hat=event.y_hat,
        x_rel_hat=event.x_rel_hat, energy_hat=E, **kw,
    )  # fmt: skip


@pytest.fixture(scope="module")
def doubling_curve(stiff_branch):
    return _trace(_first(stiff_branch, "period_doubling"))


def test_a_period_doubling_curve_keeps_an_eigenvalue_at_minus_one(doubling_curve):
    c = doubling_curve
    assert len(c) > 50 and c.status == "ok"
    assert np.max(c.residual) < 1e-9 and np.max(c.fixed_point_residual) < 1e-9
    # the curve spans the slice: from the φ0 = 45° edge to where flight begins
    assert c.angle_deg.min() < 45.01 and c.angle_deg.max() > 70.0
    for i in np.linspace(0, len(c) - 1, 6).astype(int):
        fp = fixed_point(c.k_hat[i], energy_hat=E, phi0_deg=c.angle_deg[i])
        assert fp.ok and abs(fp.y_hat - c.y_hat[i]) < 1e-7
        assert min(abs(lam + 1.0) for lam in fp.eigenvalues) < 1e-4


def test_the_stability_type_changes_across_the_period_doubling_curve(doubling_curve):
    c = doubling_curve
    checked = 0
    for i in np.linspace(5, len(c) - 6, 5).astype(int):
        # the curve's normal in the (k̂, φ0) plane, from its neighbours
        dk = c.k_hat[i + 1] - c.k_hat[i - 1]
        dp = math.radians(c.angle_deg[i + 1] - c.angle_deg[i - 1])
        n = np.array([-dp, dk]) / math.hypot(dk, dp)
        types = []
        for side in (-1, 1):
            k = c.k_hat[i] + side * 2e-4 * n[0]
            p = c.angle_deg[i] + side * math.degrees(2e-4 * n[1])
            fp = fixed_point(k, energy_hat=E, phi0_deg=p)
            assert fp.ok
            types.append(fp.stability)
        assert types[0] != types[1], types
        assert {"saddle"} & set(types)
        checked += 1
    assert checked == 5


def test_a_curve_crosses_a_line_where_the_one_parameter_branch_locates_the_event(doubling_curve):
    c = doubling_curve
    k_line = float(np.round(np.median(c.k_hat), 2))
    crossings = curve_crossings(c, parameter="k_hat", values=[k_line])
    assert crossings and all(x["status"] == "ok" for x in crossings)
    x = crossings[0]
    assert abs(x["k_hat"] - k_line) < 1e-12
    # an independent one-parameter branch along φ0 at that k̂, from a fixed point beside it
    start_phi = x["angle_deg"] + 0.5
    fp = fixed_point(k_line, energy_hat=E, phi0_deg=start_phi)
    assert fp.ok
    branch = continue_branch(
        k_line, energy_hat=E, phi0_deg=start_phi, parameter="angle", start=(fp.x_rel_hat, fp.y_hat),
        bounds=(x["angle_deg"] - 1.0, x["angle_deg"] + 1.0), direction=-1,
    )  # fmt: skip
    located = [e for e in branch.events if e.kind == "period_doubling"]
    assert located
    nearest = min(located, key=lambda e: abs(e.value - x["angle_deg"]))
    assert abs(nearest.value - x["angle_deg"]) < 1e-6
    assert abs(nearest.y_hat - x["y_hat"]) < 1e-6


def test_the_flight_onset_curve_is_where_a_branch_starts_to_fly(stiff_branch):
    event = _first(stiff_branch, "flight_onset")
    c = _trace(event)
    assert len(c) > 50 and c.status == "ok"
    assert np.max(c.residual) < 1e-9  # l - l0 of the stance leg at touch-down
    # along φ0 = 55° from inside: the branch ends in flight at the curve's k̂
    x = curve_crossings(c, parameter="angle", values=[55.0])[0]
    fp = fixed_point(x["k_hat"] - 0.3, energy_hat=E, phi0_deg=55.0)
    branch = continue_branch(
        x["k_hat"] - 0.3, energy_hat=E, phi0_deg=55.0, parameter="k_hat",
        start=(fp.x_rel_hat, fp.y_hat), bounds=(2.0, 10.0), direction=1,
    )  # fmt: skip
    assert branch.end.startswith("flight_onset")
    assert abs(branch.points[-1].value - x["k_hat"]) < 1e-4


def test_a_curve_at_fixed_gr_keeps_the_speed(stiff_branch):
    event = _first(stiff_branch, "spiral_node")
    gr = float(
        np.sqrt(2.0 * (E - event.y_hat - 0.5 * (event.value - event.y_hat) ** 2))
    )  # the seed's own speed
    c = trace_event_curve(
        "spiral_node", k_hat=event.value, angle_deg=65.0, y_hat=event.y_hat, energy_hat=E, gr=gr,
        max_points=60,
    )  # fmt: skip
    assert len(c) <= 2 * 60 - 1 and "max_points" in {s for s, _ in c.ends}
    assert np.max(np.abs(c.speed - gr)) < 1e-9
    assert np.ptp(c.energy_hat) > 0.01  # the energy moves with the point
    assert np.max(c.residual) < 1e-9


def test_leaving_the_parameter_rectangle_is_a_status_at_its_edge(stiff_branch):
    event = _first(stiff_branch, "period_doubling")
    c = _trace(event, angle_bounds=(63.0, 67.0))
    assert [s for s, _ in c.ends] == ["bounds", "bounds"]
    assert 63.0 <= c.angle_deg.min() < 63.0 + 0.01
    assert 67.0 - 0.01 < c.angle_deg.max() <= 67.0


def test_a_seed_where_the_map_is_undefined_is_a_start_failure_not_an_exception():
    c = trace_event_curve("fold", k_hat=5.3, angle_deg=65.0, y_hat=50.0, energy_hat=E)
    assert len(c) == 0 and c.status == "start_failed"
    assert c.ends[0][1].startswith("seed:")


def test_an_unknown_event_kind_is_refused():
    with pytest.raises(ValueError, match="kind"):
        trace_event_curve("branch_end", k_hat=5.0, angle_deg=60.0, y_hat=4.0, energy_hat=E)
