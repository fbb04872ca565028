"""Summary numbers of pipeline/maps/summary.py on a hand-built 2 x 2 x 2 map, computed by hand."""

from __future__ import annotations

import json
import math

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
