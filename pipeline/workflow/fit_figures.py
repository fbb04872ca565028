"""The stance fits drawn over the measured GRF (``--fits``; :mod:`pipeline.workflow.fits`).

- per trial (:func:`draw_fitted_grf`): a layer on the check figure's force panel, each
  stance's fitted vertical and fore–aft GRF of the preferred model over its (shaded) fit window;
- per batch (:func:`fitted_grf_figure`, ``figures/grf_fitted.png``): measured and fitted GRF
  normalised to stance duration, mean ± s.d. over the fitted stances, one line per model (the
  paper's Fig. 2A with the templates beside the birds), and below each panel every model's
  misfit (fitted − measured, mean ± s.d. over the stances).

Drawn from ``fits.csv``, ``fits/<trial_id>.parquet`` and the per-trial series only.
:mod:`pipeline.workflow.figures` calls these (so this module does not import it).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.fileio import atomic_path

MODEL_COLOURS = {"conservative": "tab:blue", "lengthening": "tab:orange", "stiffness": "tab:green"}


def draw_fitted_grf(ax, fits: pd.DataFrame | None, curves: pd.DataFrame | None, weight_n: float):
    """Draw each stance's preferred fit (black; vertical dashed, fore–aft dotted, in body weights)
    and its fit window (shaded) on ``ax``, labelled for the caller's legend.

    Parameters
    ----------
    ax : matplotlib Axes
        The check figure's force panel (time in s, GRF in body weights).
    fits : DataFrame or None
        The trial's rows of ``fits.csv``; nothing is drawn without them.
    curves : DataFrame or None
        The trial's ``fits/<trial_id>.parquet``.
    weight_n : float
        The body weight (N).
    """
    if fits is None or curves is None or not len(fits) or not len(curves):
        return
    shaded = fore_aft_labelled = False
    preferred = fits.loc[fits["preferred"].astype(bool), ["plate", "model", "k_hat", "rms_grf_bw"]]
    for row in preferred.itertuples():
        mine = curves[(curves["plate"] == row.plate) & (curves["model"] == row.model)]
        if not len(mine):
            continue
        t = mine["time_s"].to_numpy()
        ax.axvspan(t[0], t[-1], color="gold", alpha=0.12, lw=0, zorder=0,
                   label=None if shaded else "fit windows (every contact on a plate)")  # fmt: skip
        shaded = True
        label = f"fit plate {row.plate} vertical: {row.model}, k̂ {row.k_hat:.2f}, RMS {row.rms_grf_bw:.3f} BW"  # fmt: skip
        ax.plot(
            t, mine["fitted_y_n"] / weight_n, color="black", lw=1.0, ls=(0, (4, 2)), label=label
        )
        ax.plot(t, mine["fitted_x_n"] / weight_n, color="black", lw=1.0, ls=":",
                label=None if fore_aft_labelled else "fits fore–aft")  # fmt: skip
        fore_aft_labelled = True


def normalized_fitted_forces(
    steps: pd.DataFrame,
    series_by_trial: dict[str, pd.DataFrame],
    fits: pd.DataFrame,
    fit_series: dict[str, pd.DataFrame],
    weights_n: dict[str, float],
    *,
    n_points: int = 101,
) -> dict[str, dict[str, np.ndarray]]:
    """Measured and fitted GRF of every fitted stance on 0–100 % of its stance (TD to TO).

    Samples outside a stance's fit window are NaN, so the measured and the fitted curves are
    compared on the same samples.

    Returns
    -------
    dict
        ``"measured"`` and each model → ``{"vertical", "fore_aft"}``, arrays of shape
        (n_stances, n_points) in body weights; ``"percent"`` → the grid.
    """
    percent = np.linspace(0.0, 100.0, n_points)
    out: dict[str, dict[str, list]] = {}
    ok = fits[fits["status"] == "ok"]
    for (trial_id, plate), group in ok.groupby(["trial_id", "plate"], sort=False):
        step = steps[(steps["trial_id"] == trial_id) & (steps["plate"] == plate)]
        series, curves = series_by_trial.get(trial_id), fit_series.get(trial_id)
        if not len(step) or series is None or curves is None:
            continue
        td, to = float(step["touchdown_s"].iloc[0]), float(step["takeoff_s"].iloc[0])
        weight = weights_n[trial_id]
        first = group.iloc[0]
        t = series["time_s"].to_numpy()
        inside = (t >= first.window_start_s - 1e-9) & (t <= first.window_end_s + 1e-9)
        stance_percent = (t[inside] - td) / (to - td) * 100.0

        def resample(x, values):
            grid = np.interp(percent, x, values, left=np.nan, right=np.nan)
            grid[(percent < x[0]) | (percent > x[-1])] = np.nan
            return grid

        measured = out.setdefault("measured", {"vertical": [], "fore_aft": []})
        measured["vertical"].append(
            resample(stance_percent, series[f"force_p{plate}_y_n"].to_numpy()[inside] / weight)
        )
        measured["fore_aft"].append(
            resample(stance_percent, series[f"force_p{plate}_x_n"].to_numpy()[inside] / weight)
        )
        for row in group.itertuples():
            mine = curves[(curves["plate"] == plate) & (curves["model"] == row.model)]
            x = (mine["time_s"].to_numpy() - td) / (to - td) * 100.0
            model = out.setdefault(row.model, {"vertical": [], "fore_aft": []})
            model["vertical"].append(resample(x, mine["fitted_y_n"].to_numpy() / weight))
            model["fore_aft"].append(resample(x, mine["fitted_x_n"].to_numpy() / weight))
    result = {
        name: {k: np.array(v).reshape(-1, n_points) for k, v in curves.items()}
        for name, curves in out.items()
    }
    result["percent"] = percent
    return result


def _nan_mean_sd(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # percent bins outside every stance's window are NaN on purpose
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(values, axis=0), np.nanstd(values, axis=0)


def fitted_grf_figure(
    steps: pd.DataFrame,
    series_by_trial: dict[str, pd.DataFrame],
    trials: pd.DataFrame,
    fits: pd.DataFrame,
    fit_series: dict[str, pd.DataFrame],
    destination: str | os.PathLike,
    *,
    gravity_m_s2: float,
) -> Path:
    """Fig. 2A with the templates: measured vs fitted normalised GRF, mean ± s.d. (PNG).

    Parameters
    ----------
    steps, trials : DataFrame
        ``steps.csv`` and ``trials.csv``.
    series_by_trial : dict of DataFrame
        The per-trial series.
    fits : DataFrame
        ``fits.csv``.
    fit_series : dict of DataFrame
        ``fits/<trial_id>.parquet`` per trial.
    destination : path-like
    gravity_m_s2 : float
    """
    # matplotlib (heavy) loads only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    weights = {
        r.trial_id: float(r.body_mass_kg) * gravity_m_s2 for r in trials.itertuples(index=False)
    }
    curves = normalized_fitted_forces(steps, series_by_trial, fits, fit_series, weights)
    percent = curves.pop("percent")
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True,
                             gridspec_kw={"height_ratios": [3, 2]}, sharex=True)  # fmt: skip
    preferred = fits[fits["preferred"].astype(bool)]["model"].value_counts()
    for column, key, name in ((0, "vertical", "vertical"), (1, "fore_aft", "fore–aft")):
        ax, residual_ax = axes[0, column], axes[1, column]
        measured = curves.get("measured", {}).get(key)
        if measured is not None and len(measured):
            mean, sd = _nan_mean_sd(measured)
            ax.fill_between(percent, mean - sd, mean + sd, color="grey", alpha=0.3, lw=0)
            ax.plot(percent, mean, color="black", lw=2.2, label=f"measured (n = {len(measured)} stances), ± 1 s.d.")  # fmt: skip
        for model, colour in MODEL_COLOURS.items():
            values = curves.get(model, {}).get(key)
            if values is None or not len(values):
                continue
            wins = int(preferred.get(model, 0))
            ax.plot(percent, _nan_mean_sd(values)[0], color=colour, lw=1.4,
                    label=f"{model} fit (preferred in {wins})")  # fmt: skip
            if measured is not None and values.shape == measured.shape:
                # the models differ by less than a line width: their misfit, stance by stance
                residual, spread = _nan_mean_sd(values - measured)
                residual_ax.plot(percent, residual, color=colour, lw=1.4, label=model)
                residual_ax.fill_between(percent, residual - spread, residual + spread,
                                         color=colour, alpha=0.12, lw=0)  # fmt: skip
        ax.axhline(0, color="black", lw=0.5)
        ax.set_ylabel(f"{name} GRF (body weights)")
        ax.set_title(f"{name.capitalize()} GRF: measured and fitted templates")
        ax.legend(fontsize=7)
        residual_ax.axhline(0, color="black", lw=0.5)
        residual_ax.set_xlabel("stance (% of TD to TO; each stance over its fit window)")
        residual_ax.set_ylabel("fitted − measured (BW), mean ± s.d.")
        residual_ax.legend(fontsize=7)
    with atomic_path(Path(destination)) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return Path(destination)
