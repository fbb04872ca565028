"""The batch's outputs: the table columns, the per-trial provenance record, atomic writing.

``steps.csv``, ``trials.csv`` and ``failed.csv`` have stable columns
(:data:`STEP_COLUMNS`, :data:`TRIAL_COLUMNS`, :data:`FAILED_COLUMNS`; described in
``data_schemas/{steps,trials,failed}.schema.json``); ``series/<trial_id>.parquet``
holds each trial's per-sample series and ``provenance/<trial_id>.json`` how it was read.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from pipeline.errors import UsageError
from pipeline.fileio import json_default, write_csv_atomic, write_json_atomic, write_parquet_atomic
from pipeline.physics.sync import SynchronizedTrial
from pipeline.trial import Trial

STEP_COLUMNS = [
    "trial_id",
    "animal_id",
    "step",
    "plate",
    "leg",
    "touchdown_s",
    "takeoff_s",
    "contact_time_s",
    "midstance_s",
    "l_td_m",
    "l_to_m",
    "l0_m",
    "l_mid_m",
    "delta_l_m",
    "grf_mid_n",
    "k_n_per_m",
    "omega0_rad_s",
    "k_hat",
    "psi",
    "gr",
    "speed_m_s",
    "ltp_speed_m_s",
    "status",
    "kinematic_touchdown_s",
    "touchdown_difference_s",
    "touchdown_check_ok",
    "cop_outside_m",
    "com_fit_residual_rms_m",
    "com_fused_kinematic_rms_m",
    "mean_vertical_force_bw",
    "unloaded_force_rms_n",
    "force_cutoff_hz",
    "kinematics_cutoff_hz",
    "filter_order",
    "filter_effective_order",
]

TRIAL_COLUMNS = [
    "trial_id",
    "animal_id",
    "body_mass_kg",
    "n_steps",
    "step_time_s",
    "alpha0_deg",
    "phi0_deg",
    "phi_leg0_deg",
    "alpha_leg0_deg",
    "aperture_plateau_onset_s",
    "aperture_leg_plateau_onset_s",
    "max_protraction_before_td_s",
    "alpha_leg_mp_deg",
    "phase_shift_deg",
    "k_hat_mean",
    "gr_mean",
    "psi_mean",
    "speed_m_s",
    "double_support_s",
    "aerial_s",
    "cop_outside_m",
    "cop_margin_m",
    "speed_difference",
    "max_speed_difference",
    "max_aerial_s",
    "max_phase_shift_deg",
    "accepted",
    "reject_reasons",
    "warnings",
    "window_start_s",
    "window_end_s",
    "com_fit_residual_rms_m",
    "com_fused_kinematic_rms_m",
    "mean_vertical_force_bw",
    "unloaded_force_rms_n",
    "force_cutoff_hz",
    "kinematics_cutoff_hz",
    "filter_order",
    "filter_effective_order",
    "residual_force_cutoff_hz",
    "residual_kinematics_cutoff_hz",
    "mirrored",
    "settings_digest",
]

FAILED_COLUMNS = ["trial_dir", "trial_id", "error"]


def settings_digest(settings: Any) -> str:
    """The settings' digest (:meth:`pipeline.settings.Settings.digest`); empty for a plain mapping."""
    return settings.digest() if hasattr(settings, "digest") else ""


@dataclass
class ProcessResult:
    """The batch: ``steps``, ``trials`` and ``failed`` frames and the per-trial series."""

    steps: pd.DataFrame
    trials: pd.DataFrame
    failed: pd.DataFrame
    series: dict[str, pd.DataFrame]
    provenance: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when no trial failed."""
        return self.failed.empty


def trial_provenance(
    trial: Trial, synced: SynchronizedTrial, settings: Mapping[str, Any]
) -> dict[str, Any]:
    """How one trial was read: the record ``write_outputs`` puts in ``provenance/<trial_id>.json``.

    Holds the synchronization actually used (method, ``force_offset_s`` found, trigger
    time, resampling), each plate's ingest record
    (calibration source, bias, drift), the kinematics record (files, pixel convention,
    reconstruction residuals, gaps filled and left "longer gaps ... are
    reported") and the image-intensifier undistortion models, fitted once per grid
    image: ``undistortion_models`` maps a file name to the model's ``to_dict()``,
    which ``write_outputs`` writes as ``provenance/undistortion/<name>`` — the JSON
    that ``kinematics.undistortion.model_file`` reads, so a fit can be reused for
    other trials (saved in the output's provenance, never beside the raw
    data). All values are JSON-ready (numpy converted on writing).
    """
    kinematics_info = dict(synced.kinematics.info)
    models = {}
    cameras = {}
    for camera, model in (kinematics_info.pop("undistortion", None) or {}).items():
        if not isinstance(model, dict):
            cameras[camera] = model
            continue
        text = json.dumps(model, sort_keys=True, default=json_default)
        name = f"{hashlib.sha256(text.encode()).hexdigest()[:16]}.json"
        models[name] = model
        cameras[camera] = {"model_file": f"undistortion/{name}", "fit": model.get("info")}
    kinematics_info["undistortion"] = cameras
    plates = []
    for plate in synced.forces:
        record = dict(plate.info)
        record.pop("sync", None)
        plates.append(record)
    return {
        "schema": "groundrun.provenance/1",
        "trial_id": trial.trial_id,
        "trial_dir": str(trial.trial_dir),
        "mirrored": bool(trial.mirrored),
        "settings_digest": settings_digest(settings),
        "sync": {
            "method": synced.method,
            "force_offset_s": synced.force_offset_s,
            "trigger_time_s": synced.trigger_time_s,
            "resampling": synced.resampling,
            **synced.info,
        },
        "plates": plates,
        "kinematics": kinematics_info,
        "undistortion_models": models,
    }


def write_outputs(result: ProcessResult, out_dir: str | os.PathLike) -> list[Path]:
    """Write the tables, ``series/<trial_id>.parquet`` and ``provenance/<trial_id>.json`` atomically.

    ``provenance/undistortion/<name>.json`` holds each undistortion model fitted
    (see :func:`trial_provenance`), named by its content. Series and provenance
    files of trials not in ``result`` (left by an earlier batch in the same folder)
    are removed, so that the folder describes this batch only.
    """
    out = Path(out_dir)
    written = [
        write_csv_atomic(out / "steps.csv", result.steps),
        write_csv_atomic(out / "trials.csv", result.trials),
        write_csv_atomic(out / "failed.csv", result.failed),
    ]
    for trial_id, series in result.series.items():
        written.append(
            write_parquet_atomic(out / "series" / f"{safe_name(trial_id)}.parquet", series)
        )
    for trial_id, record in result.provenance.items():
        record = dict(record)
        for name, model in record.pop("undistortion_models", {}).items():
            destination = out / "provenance" / "undistortion" / name
            if not destination.exists():  # named by content: an existing file is this model
                write_json_atomic(destination, model)
            written.append(destination)
        written.append(
            write_json_atomic(out / "provenance" / f"{safe_name(trial_id)}.json", record)
        )
    _remove_stale_outputs(out, written)
    return written


def _remove_stale_outputs(out: Path, written: list[Path]) -> None:
    # A reused output folder must not keep series/provenance files of trials that are
    # not in this batch: users glob series/*.parquet. Only these tool-owned files go.
    keep = {Path(p).resolve() for p in written}
    for pattern in ("series/*.parquet", "provenance/*.json", "provenance/undistortion/*.json"):
        for path in out.glob(pattern):
            if path.resolve() not in keep:
                path.unlink()


def safe_name(trial_id: str) -> str:
    """``trial_id`` as a file name: characters other than letters, digits and ``-_.`` become ``_``."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in str(trial_id))


def check_output_folder(
    out_dir: str | os.PathLike, trial_dirs: Iterable[str | os.PathLike]
) -> None:
    """Refuse an output folder that is, or lies inside, one of the trial folders.

    Nothing is ever written beside raw data (docs/CONTRIBUTING.md). ``groundrun
    process`` and ``groundrun run`` both call this before reading any trial: a usage
    error, exit status 2.

    Raises
    ------
    UsageError
        Naming the output folder and the trial folder it lies in.
    """
    out = Path(out_dir).resolve()
    for trial_dir in trial_dirs:
        folder = Path(trial_dir).resolve()
        if out == folder or folder in out.parents:
            raise UsageError(
                f"--out {out_dir}: lies inside the trial folder {trial_dir}; outputs are never "
                "written beside raw data, choose a folder outside the trials"
            )
