"""Statistics: Table 1 correlations and Table 2 regressions against independent computations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.workflow import stats


def _paper_like_tables(seed: int = 1, n_animals: int = 4, trials_per_animal: int = 5):
    """Trials whose parameters follow Table 2's regressions with known scatter."""
    rng = np.random.default_rng(seed)
    trial_rows, step_rows = [], []
    for a in range(n_animals):
        for t in range(trials_per_animal):
            trial_id = f"A{a}T{t}"
            gr_steps = rng.uniform(0.9, 2.0) + rng.normal(0, 0.05, 2)
            gr_mean = gr_steps.mean()
            step_rows += [
                {
                    "trial_id": trial_id,
                    "step": s + 1,
                    "gr": g,
                    "k_hat": 1.21 * g + 3.24 + rng.normal(0, 0.4),
                    "psi": 0.27 * g + 0.883 + rng.normal(0, 0.05),
                }
                for s, g in enumerate(gr_steps)
            ]
            phi_leg0 = 15.46 * gr_mean + 38.4 + rng.normal(0, 2)
            trial_rows.append(
                {
                    "trial_id": trial_id,
                    "animal_id": f"A{a}",
                    "alpha0_deg": rng.normal(57.6, 3.4),
                    "phi_leg0_deg": phi_leg0,
                    "phi0_deg": 10.12 * gr_mean + 49.2 + rng.normal(0, 1.5),
                    "accepted": t != 0 or a != 0,  # one rejected trial must be left out
                }
            )
    return pd.DataFrame(step_rows), pd.DataFrame(trial_rows)


def test_trial_level_table_uses_two_step_means_and_only_accepted_trials():
    steps, trials = _paper_like_tables()
    table = stats.trial_level_table(steps, trials)
    assert "A0T0" not in set(table.trial_id)
    assert len(table) == len(trials) - 1
    expected = steps[steps.trial_id == "A1T2"][["k_hat", "psi", "gr"]].mean()
    row = table.set_index("trial_id").loc["A1T2"]
    np.testing.assert_allclose(
        row[["k_hat", "psi", "gr"]].to_numpy(dtype=float), expected.to_numpy(), rtol=1e-12
    )


def test_correlations_match_numpy_and_use_stances_only_for_gr_k_hat():
    steps, trials = _paper_like_tables()
    result = stats.compute_statistics(steps, trials)
    corr = result.correlations.set_index(["a", "b"])
    gr_k = corr.loc[("k_hat", "gr")]
    accepted_steps = result.step_table
    assert gr_k.level == "step" and gr_k.n == len(accepted_steps)
    assert gr_k.r == pytest.approx(
        np.corrcoef(accepted_steps.k_hat, accepted_steps.gr)[0, 1], abs=1e-12
    )
    phi = corr.loc[("phi0_deg", "gr")]
    assert phi.level == "trial" and phi.n == len(result.trial_table)
    assert phi.r == pytest.approx(
        np.corrcoef(result.trial_table.phi0_deg, result.trial_table.gr)[0, 1], abs=1e-12
    )
    assert phi.mark == "**"  # a strong built-in relation over 19 trials


def test_correlation_matrix_is_symmetric_with_ones_on_the_diagonal():
    steps, trials = _paper_like_tables()
    matrix = stats.compute_statistics(steps, trials).correlation_matrix
    values = matrix.to_numpy()
    assert (np.diag(values) == "1").all()
    assert (values == values.T).all()


def test_regressions_recover_the_generating_slopes_and_match_polyfit():
    steps, trials = _paper_like_tables(seed=3, n_animals=6, trials_per_animal=8)
    result = stats.compute_statistics(steps, trials)
    table = result.regressions.set_index("model")
    assert len(table) == len(stats.PAPER_REGRESSIONS)
    k = table.loc["k̂–GR"]
    slope, intercept = np.polyfit(result.step_table.gr, result.step_table.k_hat, 1)
    assert k.slope == pytest.approx(slope, rel=1e-10) and k.intercept == pytest.approx(
        intercept, rel=1e-10
    )
    assert k.slope == pytest.approx(1.21, abs=0.3)
    phi = table.loc["φ0–GR"]
    assert phi.slope == pytest.approx(10.12, abs=1.5)
    assert 0 < phi.r_squared <= 1 and phi.p_value < 1e-3


def test_mixed_model_removes_between_animal_confounding_that_biases_ols():
    # Within each animal y rises with slope 1 in x; animals with larger x have much
    # lower y (a between-animal effect). OLS mixes the two; the random intercept does not.
    rng = np.random.default_rng(7)
    rows = []
    for a in range(8):
        x_centre = a * 1.0
        offset = -3.0 * x_centre
        for _ in range(12):
            x = x_centre + rng.uniform(-0.5, 0.5)
            rows.append({"animal_id": f"A{a}", "x": x, "y": 1.0 * x + offset + rng.normal(0, 0.05)})
    data = pd.DataFrame(rows).rename(columns={"x": "gr", "y": "k_hat"})
    fit = stats.fit_regression(data, "k_hat", "gr", level="step")
    assert fit.slope < 0  # OLS is dominated by the between-animal trend
    assert fit.mixed_status in {"ok", "not_converged"}
    assert fit.mixed_slope == pytest.approx(1.0, abs=0.1)
    assert fit.mixed_animal_sd > 1.0


def test_outputs_are_written_as_csv_markdown_and_latex(tmp_path):
    steps, trials = _paper_like_tables()
    written = stats.write_statistics(stats.compute_statistics(steps, trials), tmp_path)
    names = {p.name for p in written}
    assert {
        "table1_correlations.md",
        "table1_correlations.tex",
        "table2_regressions.md",
        "table2_regressions.tex",
        "regressions.csv",
    } <= names
    md = (tmp_path / "table2_regressions.md").read_text()
    assert "k̂–GR" in md and "MixedLM" in md
    tex = (tmp_path / "table2_regressions.tex").read_text()
    assert r"\begin{tabular}" in tex and r"\toprule" in tex
    back = pd.read_csv(tmp_path / "regressions.csv")
    assert list(back.model) == [m for m in back.model] and len(back) == 8


def test_missing_column_is_a_data_error_naming_it():
    steps, trials = _paper_like_tables()
    with pytest.raises(stats.DataError, match="phi0_deg"):
        stats.compute_statistics(steps, trials.drop(columns="phi0_deg"))


def test_mixed_model_is_not_identifiable_with_one_observation_per_animal():
    data = pd.DataFrame(
        {
            "animal_id": ["A", "B", "C", "D"],
            "gr": [1.0, 1.4, 1.7, 2.0],
            "k_hat": [4.4, 4.9, 5.3, 5.6],
        }
    )
    fit = stats.fit_regression(data, "k_hat", "gr", level="trial")
    assert fit.mixed_status == "not_identifiable"
    assert np.isnan(fit.mixed_slope) and np.isfinite(fit.slope)
