"""Summary numbers of pipeline/maps/summary.py on a hand-built 2 x 2 x 2 map, computed by hand."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pipeline.maps.summary import format_summary, stability_statistics, summarize


def test_summary_of_the_hand_built_map_matches_hand_computation(tiny_map, tiny_attack_map):
    s = summarize(tiny_map, attack_ds=tiny_attack_map)
    assert s["n_points"] == 8 and s["n_periodic"] == 4
    assert s["n_periodic_paper_seeding"] == 3
    assert (
        s["n_periodic_exhaustive"] == 4
        and s["n_added_by_exhaustive"] == 1
        and s["n_paper_only"] == 0
    )
    assert s["fraction_periodic"] == 0.5
    assert (s["psi_min"], s["psi_max"]) == (1.1, 1.7)
    assert s["psi_share_below_1_6"] == 0.75
    assert (s["gr_min"], s["gr_max"]) == (1.0, 4.0)
    # periodic points at energies 10, 10, 5, 10
    assert s["energy_min_periodic"] == 5.0
    assert (s["td_angle_min_deg"], s["td_angle_max_deg"]) == (48.0, 61.0)
    assert (
        s["stability_shares"]["unstable_spiral"] == 0.75 and s["stability_shares"]["saddle"] == 0.25
    )
    assert s["stability_shares"]["stable_node"] == 0.0
    assert s["abs_lambda_mean"]["unstable_spiral"] == pytest.approx(1.1)
    assert s["abs_lambda_sd"]["unstable_spiral"] == pytest.approx(0.1)
    assert s["abs_lambda_mean"]["saddle"] == 1.5 and s["abs_lambda_sd"]["saddle"] is None
    assert s["n_multiple_fixed_points"] == 1
    att = s["attack_on_orbits"]
    assert att["stability_shares"]["saddle"] == 0.5
    assert att["abs_lambda_mean"]["saddle"] == 25.0
    assert att["abs_lambda_sd"]["saddle"] == pytest.approx(math.sqrt(50.0))
    # volumes in axis units: (4-2)(60-50)(10-5) * 4/8 = 50 and (4-2)(70-40)(10-5) * 1/8 = 37.5
    assert s["periodic_volume_axis_units"] == 50.0
    assert s["attack_map"]["periodic_volume_axis_units"] == 37.5
    assert s["fixed_attack_volume_ratio"] == pytest.approx(50.0 / 37.5)
    json.dumps(s)  # JSON-ready
    assert "fraction_periodic: 0.5" in format_summary(s)


def test_other_psi_threshold_gets_its_own_key(tiny_map):
    s = summarize(tiny_map, psi_share_threshold=1.15)
    assert s["psi_share_below_1_15"] == 0.25


def test_stability_statistics_ignores_unclassified_points():
    out = stability_statistics(["", "saddle"], [float("nan"), 2.0])
    assert out["n"] == 1 and out["stability_shares"]["saddle"] == 1.0


def test_summary_does_not_count_a_search_the_map_did_not_run(tiny_map):
    # an exhaustive-only map: the paper seeding's status is not_searched everywhere and its
    # found_by_paper is False everywhere, which must not read as "the paper found nothing"
    shape = tiny_map["exists"].shape
    dims = tiny_map["exists"].dims
    exhaustive_only = tiny_map.assign(
        paper_status=(dims, np.full(shape, "not_searched")),
        exhaustive_status=(dims, np.where(tiny_map["exists"].values, "ok", "no_sign_change")),
        found_by_paper=(dims, np.zeros(shape, dtype=bool)),
    )
    s = summarize(exhaustive_only)
    assert s["n_periodic_exhaustive"] == 4 and s["n_periodic"] == 4
    for key in ("n_periodic_paper_seeding", "n_added_by_exhaustive", "n_paper_only",
                "n_newton_asymmetric", "n_newton_extra"):  # fmt: skip
        assert s[key] is None, key
    assert "n_periodic_paper_seeding: -" in format_summary(s)


def test_summary_counts_the_paper_seeding_when_it_ran_somewhere(tiny_map):
    shape = tiny_map["exists"].shape
    dims = tiny_map["exists"].dims
    status = np.full(shape, "newton_diverged")
    both = tiny_map.assign(paper_status=(dims, status))
    s = summarize(both)
    assert s["n_periodic_paper_seeding"] == 3 and s["n_added_by_exhaustive"] == 1
