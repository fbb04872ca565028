"""The experiment over a saved map on the scan engine: lookup, chunk independence, resume, summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.perturb.experiment import RunOptions, steps_to_fall
from pipeline.perturb.map_scan import perturbation_options, perturbation_scan
from pipeline.perturb.rules import rules_from_settings
from pipeline.perturb.scan_eval import evaluate_chunk
from pipeline.perturb.summary import summarize_dataset
from pipeline.scan import load_scan, make_grid, resolve_evaluator, run_scan, scan_metadata
from pipeline.settings import default_settings

BINS = [(50, 50), (25, 49), (15, 24), (1, 14), (0, 0)]


@pytest.fixture(scope="module")
def settings():
    return default_settings()


@pytest.fixture(scope="module")
def small_map(tmp_path_factory, settings):
    """A 3 x 3 x 3 fixed-aperture map of fixed points, made with the scan engine."""
    folder = tmp_path_factory.mktemp("map")
    grid = make_grid(k_hat=(4.0, 7.0), angle_deg=(55.0, 70.0), energy_hat=(6.0, 12.0), counts=3)
    spec = resolve_evaluator("fixed-point", settings=settings)
    report = run_scan(
        grid, spec, out=folder / "map.nc", settings=settings, backend="serial", progress=False
    )
    return report.out


@pytest.fixture(scope="module")
def perturbed(small_map, tmp_path_factory, settings):
    out = tmp_path_factory.mktemp("perturb") / "perturb.nc"
    report = perturbation_scan(
        small_map, out=out, settings=settings, backend="serial", progress=False
    )
    return report, load_scan(out)


def test_runs_only_at_the_maps_periodic_points(small_map, perturbed):
    _, ds = perturbed
    status = load_scan(small_map)["status"].values
    np.testing.assert_array_equal(ds["periodic"].values, status == "ok")
    assert ds["periodic"].values.sum() >= 5
    assert (ds["steps_down_up"].values[~ds["periodic"].values] == -1).all()
    assert (ds["fall_reason_up_down"].values[~ds["periodic"].values] == "not_run").all()


def test_each_point_matches_the_single_point_api(perturbed, settings):
    _, ds = perturbed
    rules = rules_from_settings(settings["perturb"])
    options = RunOptions.from_settings(settings)
    index = np.argwhere(ds["periodic"].values)
    for i, j, k in index[:: max(1, len(index) // 4)]:
        k_hat, phi0, energy = (
            float(ds[d].values[n])
            for d, n in zip(("k_hat", "phi0_deg", "energy_hat"), (i, j, k), strict=True)
        )
        for order in ("down-up", "up-down"):
            r = steps_to_fall(
                k_hat, energy_hat=energy, phi0_deg=phi0, order=order, rules=rules, options=options
            )
            s = order.replace("-", "_")
            assert ds[f"steps_{s}"].values[i, j, k] == r.steps
            assert ds[f"fall_reason_{s}"].values[i, j, k] == (r.fall_reason or "")
            assert ds[f"first_flight_step_{s}"].values[i, j, k] == (r.first_flight_step or -1)


def test_result_does_not_depend_on_the_chunking(small_map, settings):
    grid = scan_metadata(load_scan(small_map))["grid"]
    points = grid.points()
    options = perturbation_options(small_map, settings)
    whole = evaluate_chunk(points, policy="aperture", options=options)
    parts = [
        evaluate_chunk(points[a:b], policy="aperture", options=options)
        for a, b in ((0, 10), (10, 27))
    ]
    for name, values in whole.items():
        np.testing.assert_array_equal(values, np.concatenate([p[name] for p in parts]))


def test_resume_reuses_every_chunk_and_gives_the_same_dataset(small_map, perturbed, settings):
    report, ds = perturbed
    again = perturbation_scan(
        small_map, out=report.out, settings=settings, backend="serial", progress=False
    )
    assert again.n_computed == 0 and again.n_reused == report.n_chunks
    ds2 = load_scan(again.out)
    for name in ds.data_vars:
        np.testing.assert_array_equal(ds[name].values, ds2[name].values)


def test_changed_rule_refuses_to_mix_with_old_chunks(small_map, perturbed, settings):
    report, _ = perturbed
    changed = settings.with_overrides({"perturb": {"leading_leg_unloads": "swing"}})
    with pytest.raises(DataError):
        perturbation_scan(
            small_map, out=report.out, settings=changed, backend="serial", progress=False
        )


def test_attack_runs_on_an_aperture_map_use_each_orbits_touchdown_angle(
    small_map, tmp_path, settings
):
    report = perturbation_scan(
        small_map,
        out=tmp_path / "attack.nc",
        settings=settings,
        policy="attack",
        backend="serial",
        progress=False,
    )
    ds = load_scan(report.out)
    td = load_scan(small_map)["td_angle_deg"].values
    periodic = ds["periodic"].values
    np.testing.assert_allclose(ds["angle_run_deg"].values[periodic], td[periodic])
    summary = summarize_dataset(ds, bins=BINS)
    assert summary["policy"] == "attack"
    # the paper: step-up/step-down never reaches the touch-down condition with fixed attack
    assert summary["orders"]["up-down"]["never_touched_down_share"] == 1.0


def test_summary_counts_add_up(perturbed):
    _, ds = perturbed
    summary = summarize_dataset(ds, bins=BINS)
    n = int(ds["periodic"].values.sum())
    assert summary["n_periodic"] == n
    for order, s in summary["orders"].items():
        assert s["n_runs"] == n
        assert sum(b["count"] for b in s["bins"].values()) + s["unbinned"] == n
        steps = ds[f"steps_{order.replace('-', '_')}"].values[ds["periodic"].values]
        assert s["bins"]["50"]["count"] == int((steps == 50).sum())
        assert sum(s["fall_reasons"].values()) == int((steps < 50).sum())
        assert 0.0 <= s["flight_share"] <= 1.0


def test_zero_height_fixed_aperture_survives_at_every_periodic_point(small_map, tmp_path, settings):
    report = perturbation_scan(
        small_map,
        out=tmp_path / "zero.nc",
        settings=settings,
        height_fraction=0.0,
        backend="serial",
        progress=False,
    )
    ds = load_scan(report.out)
    periodic = ds["periodic"].values
    assert (ds["steps_down_up"].values[periodic] == 50).all()
    assert (ds["first_flight_step_down_up"].values[periodic] == -1).all()


def test_a_changed_map_file_is_refused(small_map, tmp_path, settings):
    import shutil

    copy = tmp_path / "map.nc"
    shutil.copy(small_map, copy)
    options = perturbation_options(copy, settings)
    with open(copy, "ab") as handle:
        handle.write(b"\0")
    points = np.array([[4.0, math.radians(55.0), 6.0]])
    with pytest.raises(DataError, match="changed"):
        evaluate_chunk(points, policy="aperture", options=options)


def test_rule_sensitivity_baseline_matches_the_scan_and_a_rule_bites(
    small_map, perturbed, settings
):
    from pipeline.perturb.sensitivity import rule_sensitivity, sensitivity_table

    _, ds = perturbed
    variants = {"defaults": {}, "no flight": {"allow_flight": False}}
    results = rule_sensitivity(small_map, settings=settings, variants=variants)
    expected = summarize_dataset(ds, bins=BINS)["orders"]
    for order in ("down-up", "up-down"):
        assert results["defaults"][order]["bins"] == expected[order]["bins"]
        assert results["defaults"][order]["fall_reasons"] == expected[order]["fall_reasons"]
        flown = round(expected[order]["flight_share"] * expected[order]["n_runs"])
        assert results["no flight"][order]["fall_reasons"].get("flight_not_allowed", 0) == flown
    table = sensitivity_table(results)
    assert table.count("\n") == 1 + 2 * 2


def test_a_scan_without_fixed_points_is_a_one_line_data_error(tmp_path, settings):
    grid = make_grid(k_hat=(4.0, 7.0), angle_deg=(55.0, 70.0), energy_hat=(6.0, 12.0), counts=2)
    spec = resolve_evaluator("admissible")
    admissible = run_scan(
        grid, spec, out=tmp_path / "adm.nc", settings=settings, backend="serial", progress=False
    )
    options = perturbation_options(admissible.out, settings)
    with pytest.raises(DataError, match="no fixed-point variables"):
        evaluate_chunk(grid.points(), policy="aperture", options=options)
