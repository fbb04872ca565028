"""The stance fits' figures: measured and fitted GRF normalised to stance on the same samples."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.workflow.fit_figures import fitted_grf_figure, normalized_fitted_forces


def _batch():
    t = np.arange(0.0, 0.3, 0.001)
    td, to = 0.05, 0.25
    half_sine = np.where((t >= td) & (t <= to), np.sin(np.pi * (t - td) / (to - td)), 0.0)
    weight = 2.0
    series = pd.DataFrame(
        {"time_s": t, "force_p1_y_n": 1.5 * weight * half_sine, "force_p1_x_n": 0.0 * t}
    )
    steps = pd.DataFrame({"trial_id": ["T"], "plate": [1], "touchdown_s": [td], "takeoff_s": [to]})
    window = (t >= 0.1) & (t <= to)  # the window starts at 25 % of stance
    curves = pd.DataFrame(
        {
            "time_s": t[window],
            "step": 1,
            "plate": 1,
            "model": "conservative",
            "fitted_x_n": 0.0,
            "fitted_y_n": 0.9 * series["force_p1_y_n"].to_numpy()[window],
        }
    )
    fits = pd.DataFrame(
        {
            "trial_id": ["T"],
            "plate": [1],
            "model": ["conservative"],
            "status": ["ok"],
            "preferred": [True],
            "window_start_s": [t[window][0]],
            "window_end_s": [t[window][-1]],
        }
    )
    trials = pd.DataFrame({"trial_id": ["T"], "body_mass_kg": [weight / 9.81]})
    return steps, {"T": series}, fits, {"T": curves}, trials, weight


def test_measured_and_fitted_forces_share_the_fit_windows_samples():
    steps, series, fits, curves, _, weight = _batch()
    out = normalized_fitted_forces(steps, series, fits, curves, {"T": weight})
    percent = out["percent"]
    measured = out["measured"]["vertical"][0]
    fitted = out["conservative"]["vertical"][0]
    assert np.isnan(measured[percent < 25.0]).all() and np.isnan(fitted[percent < 25.0]).all()
    inside = percent >= 25.5
    expected = 1.5 * np.sin(np.pi * percent[inside] / 100.0)
    np.testing.assert_allclose(measured[inside], expected, atol=1e-3)
    np.testing.assert_allclose(fitted[inside], 0.9 * measured[inside], rtol=1e-9)


def test_the_batch_figure_is_written(tmp_path):
    steps, series, fits, curves, trials, _ = _batch()
    path = fitted_grf_figure(steps, series, trials, fits, curves, tmp_path / "f.png",
                             gravity_m_s2=9.81)  # fmt: skip
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
