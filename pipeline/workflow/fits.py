"""Templates fitted to each stance of a processed trial: the rows of ``fits.csv`` and the fitted GRF.

Each model of the BSLIP family (:mod:`pipeline.bslip.family.fit`: ``conservative``,
``lengthening``, ``stiffness``) is fitted by least squares to each plate stance of a trial, from
the fused CoM state at the start of the stance's **fit window**, with the other plate's measured
GRF as a known input. The window is where the other leg's force is known:

- ``"on_plate"`` (default): the stance inside the CoM fusion window, where every ground contact
  is on a plate (:func:`pipeline.method.stances.on_plate_window`). The first stance's window
  starts at the take-off of the previous (off-plate) foot, the second's ends at the touch-down
  of the next (off-plate) foot; the TD angle and the rest-length guess still come from the
  leg's own touch-down;
- ``"stance"``: the whole stance (TD to TO). The off-plate foot's force is then missing from the
  input (the other plate reads zero), so the fitted leg must carry the whole body weight in
  those double supports: its stiffness and lengthening come out biased (docs/bslip_family.md,
  measured on synthetic truth). For comparison only.

One row per stance and model (``data_schemas/fits.schema.json``): the fitted parameters in SI
with their 95 % half-intervals from the fit's Jacobian, k̂, the RMS GRF residual in body weights,
the RMS CoM residual, AIC and BIC with the number of parameters on the effective number of
independent residuals (:func:`pipeline.bslip.family.fit.compare_models`), which model the BIC prefers,
and a status (:data:`pipeline.bslip.family.fit.STATUSES`; a stance that cannot be fitted is a
status, never an exception). The paper's midstance estimates of the same stance (``steps.csv``)
stand beside them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from pipeline.bslip.family import fit as fit_stage
from pipeline.schemas import schema_problems

#: Fit windows (see the module docstring).
WINDOWS = ("on_plate", "stance")

#: The columns of ``fits.csv`` (``data_schemas/fits.schema.json``).
FIT_COLUMNS = [
    "trial_id",
    "animal_id",
    "step",
    "plate",
    "leg",
    "model",
    "status",
    "preferred",
    "window",
    "window_start_s",
    "window_end_s",
    "n_samples",
    "k_n_per_m",
    "k_n_per_m_ci95",
    "l0_m",
    "l0_m_ci95",
    "epsilon",
    "epsilon_ci95",
    "eta",
    "eta_ci95",
    "c_n_s_per_m",
    "c_n_s_per_m_ci95",
    "k_hat",
    "k_hat_ci95",
    "start_offset_x_m",
    "start_offset_y_m",
    "start_velocity_offset_x_m_s",
    "start_velocity_offset_y_m_s",
    "rms_grf_bw",
    "rms_com_m",
    "n_parameters",
    "n_residuals",
    "n_effective",
    "residual_lag1",
    "aic",
    "bic",
    "delta_bic",
    "k_hat_midstance",
    "l0_midstance_m",
]

#: The columns of ``fits/<trial_id>.parquet``: the fitted leg's GRF on the window's samples.
FIT_SERIES_COLUMNS = ["time_s", "step", "plate", "model", "fitted_x_n", "fitted_y_n"]

# fit parameter name -> column
_PARAMETERS = {
    "k_n_m": "k_n_per_m",
    "l0_m": "l0_m",
    "epsilon": "epsilon",
    "eta": "eta",
    "c_n_s_m": "c_n_s_per_m",
}


def stance_window(
    time: np.ndarray,
    *,
    touchdown_s: float,
    takeoff_s: float,
    com_window: tuple[int, int],
    window: str = "on_plate",
) -> np.ndarray:
    """The sample indices of one stance's fit window.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    touchdown_s, takeoff_s : float
        The stance's plate events (s).
    com_window : (int, int)
        First and last sample of the CoM fusion window (every contact on a plate), inclusive.
    window : {"on_plate", "stance"}

    Returns
    -------
    ndarray of int
    """
    if window not in WINDOWS:
        raise ValueError(f"unknown fit window {window!r}; one of {', '.join(WINDOWS)}")
    inside = (time >= touchdown_s) & (time <= takeoff_s)
    if window == "on_plate":
        index = np.arange(time.size)
        inside &= (index >= com_window[0]) & (index <= com_window[1])
    return np.flatnonzero(inside)


def stance_data(
    time: np.ndarray,
    samples: np.ndarray,
    *,
    grf: np.ndarray,
    other_grf: np.ndarray,
    com: np.ndarray,
    com_velocity: np.ndarray,
    foot: np.ndarray,
    touchdown_s: float,
    mass_kg: float,
    grf_filter_sos: np.ndarray | None = None,
) -> fit_stage.StanceData:
    """One stance's window as :class:`pipeline.bslip.family.fit.StanceData` (SI, sagittal plane).

    Parameters
    ----------
    time : ndarray, shape (n,)
    samples : ndarray of int
        The window (:func:`stance_window`).
    grf, other_grf : ndarray, shape (n, 3)
        The fitted and the other plate's GRF (N), travel frame (x forward, y up).
    com, com_velocity : ndarray, shape (n, 3)
        Fused CoM (m) and its velocity (m/s).
    foot : ndarray, shape (n, 3)
        The fitted leg's foot point (m); its median over the window is the fixed foot, and its
        height the ground the CoM height is measured from.
    touchdown_s : float
        The fitted leg's TD (s): the CoM there gives the TD angle.
    mass_kg : float
    grf_filter_sos : ndarray, optional
        The force filter's second-order sections (:func:`pipeline.physics.filter.design_lowpass`):
        the modelled GRF is filtered as the measured one was.
    """
    foot_xy = np.nanmedian(foot[samples, :2], axis=0) if samples.size else np.full(2, np.nan)
    ground = np.array([0.0, foot_xy[1]])
    td = int(min(np.searchsorted(time, touchdown_s), time.size - 1))
    first = samples[0] if samples.size else td
    return fit_stage.StanceData(
        t=time[samples],
        grf=np.stack([grf[samples, :2], other_grf[samples, :2]], axis=1),
        com=com[samples, :2] - ground,
        com_velocity0=com_velocity[first, :2].copy(),
        foot_x=float(foot_xy[0]),
        mass_kg=float(mass_kg),
        touchdown_com=com[td, :2] - ground,
        grf_filter_sos=grf_filter_sos,
        starts_at_touchdown=bool(samples.size and samples[0] <= td),
    )


def _fit_row(fit: fit_stage.StanceFit) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for name, column in _PARAMETERS.items():
        fixed = name not in fit_stage.MODELS[fit.model]
        # a parameter the model holds fixed is its fixed value (0), without an interval
        value = (0.0 if fit.params else None) if fixed else fit.params.get(name)
        row[column] = math.nan if value is None else float(value)
        interval = None if fixed else fit.intervals.get(name)
        row[f"{column}_ci95"] = math.nan if interval is None else float(interval)
    row["start_offset_x_m"] = float(fit.params.get("dx0_m", math.nan))
    row["start_offset_y_m"] = float(fit.params.get("dy0_m", math.nan))
    row["start_velocity_offset_x_m_s"] = float(fit.params.get("du0_m_s", math.nan))
    row["start_velocity_offset_y_m_s"] = float(fit.params.get("dv0_m_s", math.nan))
    row.update(
        model=fit.model,
        status=fit.status,
        k_hat=fit.k_hat,
        k_hat_ci95=fit.k_hat_interval,
        rms_grf_bw=fit.rms_grf_bw,
        rms_com_m=fit.rms_com_m,
        n_parameters=fit.n_parameters,
        n_residuals=fit.n_residuals,
        n_effective=fit.n_effective,
        residual_lag1=fit.residual_lag1,
        aic=fit.aic,
        bic=fit.bic,
    )
    return row


def fit_stances(
    stances: list[Mapping[str, Any]],
    *,
    models: tuple[str, ...] = tuple(fit_stage.MODELS),
) -> tuple[list[dict[str, Any]], pd.DataFrame]:
    """Every model fitted to every stance: the rows of ``fits.csv`` and the fitted GRF.

    Parameters
    ----------
    stances : list of mapping
        Per stance: ``data`` (:class:`~pipeline.bslip.family.fit.StanceData`) and the row's
        identifying columns (``trial_id``, ``animal_id``, ``step``, ``plate``, ``leg``,
        ``window``, ``k_hat_midstance``, ``l0_midstance_m``).
    models : tuple of str

    Returns
    -------
    rows : list of dict
        :data:`FIT_COLUMNS`, one per stance and model; ``preferred`` marks the stance's
        preferred fit (:func:`pipeline.bslip.family.fit.preferred`) and ``delta_bic`` is each
        fit's BIC above the smallest.
    curves : DataFrame
        :data:`FIT_SERIES_COLUMNS`, the fitted leg's GRF of every fit with a result.
    """
    rows = []
    curves = []
    for stance in stances:
        data = stance["data"]
        identity = {k: v for k, v in stance.items() if k != "data"}
        t = data.t
        fits = [fit_stage.fit_stance(data, name) for name in models]
        best = fit_stage.compare_models(fits)
        best_bic = min((f.bic for f in fits if f.status == "ok"), default=math.nan)
        for fit in fits:
            row = {
                **identity,
                **_fit_row(fit),
                "preferred": fit.model == best,
                "window_start_s": float(t[0]) if t.size else math.nan,
                "window_end_s": float(t[-1]) if t.size else math.nan,
                "n_samples": int(t.size),
                "delta_bic": fit.bic - best_bic,
            }
            rows.append({c: row.get(c, math.nan) for c in FIT_COLUMNS})
            if fit.fitted_grf is not None:
                curves.append(
                    pd.DataFrame(
                        {
                            "time_s": t,
                            "step": int(identity["step"]),
                            "plate": int(identity["plate"]),
                            "model": fit.model,
                            "fitted_x_n": fit.fitted_grf[:, 0],
                            "fitted_y_n": fit.fitted_grf[:, 1],
                        }
                    )
                )
    frame = (
        pd.concat(curves, ignore_index=True) if curves else pd.DataFrame(columns=FIT_SERIES_COLUMNS)
    )
    return rows, frame


def check_fit_rows(frame: pd.DataFrame, *, source: str) -> None:
    """Every row of a ``fits.csv`` frame against ``data_schemas/fits.schema.json``.

    Raises
    ------
    pipeline.errors.DataError
        Naming ``source``, the row's line in the CSV and the key.
    """
    from pipeline.errors import DataError

    records = frame.astype(object).where(frame.notna(), None).to_dict(orient="records")
    for number, record in enumerate(records, start=2):
        problems = schema_problems(record, "fits.schema.json")
        if problems:
            key, message = problems[0]
            raise DataError(source, message, where=f"line {number}, key '{key}'")


def trial_fits(
    time: np.ndarray,
    *,
    stances,
    fusion,
    feet: list[np.ndarray],
    force_arrays: list[np.ndarray],
    steps: list[Mapping[str, Any]],
    mass_kg: float,
    window: str = "on_plate",
    grf_filter_sos: np.ndarray | None = None,
) -> tuple[list[dict[str, Any]], pd.DataFrame]:
    """:func:`fit_stances` on the two plate stances of one processed trial.

    Parameters
    ----------
    time : ndarray, shape (n,)
    stances : pipeline.workflow.tables.Stances
        The plate stances, their order and the CoM fusion window.
    fusion : pipeline.method.com.ComFusion
    feet : list of ndarray, shape (n, 3)
        Each plate's foot point (m).
    force_arrays : list of ndarray, shape (n, 3)
        Each plate's filtered GRF (N).
    steps : list of dict
        The trial's rows of ``steps.csv`` (in step order, as :func:`~pipeline.workflow.tables.step_rows`).
    mass_kg : float
    window : {"on_plate", "stance"}
    grf_filter_sos : ndarray, optional
        The force filter (see :func:`stance_data`).
    """
    inputs = []
    first, second = stances.order[0], stances.order[1]
    for row, i in zip(steps, (first, second)):
        other = second if i == first else first
        contact = stances.contacts[i]
        samples = stance_window(
            time,
            touchdown_s=contact.touchdown_s,
            takeoff_s=contact.takeoff_s,
            com_window=stances.window,
            window=window,
        )
        data = stance_data(
            time,
            samples,
            grf=force_arrays[i],
            other_grf=force_arrays[other],
            com=fusion.fused,
            com_velocity=fusion.velocity,
            foot=feet[i],
            touchdown_s=contact.touchdown_s,
            mass_kg=mass_kg,
            grf_filter_sos=grf_filter_sos,
        )
        inputs.append(
            {
                "data": data,
                "trial_id": row["trial_id"],
                "animal_id": row["animal_id"],
                "step": int(row["step"]),
                "plate": int(row["plate"]),
                "leg": row["leg"],
                "window": window,
                "k_hat_midstance": float(row["k_hat"]),
                "l0_midstance_m": float(row["l0_m"]),
            }
        )
    return fit_stances(inputs)
