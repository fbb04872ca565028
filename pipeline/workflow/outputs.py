"""The batch's outputs: the table columns, the per-trial provenance record, atomic writing.

``steps.csv``, ``trials.csv`` and ``failed.csv`` have stable columns
(:data:`STEP_COLUMNS`, :data:`TRIAL_COLUMNS`, :data:`FAILED_COLUMNS`; described in
``data_schemas/{steps,trials,failed}.schema.json``); ``series/<trial_id>.parquet``
holds each trial's per-sample series and ``provenance/<trial_id>.json`` how it was read.
With the stance fits (``--fits``), ``fits.csv`` (``data_schemas/fits.schema.json``, checked
row by row before it is written) and ``fits/<trial_id>.parquet`` (the fitted GRF) too.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from pipeline.errors import DataError, UsageError
from pipeline.fileio import (
    json_default,
    prepare_output_folder,
    write_csv_atomic,
    write_json_atomic,
    write_parquet_atomic,
)
from pipeline.physics.sync import SynchronizedTrial
from pipeline.schemas import column_kinds, load_schema, read_csv_table
from pipeline.trial import Trial
from pipeline.workflow.rerun import PreviousRun, check_run_finished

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
    "grf_leg_angle_rms_deg",
    "grf_leg_angle_midstance_deg",
    "grf_point_along_m",
    "grf_point_across_m",
    "grf_point_rms_distance_m",
    "loop_length_change",
    "spring_residual",
    "kinematic_takeoff_s",
    "takeoff_difference_s",
    "dlt_residual_rms_m",
    "dlt_residual_landmark",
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
    "diagnostic_warnings",
]

FAILED_COLUMNS = ["trial_dir", "trial_id", "error"]


def settings_digest(settings: Any) -> str:
    """The settings' digest (:meth:`pipeline.settings.Settings.digest`); empty for a plain mapping."""
    return settings.digest() if hasattr(settings, "digest") else ""


@dataclass
class ProcessResult:
    """The batch: ``steps``, ``trials`` and ``failed`` frames and the per-trial series.

    ``check_figures`` maps a trial id to its check figure (PNG bytes) where the batch's
    workers drew it (:func:`pipeline.workflow.batch.process_trials` with ``check_figures``).
    ``fits`` (the rows of ``fits.csv``) and ``fit_series`` (per trial, the fitted GRF) are None
    unless the stance fits were asked for (:mod:`pipeline.workflow.fits`).
    """

    steps: pd.DataFrame
    trials: pd.DataFrame
    failed: pd.DataFrame
    series: dict[str, pd.DataFrame]
    provenance: dict[str, dict[str, Any]] = field(default_factory=dict)
    check_figures: dict[str, bytes] = field(default_factory=dict)
    # the Monte Carlo's uncertainty.csv table and each trial's draws (pipeline.workflow.uncertainty)
    uncertainty: pd.DataFrame | None = None
    uncertainty_draws: dict[str, pd.DataFrame] = field(default_factory=dict)
    fits: pd.DataFrame | None = None
    fit_series: dict[str, pd.DataFrame] | None = None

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
    are removed, so that the folder describes this batch only: by the folder's manifest's
    rules when it has one (:mod:`pipeline.workflow.rerun`: ``groundrun run`` and
    ``groundrun process`` keep one), else every such file.
    """
    out = Path(out_dir)
    written = [
        write_csv_atomic(out / "steps.csv", result.steps),
        write_csv_atomic(out / "trials.csv", result.trials),
        write_csv_atomic(out / "failed.csv", result.failed),
    ]
    if result.uncertainty is not None:
        written.append(write_csv_atomic(out / "uncertainty.csv", result.uncertainty))
    for trial_id, series in result.series.items():
        written.append(
            write_parquet_atomic(out / "series" / f"{safe_name(trial_id)}.parquet", series)
        )
    if result.fits is not None:
        # deferred with the fits themselves (numba and the BSLIP family)
        from pipeline.workflow.fits import check_fit_rows

        check_fit_rows(result.fits, source=str(out / "fits.csv"))
        written.append(write_csv_atomic(out / "fits.csv", result.fits))
        for trial_id, curves in (result.fit_series or {}).items():
            written.append(
                write_parquet_atomic(out / "fits" / f"{safe_name(trial_id)}.parquet", curves)
            )
    for trial_id, record in result.provenance.items():
        record = dict(record)
        for name, model in record.pop("undistortion_models", {}).items():
            # named by content, so trials sharing a model write the same bytes; written each
            # time all the same, so that the run's journal records it (pipeline.workflow.rerun)
            written.append(write_json_atomic(out / "provenance" / "undistortion" / name, model))
        written.append(
            write_json_atomic(out / "provenance" / f"{safe_name(trial_id)}.json", record)
        )
    if not (out / "manifest.json").is_file():
        # with a manifest (``run``, ``process``: their run's record) the previous run's
        # outputs go by its rules instead, which spare files groundrun did not write
        _remove_stale_outputs(out, written)
    return written


def _remove_stale_outputs(out: Path, written: list[Path]) -> None:
    # A reused output folder must not keep series/provenance files of trials that are
    # not in this batch: users glob series/*.parquet. Only these tool-owned files go
    # (fits.csv too: a run without the fits leaves none of an earlier run's).
    keep = {Path(p).resolve() for p in written}
    for pattern in (
        "series/*.parquet",
        "provenance/*.json",
        "provenance/undistortion/*.json",
        "uncertainty.csv",
        "fits.csv",
        "fits/*.parquet",
    ):
        for path in out.glob(pattern):
            if path.resolve() not in keep:
                path.unlink()


def safe_name(trial_id: str) -> str:
    """``trial_id`` as a file name: characters other than letters, digits and ``-_.`` become ``_``."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in str(trial_id))


def check_output_folder(
    out_dir: str | os.PathLike,
    trial_dirs: Iterable[str | os.PathLike],
    *,
    roots: Iterable[str | os.PathLike] = (),
    overwrite: bool = False,
) -> None:
    """Refuse an output folder that is, or lies inside, one of the trial folders, or is a root.

    Nothing is ever written beside raw data (docs/CONTRIBUTING.md), and results
    written into the folder of trial folders would sit where the next run looks for
    trials. ``groundrun process`` and ``groundrun run`` both call this before reading
    any trial: a usage error, exit status 2. The folder is then created and a write
    into it tried (:func:`pipeline.fileio.prepare_output_folder`), so that a read-only
    folder or a file of that name fails now, not after the batch.

    Parameters
    ----------
    out_dir : path-like
    trial_dirs : iterable of path-like
        The trial folders of the batch.
    roots : iterable of path-like
        The folders the trial folders were found in (``TRIALS`` of the command line).
    overwrite : bool
        Write into a folder that holds files of the batch's names (``steps.csv``,
        ``series/`` ...) that groundrun did not write (``--force``). By default such a
        folder is refused: a folder groundrun wrote before (it holds groundrun's
        ``failed.csv`` or ``manifest.json``) is updated, anything else is left alone.

    Raises
    ------
    UsageError
        Naming the output folder and the trial folder it lies in, or what else is wrong.
    """
    if not str(os.fspath(out_dir)).strip():
        raise UsageError("--out: an empty folder name; give the folder to write the results into")
    out = Path(out_dir).resolve()
    for trial_dir in trial_dirs:
        folder = Path(trial_dir).resolve()
        if out == folder or folder in out.parents:
            raise UsageError(
                f"--out {out_dir}: lies inside the trial folder {trial_dir}; outputs are never "
                "written beside raw data, choose a folder outside the trials"
            )
    for root in roots:
        if out == Path(root).resolve():
            raise UsageError(
                f"--out {out_dir}: is the trials folder {root}; results there would sit "
                "beside the trial folders, where the next run looks for trials"
            )
    if not overwrite:
        foreign = _foreign_outputs(Path(out_dir))
        if foreign:
            raise UsageError(
                f"--out {out_dir}: holds {foreign[0]}, which groundrun did not write; "
                "results would replace it: choose another folder, or --force to replace it"
            )
    prepare_output_folder(out_dir)


# The names a batch writes at the top of its output folder.
OUTPUT_NAMES = (
    "steps.csv",
    "trials.csv",
    "failed.csv",
    "overlay.csv",
    "uncertainty.csv",
    "manifest.json",
    "report.html",
    "series",
    "provenance",
    "stats",
    "figures",
    "fits.csv",
    "fits",
)


def _foreign_outputs(out: Path) -> list[str]:
    # A folder groundrun wrote before is recognised by its failed.csv header (every
    # batch writes one) or its manifest; in any other folder, our names are not ours.
    if not out.is_dir():
        return []
    present = [name for name in OUTPUT_NAMES if (out / name).exists()]
    if not present:
        return []
    if _groundrun_failed_table(out):
        return []
    with contextlib.suppress(OSError, ValueError):
        if "groundrun_version" in json.loads((out / "manifest.json").read_text(encoding="utf-8")):
            return []
    return present


#: The tables every batch writes again: of a folder's files, the only ones that cannot be left over.
REWRITTEN_TABLES = ("steps.csv", "trials.csv", "failed.csv")


def unrecorded_outputs(
    out_dir: str | os.PathLike, *, overwrite: bool = False
) -> PreviousRun | None:
    """The outputs of an earlier groundrun in a results folder that has no ``manifest.json``.

    A folder written by a version of groundrun older than the manifests, or by
    :func:`pipeline.workflow.batch.process_trials` from Python, is recognised by its
    ``failed.csv``, but nothing records which of its files groundrun wrote. Its series,
    provenance, figures, statistics ... of trials this run does not process would sit beside
    this run's outputs and be taken for them. So ``run`` and ``process`` refuse such a folder
    when it holds anything beyond the tables every run writes again (:data:`REWRITTEN_TABLES`),
    before any work; with ``overwrite`` (``--force``) every file under groundrun's output
    names (:data:`OUTPUT_NAMES`) counts as the previous run's, and those this run does not
    write again are removed (:func:`pipeline.workflow.rerun.compare_and_clean`).

    Parameters
    ----------
    out_dir : path-like
        The results folder, before this run writes into it.
    overwrite : bool
        Take the folder's outputs as groundrun's instead of refusing it.

    Returns
    -------
    PreviousRun or None
        None for a folder with a ``manifest.json`` (its rules apply: :func:`read_previous_run
        <pipeline.workflow.rerun.read_previous_run>`), one groundrun did not write, or one
        holding only the tables; else the files, with no SHA-256 and no start time.

    Raises
    ------
    UsageError
        Without ``overwrite``, naming the folder and the first file that could be left over.
    """
    out = Path(out_dir)
    if (out / "manifest.json").exists() or not _groundrun_failed_table(out):
        return None
    files = []
    for name in OUTPUT_NAMES:
        path = out / name
        found = [path] if path.is_file() else sorted(path.rglob("*")) if path.is_dir() else []
        files += [
            p.relative_to(out).as_posix()
            for p in found
            if p.is_file() and not p.name.startswith(".")  # a killed write's temporary file
        ]
    leftover = [name for name in files if name not in REWRITTEN_TABLES]
    if not leftover:
        return None
    if not overwrite:
        more = f" and {len(leftover) - 1} other file(s)" if len(leftover) > 1 else ""
        raise UsageError(
            f"--out {out_dir}: holds {leftover[0]}{more} of an earlier groundrun that left no "
            "manifest.json, so this run cannot tell stale outputs from its own: choose another "
            "folder, or --force to take them all as groundrun's (those not written again are removed)"
        )
    return PreviousRun(started_utc=None, outputs=dict.fromkeys(files))


def _groundrun_failed_table(out: Path) -> bool:
    # every batch writes failed.csv, with this header
    with contextlib.suppress(OSError, UnicodeDecodeError):
        first = (out / "failed.csv").read_text(encoding="utf-8").split("\n", 1)[0]
        return first.strip() == ",".join(FAILED_COLUMNS)
    return False


#: The tables groundrun writes and reads back, each checked against ``data_schemas/<name>.schema.json``:
#: the batch's (top of the results folder) and the statistics' (``stats/``).
OUTPUT_TABLES = (
    "steps",
    "trials",
    "failed",
    "fits",
    "uncertainty",
    "overlay",
    "correlations",
    "regressions",
)


def read_output_table(path: str | os.PathLike, *, finished_run: bool = True) -> pd.DataFrame:
    """Read back one of groundrun's tables (:data:`OUTPUT_TABLES`), checked against its schema.

    The table's schema (``data_schemas/<name>.schema.json``) gives the columns, their types
    and their allowed values. A file cut short (a last row without its line end, or with too
    few fields), a column the schema requires that is missing, a column it does not know, a
    field that is not of its column's type or not among its allowed values, or a NaN where
    the column allows none (groundrun writes a missing value as an empty field) is a
    :class:`DataError` naming the file, the line and the column: a table that was not
    written whole never turns into statistics. Nor does a table of a folder whose last run
    did not finish (:func:`pipeline.workflow.rerun.check_run_finished`): it may sit beside
    the tables of the run before.

    Parameters
    ----------
    path : path-like
        A table written by groundrun (``steps.csv``, ``trials.csv``, ``failed.csv``,
        ``fits.csv``, ``uncertainty.csv``, ``overlay.csv``, ``stats/correlations.csv``,
        ``stats/regressions.csv``).
    finished_run : bool
        Refuse the table when its folder's manifest says the run did not finish. False only
        for the run itself, which reads its tables back before its manifest is written
        (its report page).

    Returns
    -------
    pandas.DataFrame
    """
    path = Path(path)
    if path.stem not in OUTPUT_TABLES:
        raise DataError(
            path, "not one of groundrun's tables " + ", ".join(f"{t}.csv" for t in OUTPUT_TABLES)
        )
    if not path.is_file():
        raise DataError(path, "not found (run `groundrun process` or `groundrun run` first)")
    if finished_run:
        # a table of a run that was killed may sit beside the previous run's others
        check_run_finished(path.parent.parent if path.parent.name == "stats" else path.parent)
    frame = read_csv_table(path, f"{path.stem}.schema.json")
    if path.stem == "fits":
        # its rows carry enumerations (model, status, window) a type check does not see
        from pipeline.workflow.fits import check_fit_rows

        check_fit_rows(frame, source=str(path))
    return frame


def read_series(path: str | os.PathLike) -> pd.DataFrame:
    """Read back a trial's ``series/<trial_id>.parquet``, checked against ``data_schemas/series.schema.json``.

    Every column the schema requires must be there, every other column must be one it
    describes (the per-plate ``force_p1_x_n`` ...), each of its type (a float column for a
    number, integers for an integer, booleans for a boolean), and NaN only where the schema
    allows a missing value (the CoP off the plate).

    Parameters
    ----------
    path : path-like
        A series file written by :func:`write_outputs`.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    DataError
        Naming the file and the column (and the first row at fault): not a Parquet file
        (cut short, or another file), a column missing, unknown or of another type, a NaN
        where none may be, a negative contact count.
    """
    # pyarrow (with pandas' Parquet support) is loaded only when a series is read back
    import pyarrow

    path = Path(path)
    try:
        frame = pd.read_parquet(path, engine="pyarrow")
    except FileNotFoundError:
        raise DataError(
            path, "not found (run `groundrun process` or `groundrun run` first)"
        ) from None
    except (OSError, ValueError, pyarrow.ArrowException) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(path, f"not a readable Parquet file ({reason})") from None
    schema = load_schema("series.schema.json")
    missing = [c for c in schema["required"] if c not in frame.columns]
    if missing:
        raise DataError(
            path,
            f"has no column {missing[0]!r}, which groundrun writes; not a series written by groundrun",
            where=f"column {missing[0]!r}",
        )
    for column in frame.columns:
        spec = _series_column(schema, str(column))
        if spec is None:
            raise DataError(path, "a column the series schema does not describe", where=f"column {column!r}")  # fmt: skip
        problem = _series_problem(frame[column], spec)
        if problem:
            raise DataError(path, problem, where=f"column {column!r}")
    return frame


def _series_column(schema: Mapping[str, Any], column: str) -> Mapping[str, Any] | None:
    if column in schema["properties"]:
        return schema["properties"][column]
    for pattern, spec in schema.get("patternProperties", {}).items():
        if re.search(pattern, column):
            return spec
    return None


def _series_problem(values: pd.Series, spec: Mapping[str, Any]) -> str | None:
    kinds = column_kinds(spec)
    kind = values.dtype.kind
    if "boolean" in kinds:
        return None if kind == "b" else f"holds {values.dtype} values where booleans are required"
    if "integer" in kinds and "number" not in kinds:
        if kind not in "iu":
            return f"holds {values.dtype} values where integers are required"
        if "minimum" in spec and (values < spec["minimum"]).any():
            row = int((values < spec["minimum"]).to_numpy().argmax())
            return f"row {row}: {values.iloc[row]} is below the minimum {spec['minimum']}"
        return None
    if kind not in "fiu":
        return f"holds {values.dtype} values where numbers are required"
    if "null" not in kinds and kind == "f" and values.isna().any():
        row = int(values.isna().to_numpy().argmax())
        return f"row {row}: NaN where a number is required"
    return None
