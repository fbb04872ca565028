"""The fixed-point searches of the periodic-solution maps (pipeline/maps/search.py) against the solver's own paths and analytic bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.bslip.fixed_point import fixed_point
from pipeline.bslip.poincare import poincare_map, symmetric_residual
from pipeline.maps.periodic import fixed_points_at, search_points

KNOWN = dict(k_hat=5.3, phi0_deg=65.0, energy_hat=10.0)


def grid_points(n_k, n_phi, n_e, *, seed=None):
    k = np.linspace(2, 10, n_k)
    phi = np.radians(np.linspace(45, 80, n_phi))
    e = np.linspace(1.5, 15, n_e)
    kk, pp, ee = np.meshgrid(k, phi, e, indexing="ij")
    return np.column_stack([kk.ravel(), pp.ravel(), ee.ravel()])


def test_known_point_matches_the_solver_fixed_point():
    ours = fixed_points_at(
        KNOWN["k_hat"], energy_hat=KNOWN["energy_hat"], phi0_deg=KNOWN["phi0_deg"]
    )
    ref = fixed_point(KNOWN["k_hat"], energy_hat=KNOWN["energy_hat"], phi0_deg=KNOWN["phi0_deg"])
    assert ours["status"] == "ok" and ref.ok
    assert ours["n_fixed_points"] == 1 and ours["found_by_paper"] and ours["found_by_exhaustive"]
    assert ours["y_hat"] == pytest.approx(ref.y_hat, abs=1e-8)
    assert ours["psi"] == pytest.approx(ref.psi, abs=1e-8)
    assert ours["gr"] == pytest.approx(ref.gr, abs=1e-8)
    assert ours["td_angle_deg"] == pytest.approx(ref.td_angle_deg, abs=1e-6)
    assert ours["stability"] == ref.stability
    lam = sorted([complex(ours["lambda1_re"], ours["lambda1_im"]), complex(ours["lambda2_re"], ours["lambda2_im"])], key=lambda z: (z.real, z.imag))  # fmt: skip
    ref_lam = sorted(ref.eigenvalues, key=lambda z: (z.real, z.imag))
    for a, b in zip(lam, ref_lam):
        assert abs(a - b) < 1e-5 * max(1.0, abs(b))


def test_evaluator_agrees_with_fixed_point_on_sampled_points():
    rng = np.random.default_rng(20130101)
    pts = np.column_stack(
        [rng.uniform(2, 10, 40), np.radians(rng.uniform(45, 80, 40)), rng.uniform(1.5, 15, 40)]
    )
    out = search_points(pts, policy="aperture", options={"maps": {"search": "exhaustive"}})
    n_compared = 0
    for i, (k_hat, angle, energy) in enumerate(pts):
        ref = fixed_point(k_hat, energy_hat=energy, phi0_deg=math.degrees(angle))
        if ref.ok:
            # whatever the paper's seeding finds, the exhaustive search has found too
            assert out["exists"][i], (k_hat, math.degrees(angle), energy)
            if out["n_fixed_points"][i] == 1:
                assert out["y_hat"][i] == pytest.approx(ref.y_hat, abs=1e-7)
                assert out["stability"][i] == ref.stability
                assert out["abs_lambda"][i] == pytest.approx(ref.abs_lambda, rel=1e-4)
                n_compared += 1
    assert n_compared >= 8


def test_exhaustive_search_contains_the_paper_seeding_on_a_coarse_grid():
    pts = grid_points(7, 5, 7)
    out = search_points(pts, policy="aperture", options={"maps": {"search": "both"}})
    paper = out["found_by_paper"]
    assert paper.sum() > 20
    assert np.all(out["found_by_exhaustive"][paper])
    assert not out["newton_extra"].any()
    # where the paper's first solution is symmetric, it is one of the exhaustive roots
    sym = paper & (np.abs(out["paper_x_rel_hat"]) < 1e-6) & (out["n_fixed_points"] == 1)
    np.testing.assert_allclose(out["paper_y_hat"][sym], out["y_hat"][sym], atol=1e-7)


def test_roots_are_zeros_of_the_reference_residual_and_close_the_reference_map():
    pts = grid_points(5, 4, 5)
    out = search_points(pts, policy="aperture", options={"maps": {"search": "exhaustive"}})
    idx = np.flatnonzero(out["exists"])[:4]
    assert idx.size >= 3
    for i in idx:
        k_hat, angle, energy = pts[i]
        y = out["y_hat"][i]
        res = symmetric_residual(y, k_hat=k_hat, energy_hat=energy, phi0_deg=math.degrees(angle), path="reference")  # fmt: skip
        assert res.status == "ok" and res.rising
        assert abs(res.residual) < 1e-7
        nxt = poincare_map(0.0, y, k_hat=k_hat, energy_hat=energy, phi0_deg=math.degrees(angle), path="reference")  # fmt: skip
        assert nxt.status == "ok" and nxt.grounded_running
        assert abs(nxt.x_rel_hat) < 1e-7 and abs(nxt.y_hat - y) < 1e-7


def test_fixed_attack_stability_on_the_aperture_orbit_is_the_attack_map_fixed_point():
    ours = fixed_points_at(
        KNOWN["k_hat"], energy_hat=KNOWN["energy_hat"], phi0_deg=KNOWN["phi0_deg"]
    )
    ref = fixed_point(KNOWN["k_hat"], energy_hat=KNOWN["energy_hat"], policy="attack", alpha0_deg=ours["td_angle_deg"])  # fmt: skip
    assert ref.ok and ref.y_hat == pytest.approx(ours["y_hat"], abs=1e-7)
    assert ours["attack_closure"] < 1e-8
    assert ours["attack_stability"] == ref.stability
    assert ours["attack_abs_lambda"] == pytest.approx(ref.abs_lambda, rel=1e-4)
    # the paper: fixed attack is strongly unstable where fixed aperture is weakly unstable
    assert ours["attack_abs_lambda"] > 5 * ours["abs_lambda"]


def test_no_solution_points_carry_a_status_and_cost_nothing_when_inadmissible():
    pts = np.array([[10.0, math.radians(50.0), 8.0], [2.0, math.radians(45.0), 10.0]])
    out = search_points(pts, policy="aperture", options={"maps": {"search": "both"}})
    assert out["status"].tolist() == ["no_admissible_ltp", "touchdown_impossible"]
    assert out["n_residual_evaluations"].tolist() == [0, 0]
    assert not out["exists"].any() and np.isnan(out["y_hat"]).all()
    assert out["stability"].tolist() == ["", ""]


def test_default_sampling_finds_the_same_fixed_points_as_dense_sampling():
    pts = grid_points(6, 6, 6)
    default = search_points(pts, policy="aperture", options={"maps": {"search": "exhaustive"}})
    dense = search_points(pts, policy="aperture", options={"maps": {"search": "exhaustive", "residual_samples": 240}})  # fmt: skip
    assert default["exists"].sum() > 30
    np.testing.assert_array_equal(default["n_fixed_points"], dense["n_fixed_points"])
    both = default["exists"]
    np.testing.assert_allclose(default["y_hat"][both], dense["y_hat"][both], atol=1e-9)


def test_fixed_gr_mode_gives_the_orbit_of_the_energy_map():
    ours = fixed_points_at(
        KNOWN["k_hat"], energy_hat=KNOWN["energy_hat"], phi0_deg=KNOWN["phi0_deg"]
    )
    at_gr = search_points(np.array([[KNOWN["k_hat"], math.radians(KNOWN["phi0_deg"]), ours["gr"]]]), policy="aperture", energy_mode=1)  # fmt: skip
    assert at_gr["exists"][0]
    assert at_gr["orbit_energy_hat"][0] == pytest.approx(KNOWN["energy_hat"], abs=1e-8)
    assert at_gr["y_hat"][0] == pytest.approx(ours["y_hat"], abs=1e-8)
    assert at_gr["gr"][0] == pytest.approx(ours["gr"], abs=1e-12)


def test_newton_flags_a_real_asymmetric_fixed_point_beside_the_symmetric_one():
    # a 24^3 grid point where the paper's seeding converges to an asymmetric orbit first
    k_hat, phi0_deg, energy = 2 + 8 * 11 / 23, 45 + 35 * 1 / 23, 1.5 + 13.5 * 7 / 23
    out = fixed_points_at(k_hat, energy_hat=energy, phi0_deg=phi0_deg)
    assert out["newton_asymmetric"] and out["multiple_fixed_points"]
    assert out["n_fixed_points"] == 1 and out["found_by_exhaustive"]
    x_rel, y = out["paper_x_rel_hat"], out["paper_y_hat"]
    assert abs(x_rel) > 0.05
    # independent check on the scipy reference path: it closes and is pure grounded running
    nxt = poincare_map(
        x_rel, y, k_hat=k_hat, energy_hat=energy, phi0_deg=phi0_deg, path="reference"
    )
    assert nxt.status == "ok" and nxt.grounded_running
    assert abs(nxt.x_rel_hat - x_rel) < 1e-7 and abs(nxt.y_hat - y) < 1e-7
    # and it is not the symmetric one the exhaustive search reports
    assert abs(out["y_hat"] - y) > 1e-3 and out["x_rel_hat"] == 0.0


def test_fold_search_finds_a_close_pair_of_roots_between_two_samples():
    # a 100^3 grid point where two symmetric fixed points lie 0.063 apart, between two samples
    k_hat, phi0_deg, energy = 2 + 8 * 38 / 99, 45 + 35 * 44 / 99, 1.5 + 13.5 * 26 / 99
    point = np.array([[k_hat, math.radians(phi0_deg), energy]])
    without = search_points(point, policy="aperture", options={"maps": {"search": "exhaustive", "fold_iterations": 0}})  # fmt: skip
    with_fold = search_points(point, policy="aperture", options={"maps": {"search": "exhaustive"}})
    dense = search_points(point, policy="aperture", options={"maps": {"search": "exhaustive", "residual_samples": 300, "sample_spacing": "uniform", "fold_iterations": 0}})  # fmt: skip
    assert without["n_fixed_points"][0] == 0
    assert with_fold["n_fixed_points"][0] == dense["n_fixed_points"][0] == 2
    for y in (with_fold["y_hat"][0], with_fold["y_hat_other"][0]):
        res = symmetric_residual(
            y, k_hat=k_hat, energy_hat=energy, phi0_deg=phi0_deg, path="reference"
        )
        assert res.status == "ok" and res.rising and abs(res.residual) < 1e-7
    assert with_fold["y_hat"][0] == pytest.approx(dense["y_hat"][0], abs=1e-9)
    assert with_fold["y_hat_other"][0] == pytest.approx(dense["y_hat_other"][0], abs=1e-9)


def test_attack_policy_samples_with_its_own_count():
    point = np.array([[5.3, math.radians(49.85), 10.0]])
    att = search_points(point, policy="attack", options={"maps": {"search": "exhaustive", "residual_samples_attack": 40}})  # fmt: skip
    assert att["exists"][0] and att["n_residual_evaluations"][0] >= 40
    ref = fixed_point(5.3, energy_hat=10.0, policy="attack", alpha0_deg=49.85)
    assert ref.ok and att["y_hat"][0] == pytest.approx(ref.y_hat, abs=1e-7)
    assert att["attack_status"][0] == "not_searched"


def test_search_is_compiled_reads_the_cache_without_compiling(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from pipeline.maps.periodic import search_is_compiled

    search_points(np.array([[5.3, math.radians(65.0), 10.0]]), policy="aperture")
    assert search_is_compiled()
    # a fresh process with an empty cache folder: not compiled, and asking compiles nothing
    probe = (
        "from pipeline.maps.periodic import search_is_compiled; "
        "from pipeline.maps import search; "
        "print(search_is_compiled(), len(search.search_chunk_nb.signatures))"
    )
    cold = subprocess.run(
        [sys.executable, "-c", probe],
        env={**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path)},
        cwd=Path(__file__).resolve().parents[2],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert cold.returncode == 0, cold.stderr
    assert cold.stdout.split() == ["False", "0"]
