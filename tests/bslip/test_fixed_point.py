"""Fixed points: both paths agree across the paper's domain; acceptance, statuses, stability, GR."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.bslip import constants as C
from pipeline.bslip.fixed_point import (
    classify_stability,
    eigenvalues_2x2,
    fixed_point,
    fixed_point_at_gr,
    fixed_points,
    linearized_map,
)
from pipeline.bslip.poincare import poincare_map
from pipeline.bslip.variational import exact_jacobian

# Parameter points of the paper's domain (k 2-10, phi0 45-80 deg, E 1.5-15) at which a
# 5 x 5 x 6 grid scan found fixed-aperture fixed points (a third of the grid, as in the
# paper); only the parameters are kept here, every figure is recomputed by both paths.
APERTURE_POINTS = [
    (2.0, 71.25, 4.2), (2.0, 71.25, 9.6), (2.0, 80.0, 6.9), (2.0, 80.0, 15.0),
    (4.0, 62.5, 4.2), (4.0, 62.5, 9.6), (4.0, 62.5, 15.0), (4.0, 71.25, 4.2),
    (4.0, 71.25, 12.3), (4.0, 80.0, 4.2), (4.0, 80.0, 9.6), (4.0, 80.0, 15.0),
    (6.0, 53.75, 6.9), (6.0, 53.75, 12.3), (6.0, 62.5, 6.9), (6.0, 62.5, 12.3),
    (6.0, 71.25, 9.6), (6.0, 71.25, 15.0), (6.0, 80.0, 9.6), (6.0, 80.0, 12.3),
    (8.0, 45.0, 9.6), (8.0, 45.0, 15.0), (8.0, 53.75, 9.6), (8.0, 53.75, 15.0),
    (8.0, 62.5, 12.3), (8.0, 62.5, 15.0), (10.0, 45.0, 12.3), (10.0, 45.0, 15.0),
    (10.0, 53.75, 12.3), (10.0, 53.75, 15.0),
]  # fmt: skip
# Fixed attack with alpha0 = the aperture orbit's TD angle has the same symmetric orbit;
# from the paper's seeds Newton finds it only at these points (elsewhere the strongly
# unstable map sends the iterates to touchdown_impossible: seeds above l0 sin(alpha0)).
ATTACK_POINTS = [
    (4.0, 62.5, 4.2), (4.0, 71.25, 4.2), (4.0, 80.0, 4.2), (6.0, 53.75, 6.9), (6.0, 62.5, 6.9),
    (8.0, 53.75, 9.6), (10.0, 45.0, 12.3), (10.0, 53.75, 12.3), (10.0, 53.75, 15.0),
]  # fmt: skip

STRICT = dict(newton_tolerance=1e-12)
# With Newton to 1e-12 the reference runs at rtol 1e-12: at its default rtol 1e-10 the map
# itself is only accurate to ~1e-10 |y| (Newton cannot close to 1e-12 at k 10) and its
# 1e-5 finite differences carry ~1e-10 / 1e-5 noise (DP off by up to 1e-5 relative,
# measured against rtol 1e-13). The default-tolerance reference is checked separately.
REFERENCE_STRICT = dict(newton_tolerance=1e-12, rtol=1e-12, atol=1e-14)


def _assert_paths_agree(fast_fp, ref_fp):
    assert fast_fp.ok and ref_fp.ok, (
        fast_fp.status,
        fast_fp.rejected,
        ref_fp.status,
        ref_fp.rejected,
    )
    assert abs(fast_fp.y_hat - ref_fp.y_hat) <= 1e-8
    assert abs(fast_fp.x_rel_hat - ref_fp.x_rel_hat) <= 1e-8
    jf = np.array(fast_fp.jacobian)
    jr = np.array(ref_fp.jacobian)
    assert np.max(np.abs(jf - jr)) <= 1e-6 * np.max(np.abs(jr))
    tr, det = np.trace(jr), np.linalg.det(jr)
    disc = tr * tr / 4 - det
    if abs(disc) > 1e-4 * max(1.0, tr * tr):  # away from a zero discriminant
        lf = sorted(fast_fp.eigenvalues, key=lambda z: (z.imag, z.real))
        lr = sorted(ref_fp.eigenvalues, key=lambda z: (z.imag, z.real))
        scale = max(1.0, ref_fp.abs_lambda)
        for a, b in zip(lf, lr):
            assert abs(a - b) <= 1e-5 * scale
        assert fast_fp.stability == ref_fp.stability


@pytest.fixture(scope="module")
def aperture_pairs():
    pairs = []
    for k, phi0, e in APERTURE_POINTS:
        f = fixed_point(k, energy_hat=e, phi0_deg=phi0, **STRICT)
        r = fixed_point(k, energy_hat=e, phi0_deg=phi0, path="reference", **REFERENCE_STRICT)
        pairs.append(((k, phi0, e), f, r))
    return pairs


def test_fixed_aperture_paths_agree_on_thirty_points(aperture_pairs):
    assert len(aperture_pairs) >= 30
    for _, f, r in aperture_pairs:
        _assert_paths_agree(f, r)


def test_fixed_attack_paths_agree_and_reproduce_the_aperture_orbit(aperture_pairs):
    assert len(APERTURE_POINTS) + len(ATTACK_POINTS) >= 30
    by_params = {p: f for p, f, _ in aperture_pairs}
    for k, phi0, e in ATTACK_POINTS:
        ap = by_params[(k, phi0, e)]
        alpha0 = ap.td_angle_deg
        # same touch-down angle -> the aperture orbit is also a fixed point of the attack map
        nxt = poincare_map(
            ap.x_rel_hat, ap.y_hat, k_hat=k, energy_hat=e, policy="attack", alpha0_deg=alpha0
        )
        assert nxt.grounded_running
        assert max(abs(nxt.x_rel_hat - ap.x_rel_hat), abs(nxt.y_hat - ap.y_hat)) < 1e-8
        # Newton on the strongly unstable attack map is chaotic from distant seeds (paths
        # may converge to different fixed points, the attack map can have several), so both
        # paths start from the paper's seeds only in the test below; here from that orbit
        seed = [ap.y_hat + 1e-4]
        f = fixed_point(k, energy_hat=e, policy="attack", alpha0_deg=alpha0, seeds=seed, **STRICT)
        r = fixed_point(
            k, energy_hat=e, policy="attack", alpha0_deg=alpha0, path="reference", seeds=seed,
            **REFERENCE_STRICT,
        )  # fmt: skip
        _assert_paths_agree(f, r)
        assert abs(f.y_hat - ap.y_hat) < 1e-8
        assert f.abs_lambda > 1.0  # fixed attack: unstable everywhere here


def test_paper_seeded_attack_search_finds_a_fixed_point_on_both_paths():
    for k, phi0, e in ATTACK_POINTS[:4]:
        alpha0 = fixed_point(k, energy_hat=e, phi0_deg=phi0).td_angle_deg
        f = fixed_point(k, energy_hat=e, policy="attack", alpha0_deg=alpha0)
        r = fixed_point(k, energy_hat=e, policy="attack", alpha0_deg=alpha0, path="reference")
        assert f.ok and r.ok
        for res in (f, r):  # whichever orbit each found, it closes on the other path too
            other = "reference" if res.path == "fast" else "fast"
            nxt = poincare_map(
                res.x_rel_hat, res.y_hat, k_hat=k, energy_hat=e, policy="attack",
                alpha0_deg=alpha0, path=other,
            )  # fmt: skip
            assert max(abs(nxt.x_rel_hat - res.x_rel_hat), abs(nxt.y_hat - res.y_hat)) < 1e-8


def test_default_tolerance_reference_agrees_to_1e_8(aperture_pairs):
    # the reference exactly as specified (DOP853 rtol 1e-10, atol 1e-12, Newton 1e-9)
    for (k, phi0, e), f, _ in aperture_pairs[::3]:
        r = fixed_point(k, energy_hat=e, phi0_deg=phi0, path="reference")
        assert r.ok
        assert abs(f.y_hat - r.y_hat) <= 1e-8 and abs(f.x_rel_hat - r.x_rel_hat) <= 1e-8


def test_fixed_points_lie_in_the_papers_ranges(aperture_pairs):
    for (_k, _, e), f, _ in aperture_pairs:
        assert 1.0 < f.psi < 1.75  # paper: 1.05 - 1.71
        assert abs(f.x_rel_hat) < 1e-8  # symmetric
        assert f.gr <= math.sqrt(2 * e)
        assert f.stability in (C.UNSTABLE_SPIRAL, C.SADDLE)  # paper: weakly unstable
        assert f.period > 0 and 0 < f.double_support_time < f.period
        assert f.contact_time == pytest.approx(f.period + f.double_support_time)
    weak = [f.abs_lambda for _, f, _ in aperture_pairs if f.stability == C.UNSTABLE_SPIRAL]
    assert 1.0 < np.median(weak) < 1.1


def test_fixed_attack_is_strongly_unstable_where_aperture_is_weakly_unstable():
    ap = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0)
    at = fixed_point(5.3, energy_hat=10.0, policy="attack", alpha0_deg=ap.td_angle_deg)
    assert ap.stability == C.UNSTABLE_SPIRAL and ap.abs_lambda < 1.1
    assert at.stability == C.SADDLE and at.abs_lambda > 5.0


def test_forward_differences_as_the_paper_approximate_central_ones():
    fwd = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, jacobian_scheme="forward")
    cen = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, jacobian_scheme="central")
    assert np.max(np.abs(np.subtract(fwd.jacobian, cen.jacobian))) < 1e-3 * np.max(
        np.abs(cen.jacobian)
    )


def test_linearized_map_predicts_a_small_perturbation():
    fp = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, **STRICT)
    d = np.array([2e-4, -1e-4])
    nxt = poincare_map(
        fp.x_rel_hat + d[0], fp.y_hat + d[1], k_hat=5.3, energy_hat=10.0, phi0_deg=65.0
    )
    predicted = np.array(fp.jacobian) @ d
    actual = np.array([nxt.x_rel_hat - fp.x_rel_hat, nxt.y_hat - fp.y_hat])
    assert np.max(np.abs(actual - predicted)) < 1e-2 * np.max(np.abs(predicted))
    st, J = linearized_map(
        fp.x_rel_hat, fp.y_hat, k_hat=5.3, energy_hat=10.0, policy_code=0, angle=math.radians(65.0)
    )
    assert st == 0 and np.allclose(J, fp.jacobian)


def test_failure_statuses_of_the_search():
    assert fixed_point(10.0, energy_hat=8.0, phi0_deg=50.0).status == C.NO_ADMISSIBLE_LTP
    diverged = fixed_point(2.0, energy_hat=3.0, phi0_deg=45.0)
    assert diverged.status == C.NEWTON_DIVERGED
    assert len(diverged.rejected) == 10 and all(reason for _, reason in diverged.rejected)
    flight = fixed_point(8.0, energy_hat=12.0, phi0_deg=70.0)
    assert flight.status == C.NOT_GROUNDED_RUNNING
    assert any("flight" in reason for _, reason in flight.rejected)
    d = flight.to_dict()
    assert d["y_hat"] is None and d["eigenvalues"] == []


def test_acceptance_rejects_a_fixed_point_below_the_psi_threshold():
    r = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, min_psi=1.5)
    assert r.status == C.NOT_GROUNDED_RUNNING
    assert any("psi" in reason for _, reason in r.rejected)


def test_stability_classification():
    assert classify_stability([0.5, 0.2]) == C.STABLE_NODE
    assert classify_stability([0.5 + 0.1j, 0.5 - 0.1j]) == C.STABLE_SPIRAL
    assert classify_stability([1.5, 0.2]) == C.SADDLE
    assert classify_stability([1.0 + 0.3j, 1.0 - 0.3j]) == C.UNSTABLE_SPIRAL
    assert classify_stability([1.5, -1.2]) == C.UNSTABLE_NODE
    J = [[0.3, 2.0], [-0.1, 0.4]]
    np.testing.assert_allclose(
        sorted(eigenvalues_2x2(J), key=lambda z: z.imag),
        sorted(np.linalg.eigvals(J), key=lambda z: z.imag),
    )


def test_gr_grows_with_energy_and_fixed_point_at_gr_inverts_it():
    grs = [fixed_point(5.3, energy_hat=e, phi0_deg=65.0).gr for e in np.linspace(6.0, 15.0, 10)]
    assert np.all(np.diff(grs) > 0)  # monotone: the GR -> energy bracket is unique
    r = fixed_point_at_gr(5.3, gr=3.5, phi0_deg=65.0)
    assert r.ok and abs(r.gr - 3.5) < 1e-9
    back = fixed_point(5.3, energy_hat=r.energy_hat, phi0_deg=65.0)
    assert abs(back.gr - 3.5) < 1e-9
    assert fixed_point_at_gr(5.3, gr=50.0, phi0_deg=65.0).status == C.GR_NOT_REACHED


def test_fixed_point_at_gr_finds_a_slow_orbit_at_the_low_energy_edge_of_the_domain():
    # At k̂ 8, φ0 65° the periodic domain begins between two energies of the search
    # grid and its first grid orbit is already faster than GR 2.5; the orbit with
    # GR 2.5 lies below it (found by the maps' exhaustive fixed-GR search).
    result = fixed_point_at_gr(8.0, gr=2.5, phi0_deg=65.0)
    assert result.ok, result.message
    assert result.gr == pytest.approx(2.5, abs=1e-7)
    same = fixed_point(8.0, energy_hat=result.energy_hat, phi0_deg=65.0)
    assert same.ok and same.y_hat == pytest.approx(result.y_hat, abs=1e-8)


# --- the searches: paper seeding, exhaustive symmetric search, both --------------------

# Fixed-attack saddles that an independent solver finds and the paper's seeding misses.
PAPER_MISSES_ATTACK = [(5.556, 55.0, 6.0), (2.889, 25.0, 4.5)]
# Fixed-aperture points of the 24^3 grid where the paper's ten seeds all diverge (four of
# the 222 such points; the rest are checked by the maps' tests).
PAPER_MISSES_APERTURE = [
    (2.0, 64.78260869565217, 2.0869565217391304),
    (2.0, 78.47826086956522, 11.478260869565219),
    (2.6956521739130435, 64.78260869565217, 14.413043478260871),
    (3.391304347826087, 63.26086956521739, 15.0),
]


def _closes_on_reference(res, **policy):
    nxt = poincare_map(
        res.x_rel_hat, res.y_hat, k_hat=res.k_hat, energy_hat=res.energy_hat, path="reference",
        **policy,
    )  # fmt: skip
    return (
        nxt.grounded_running
        and max(abs(nxt.x_rel_hat - res.x_rel_hat), abs(nxt.y_hat - res.y_hat)) < 1e-8
    )


@pytest.mark.parametrize("k, alpha0, e", PAPER_MISSES_ATTACK)
def test_default_search_finds_the_attack_saddles_the_paper_seeding_misses(k, alpha0, e):
    paper = fixed_point(k, energy_hat=e, policy="attack", alpha0_deg=alpha0, search="paper")
    assert paper.status == C.NEWTON_DIVERGED and paper.found_by == ""
    both = fixed_point(k, energy_hat=e, policy="attack", alpha0_deg=alpha0)
    assert both.ok and both.found_by == "exhaustive" and both.exhaustive_status == C.OK
    assert both.stability == C.SADDLE and both.abs_lambda > 10.0  # strongly unstable
    assert abs(both.x_rel_hat) == 0.0 and both.psi > 1.0
    assert _closes_on_reference(both, policy="attack", alpha0_deg=alpha0)
    # the paper's rejected seeds are kept with their reasons
    assert len(both.rejected) >= 10


@pytest.mark.parametrize("k, phi0, e", PAPER_MISSES_APERTURE)
def test_default_search_finds_the_aperture_orbits_where_every_seed_diverges(k, phi0, e):
    assert fixed_point(k, energy_hat=e, phi0_deg=phi0, search="paper").status == C.NEWTON_DIVERGED
    both = fixed_point(k, energy_hat=e, phi0_deg=phi0)
    assert both.ok and both.found_by == "exhaustive"
    assert _closes_on_reference(both, phi0_deg=phi0)


def test_paper_search_with_finite_differences_is_the_papers_algorithm():
    # where the seeds succeed the default gives the same orbit, only DP is exact
    old = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, search="paper", derivatives="finite_difference")  # fmt: skip
    new = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0)
    assert old.found_by == new.found_by == "paper" and old.seed_index == new.seed_index
    assert abs(old.y_hat - new.y_hat) < 1e-9 and abs(old.x_rel_hat - new.x_rel_hat) < 1e-9
    st, J = linearized_map(old.x_rel_hat, old.y_hat, k_hat=5.3, energy_hat=10.0, policy_code=0, angle=math.radians(65.0))  # fmt: skip
    assert st == 0 and np.array_equal(J, np.array(old.jacobian))
    st, J, _ = exact_jacobian(new.x_rel_hat, new.y_hat, k_hat=5.3, energy_hat=10.0, policy_code=0, angle=math.radians(65.0))  # fmt: skip
    assert st == 0 and np.array_equal(J, np.array(new.jacobian))
    assert old.derivatives == "finite_difference" and new.derivatives == "exact"


def test_exhaustive_only_search_reports_its_own_status():
    r = fixed_point(2.0, energy_hat=3.0, phi0_deg=45.0, search="exhaustive")
    assert not r.ok and r.status == r.exhaustive_status and r.status != C.NEWTON_DIVERGED
    both = fixed_point(2.0, energy_hat=3.0, phi0_deg=45.0)
    assert both.status == C.NEWTON_DIVERGED and both.exhaustive_status == r.status
    assert r.status in both.message


def test_fixed_points_returns_both_symmetric_orbits_where_there_are_two():
    k, phi0, e = 2.3478260869565215, 73.91304347826087, 2.0869565217391304
    found = fixed_points(k, energy_hat=e, phi0_deg=phi0)
    assert found.ok and len(found.points) == 2
    high, low = found.points
    assert high.y_hat > low.y_hat + 0.1
    for p in found.points:
        assert p.ok and p.found_by in ("paper", "exhaustive", "both")
        assert _closes_on_reference(p, phi0_deg=phi0)
    # the single answer is the paper's or the highest one
    single = fixed_point(k, energy_hat=e, phi0_deg=phi0)
    assert any(abs(single.y_hat - p.y_hat) < 1e-8 for p in found.points)
    d = found.to_dict()
    assert d["n_fixed_points"] == 2 and len(d["points"]) == 2


def test_fixed_points_merges_a_solution_both_searches_find():
    found = fixed_points(5.3, energy_hat=10.0, phi0_deg=65.0)
    assert [p.found_by for p in found.points] == ["both"]


def test_exact_newton_converges_to_the_finite_difference_newtons_fixed_point(aperture_pairs):
    for (k, phi0, e), _, _ in aperture_pairs[::4]:
        fd = fixed_point(k, energy_hat=e, phi0_deg=phi0, search="paper", derivatives="finite_difference", **STRICT)  # fmt: skip
        ex = fixed_point(k, energy_hat=e, phi0_deg=phi0, search="paper", **STRICT)
        assert fd.ok and ex.ok
        assert abs(fd.y_hat - ex.y_hat) < 1e-10 and abs(fd.x_rel_hat - ex.x_rel_hat) < 1e-10
        assert ex.newton_iterations <= fd.newton_iterations + 1


def test_exact_derivatives_need_the_fast_path():
    from pipeline.errors import DataError

    with pytest.raises(DataError):
        fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, path="reference", derivatives="exact")
    r = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, path="reference")
    assert r.derivatives == "finite_difference" and r.found_by == "paper"
