"""The Monte Carlo intervals: noise measured from the data, seeded draws, coverage of the truth."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.schemas import schema_problems
from pipeline.settings import load_settings
from pipeline.trial import load_trial
from pipeline.workflow import overlay
from pipeline.workflow.batch import process_trials
from pipeline.workflow.load import load_synchronized
from pipeline.workflow.outputs import ProcessResult
from pipeline.workflow.process import process_signals, trial_meta
from pipeline.workflow.run import summary_line
from pipeline.workflow.uncertainty import (
    STEP_CI_COLUMNS,
    TRIAL_CI_COLUMNS,
    UncertaintyPriors,
    cutoff_range,
    description_error,
    landmark_noise_sd_m,
    monte_carlo_draws,
    noise_model,
    plate_noise_sd,
    trial_uncertainty,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"
SETTINGS = load_settings()


@pytest.fixture(scope="module")
def examples():
    """The six example trials' synchronized signals, metadata and truth (synthetic, known)."""
    loaded = []
    for folder in sorted(p for p in EXAMPLES.iterdir() if (p / "trial.json").is_file()):
        trial = load_trial(folder)
        synced = load_synchronized(trial, SETTINGS, warnings=[])
        truth = json.loads((folder / "truth.json").read_text())
        loaded.append((synced.forces, synced.kinematics, trial_meta(trial, SETTINGS), truth))
    return loaded


def test_landmark_noise_from_dlt_residuals_matches_the_landmarks_own_high_frequency_noise(
    examples,
):
    _, kinematics, _, _ = examples[0]
    for name in ("hip_l", "toe_tip_r", "trunk_2", "knee_l"):
        sd = landmark_noise_sd_m(kinematics[f"residual_{name}"], fallback_m=0.0)
        x = kinematics[name]
        filled = kinematics[f"gap_filled_{name}"]
        second = x[2:] - 2 * x[1:-1] + x[:-2]
        clean = ~(filled[2:] | filled[1:-1] | filled[:-2])
        # white noise of s.d. s has second differences of s.d. s * sqrt(6); the 1 kHz
        # motion adds little. y and z are seen by one camera each, x by both (smaller).
        measured = np.nanstd(second[clean], axis=0) / math.sqrt(6)
        assert measured[1:] == pytest.approx([sd, sd], rel=0.25)
        assert measured[0] < sd


def test_plate_noise_is_the_spread_of_the_unloaded_samples_only():
    rng = np.random.default_rng(3)
    n = 400
    force = rng.normal(0.0, 0.002, (n, 3))
    force[150:260, 1] += 2.0 * np.sin(np.linspace(0, np.pi, 110))  # a stance
    moment = rng.normal(0.0, 1e-4, (n, 3))
    noise = plate_noise_sd(force, moment, threshold_n=0.03, sample_rate_hz=1000.0)
    assert noise.force_sd_n == pytest.approx([0.002] * 3, rel=0.15)
    assert noise.moment_sd_nm == pytest.approx([1e-4] * 3, rel=0.15)
    force[:, 1] += 1.0  # loaded throughout: nothing to measure
    assert plate_noise_sd(force, moment, threshold_n=0.03, sample_rate_hz=1000.0) is None


def test_cutoff_range_spans_the_set_cutoff_and_winters_proposal_widened():
    assert cutoff_range(30.0, 20.0, margin=0.2, nyquist_hz=500.0) == pytest.approx((16.0, 36.0))
    assert cutoff_range(30.0, math.nan, margin=0.2, nyquist_hz=500.0) == pytest.approx((24, 36))
    # never at or above the Nyquist frequency
    assert cutoff_range(60.0, 70.0, margin=0.2, nyquist_hz=80.0)[1] == pytest.approx(76.0)


def _model(examples, index=0):
    forces, kinematics, meta, _ = examples[index]
    point = process_signals(forces, kinematics, meta, settings=SETTINGS)
    priors = UncertaintyPriors.from_settings(SETTINGS)
    return point, noise_model(forces, kinematics, point.trial, settings=SETTINGS, priors=priors)


def test_a_draw_is_the_same_whatever_draws_run_with_it_and_the_seed_changes_it(examples):
    forces, kinematics, meta, _ = examples[0]
    _, model = _model(examples)
    common = dict(settings=SETTINGS, model=model, seed=11)
    together = monte_carlo_draws(forces, kinematics, meta, draws=range(4), **common)
    chunks = pd.concat(
        [
            monte_carlo_draws(forces, kinematics, meta, draws=[2, 3], **common),
            monte_carlo_draws(forces, kinematics, meta, draws=[0, 1], **common),
        ]
    ).sort_values("draw", ignore_index=True)
    pd.testing.assert_frame_equal(together, chunks)
    other = monte_carlo_draws(
        forces, kinematics, meta, draws=range(4), settings=SETTINGS, model=model, seed=12
    )
    assert not np.allclose(other["k_hat_step1"], together["k_hat_step1"])


def test_body_mass_share_of_psi_variance_is_the_analytic_one(examples):
    forces, kinematics, meta, _ = examples[1]
    point, _ = _model(examples, 1)
    mc = trial_uncertainty(forces, kinematics, meta, point, settings=SETTINGS, n_draws=60, seed=5)
    row = mc.summary[(mc.summary["step"] == 1) & (mc.summary["parameter"] == "psi")].iloc[0]
    # psi = F_mid / (m g): a mass error dm moves psi by -psi dm / m
    expected_sd = (
        row["estimate"] * float(SETTINGS["uncertainty"]["body_mass_sd_kg"]) / meta.body_mass_kg
    )
    assert math.sqrt(row["share_body_mass"]) * row["sd"] == pytest.approx(expected_sd, rel=0.3)
    for record in mc.summary.to_dict("records"):
        assert schema_problems(record, "uncertainty.schema.json") == []


def test_intervals_cover_the_truth_of_synthetic_trials_with_errors_drawn_from_the_priors(examples):
    # the fast version of benchmarks/bench_uncertainty.py (100 trials x 200 draws there)
    inside, widths = [], []
    for forces, kinematics, meta, truth in examples:
        offset, mass_error = description_error(
            kinematics.time, trial_id=meta.trial_id, settings=SETTINGS, seed=1
        )
        wrong = replace(meta, body_mass_kg=meta.body_mass_kg + mass_error)
        point = process_signals(forces, kinematics, wrong, settings=SETTINGS, com_offset_m=offset)
        mc = trial_uncertainty(
            forces, kinematics, wrong, point, settings=SETTINGS, n_draws=40, seed=2,
            com_offset_m=offset,
        )  # fmt: skip
        true = {(0, k): truth["trial"][k] for k in ("alpha0_deg", "phi0_deg")}
        true.update(
            {(s["step"], k): s[k] for s in truth["stances"] for k in ("k_hat", "psi", "gr")}
        )
        for row in mc.summary.itertuples():
            if (row.step, row.parameter) in true:
                inside.append(row.ci_low <= true[(row.step, row.parameter)] <= row.ci_high)
                if row.parameter == "k_hat":
                    widths.append((row.ci_high - row.ci_low) / 2 / row.estimate)
    assert len(inside) == 6 * 8
    # 95 % intervals: at most 5 of 48 outside would be ~1 in 100 for honest intervals
    # that covered only 90 %; and not trivially wide (k_hat's half-width ~5-7 %)
    assert np.mean(inside) >= 0.85
    assert np.median(widths) < 0.12


def test_a_batch_with_uncertainty_is_the_same_on_one_process_or_two_workers():
    folders = [EXAMPLES / "S2013_T002", EXAMPLES / "S2013_T004"]
    options = dict(settings=SETTINGS, progress=False, uncertainty=(3, 9))
    serial = process_trials(folders, backend="serial", **options)
    pooled = process_trials(folders, backend="pool", workers=2, **options)
    pd.testing.assert_frame_equal(serial.uncertainty, pooled.uncertainty)
    pd.testing.assert_frame_equal(serial.steps, pooled.steps)
    assert list(serial.steps.columns[-len(STEP_CI_COLUMNS) :]) == STEP_CI_COLUMNS
    assert list(serial.trials.columns[-len(TRIAL_CI_COLUMNS) :]) == TRIAL_CI_COLUMNS
    steps = serial.steps
    assert ((steps["k_hat_ci_low"] <= steps["k_hat"]) & (steps["k_hat"] <= steps["k_hat_ci_high"])).all()  # fmt: skip
    assert set(serial.uncertainty_draws) == {"S2013_T002", "S2013_T004"}


def test_without_uncertainty_the_tables_have_no_interval_columns():
    result = process_trials([EXAMPLES / "S2013_T003"], settings=SETTINGS, progress=False)
    assert result.uncertainty is None
    assert not any(c.endswith(("_ci_low", "_ci_high")) for c in result.steps.columns)


def test_the_summary_line_names_the_trials_with_warnings_and_their_diagnostics():
    trials = pd.DataFrame(
        {
            "trial_id": ["A", "B", "C"],
            "accepted": [True, True, False],
            "warnings": ["", "plate 2: kinematic toe touch-down differs by +6.0 ms", None],
            "diagnostic_warnings": [
                "plate 1: grf_point_along_m = 0.009 > 0.005; plate 2: takeoff_difference_s = 0.03 > 0.02",
                "",
                None,
            ],
        }
    )
    empty = pd.DataFrame(columns=["trial_dir", "trial_id", "error"])
    line = summary_line(ProcessResult(pd.DataFrame(), trials, empty, {}))
    assert line == (
        "3 trials processed (2 accepted), 0 failed; warnings in 2: "
        "A (grf_point_along_m, takeoff_difference_s), B (1 other)"
    )
    clean = trials.assign(warnings="", diagnostic_warnings="")
    assert summary_line(ProcessResult(pd.DataFrame(), clean, empty, {})).endswith("0 failed")


def test_overlay_points_get_intervals_and_the_share_of_draws_in_the_periodic_domain():
    points = pd.DataFrame(
        {"trial_id": ["T"], "animal_id": ["A"], "k_hat": [5.3], "phi0_deg": [65.0], "gr": [3.21]}
    )
    trials = pd.DataFrame(
        {
            "trial_id": ["T"],
            **{
                f"{p}_ci_{e}": [v]
                for p in ("k_hat_mean", "phi0_deg", "gr_mean")
                for e, v in (("low", 1.0), ("high", 2.0))
            },
        }
    )
    # one draw at a periodic solution (the maps' doctest point), one where none exists
    draws = pd.DataFrame(
        {"k_hat_mean": [5.3, 2.0], "phi0_deg": [65.0, 45.0], "gr_mean": [3.2128040426, 1.0]}
    )
    out = overlay.with_uncertainty(points, trials, {"T": draws})
    assert out["draws_inside_share"].tolist() == [0.5]
    assert out[["k_hat_ci_low", "gr_ci_high"]].iloc[0].tolist() == [1.0, 2.0]

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    overlay.draw_error_bars(ax, out)
    assert len(ax.containers) == 1
    overlay.draw_error_bars(ax, points)  # no intervals: nothing drawn
    assert len(ax.containers) == 1
    plt.close(fig)


def test_the_check_figure_shows_the_warnings_under_it():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.workflow.figures import draw_warnings

    fig = plt.figure()
    draw_warnings(fig, pd.Series({"warnings": "", "diagnostic_warnings": "plate 1: x = 2 > 1"}))
    assert "diagnostics: plate 1: x = 2 > 1" in fig._supxlabel.get_text()
    quiet = plt.figure()
    draw_warnings(quiet, pd.Series({"warnings": np.nan, "diagnostic_warnings": ""}))
    assert quiet._supxlabel is None
    plt.close("all")


def test_uncertainty_csv_is_written_with_a_monte_carlo_and_removed_by_a_run_without(tmp_path):
    from pipeline.workflow.outputs import write_outputs
    from pipeline.workflow.uncertainty import UNCERTAINTY_COLUMNS

    empty = pd.DataFrame()
    failed = pd.DataFrame(columns=["trial_dir", "trial_id", "error"])
    table = pd.DataFrame([dict.fromkeys(UNCERTAINTY_COLUMNS, 1.0)])
    write_outputs(ProcessResult(empty, empty, failed, {}, uncertainty=table), tmp_path)
    assert list(pd.read_csv(tmp_path / "uncertainty.csv").columns) == UNCERTAINTY_COLUMNS
    write_outputs(ProcessResult(empty, empty, failed, {}), tmp_path)
    assert not (tmp_path / "uncertainty.csv").exists()
