"""Biplanar x-ray kinematics: 2-D landmarks → 3-D lab-frame landmarks (paper section 2.1.2).

:func:`load_trial_kinematics` reads a trial's landmark export as ``trial.json``'s ``kinematics``
section describes it, and returns one :class:`~pipeline.timeseries.TimeSeries` (docs/contracts.md):

- for 2-D exports (``xmalab``, ``dltdv`` with ``points_2d``): pixels are converted from the export's
  ``pixel_convention`` to canonical (0-based, y-down) pixels, undistorted if they are distorted
  (:mod:`pipeline.physics.xray.undistort`), converted to the DLT's 1-based, y-up pixels and
  reconstructed by least-squares DLT (:mod:`pipeline.physics.xray.dlt`), keeping each point's residual;
- 3-D exports (``xmalab3d``, ``dltdv`` ``points_3d``, ``trc``, ``simi``) are read as they are;
- coordinates are scaled to metres and taken to the lab frame (``lab_frame``), and gaps up to
  ``settings["kinematics"]["max_gap_frames"]`` are filled by cubic spline and flagged
  (:mod:`pipeline.physics.xray.gaps`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.io import POINTS_3D_READERS
from pipeline.physics.xray.dlt import to_lab_frame
from pipeline.physics.xray.gaps import fill_gaps
from pipeline.timeseries import TimeSeries
from pipeline.validation import check_option
from pipeline.workflow.kinematics_2d import reconstruct_from_2d
from pipeline.workflow.kinematics_files import kinematics_path, main_file, nan_stat, record_file

__all__ = ["FORMATS", "load_trial_kinematics", "resolve_landmarks"]

FORMATS = ("xmalab", "xmalab3d", "dltdv", "simi", "trc")
_UNIT_TO_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


def resolve_landmarks(
    landmarks: Mapping[str, Any], *, source: str = "trial.json"
) -> dict[str, list[tuple[str, str]]]:
    """Channel names and markers of each landmark role.

    Parameters
    ----------
    landmarks : mapping
        ``trial.json``'s ``landmarks``: role → marker name, or role → list of marker names.
    source : str
        Named in errors.

    Returns
    -------
    dict of str to list of (channel, marker)
        A single marker gives the channel ``role``; a list gives ``role_1``, ``role_2``, ...

    Examples
    --------
    >>> resolve_landmarks({"hip_l": "hipL", "trunk": ["tr1", "tr2"]})
    {'hip_l': [('hip_l', 'hipL')], 'trunk': [('trunk_1', 'tr1'), ('trunk_2', 'tr2')]}
    """
    if not isinstance(landmarks, Mapping) or not landmarks:
        raise DataError(source, "must map landmark roles to marker names", where="key 'landmarks'")
    resolved: dict[str, list[tuple[str, str]]] = {}
    for role, value in landmarks.items():
        where = f"key 'landmarks.{role}'"
        if isinstance(value, str) and value:
            resolved[role] = [(role, value)]
        elif isinstance(value, list) and value and all(isinstance(v, str) and v for v in value):
            resolved[role] = [(f"{role}_{i + 1}", marker) for i, marker in enumerate(value)]
        else:
            raise DataError(
                source,
                f"must be a marker name or a list of marker names, got {value!r}",
                where=where,
            )
    return resolved


def load_trial_kinematics(
    trial_dir: str | os.PathLike,
    kinematics_spec: Mapping[str, Any],
    landmarks: Mapping[str, Any],
    *,
    settings: Mapping[str, Mapping[str, Any]],
) -> TimeSeries:
    """Landmark trajectories of one trial in the lab frame (metres).

    Parameters
    ----------
    trial_dir : path-like
        The trial folder; the files named in ``kinematics_spec`` are relative to it.
    kinematics_spec : mapping
        ``trial.json``'s ``kinematics`` section (docs/contracts.md).
    landmarks : mapping
        ``trial.json``'s ``landmarks`` section: role → marker (or list of markers).
    settings : Settings or mapping
        Uses the ``kinematics`` table (``max_gap_frames``, grid and undistortion keys).

    Returns
    -------
    TimeSeries
        ``time`` = (frame − 1) / frame_rate_hz (s); per landmark channel ``<ch>`` (n, 3) m lab frame,
        ``residual_<ch>`` (n,) m (NaN where not reconstructed here), ``gap_filled_<ch>`` (n,) bool;
        ``info`` with ``frames``, ``landmark_channels``, ``markers``, ``files`` (path, SHA-256),
        ``pixel_convention``, ``undistortion`` (the fitted models, reusable via ``model_file``),
        ``reconstruction`` (per-channel residual summaries), ``gaps`` and the settings used.

    Raises
    ------
    DataError
        Any problem with ``trial.json``'s sections or the files they name (one line, naming the file
        and the key, line or column).
    """
    trial_dir = Path(trial_dir)
    spec_source = os.fspath(trial_dir / "trial.json")
    # trial.json's schema has checked the section's types and ranges (format, frame rate,
    # first frame, pixel convention, lab frame); what it cannot say is checked here.
    spec = dict(kinematics_spec)
    config = settings["kinematics"]
    channels_of = resolve_landmarks(landmarks, source=spec_source)
    fmt = spec["format"]
    rate = float(spec["frame_rate_hz"])
    unit = check_option(
        spec.get("length_unit", "mm"),
        tuple(_UNIT_TO_M),
        name="kinematics.length_unit",
        source=spec_source,
    )
    files: dict[str, Any] = {}
    info: dict[str, Any] = {
        "format": fmt,
        "files": files,
        "pixel_convention": None,
        "undistortion": None,
    }
    wanted_markers = [marker for pairs in channels_of.values() for _, marker in pairs]
    if fmt in ("xmalab", "dltdv") and spec.get("points_2d"):
        markers, xyz, residual, reconstruction_info = reconstruct_from_2d(
            trial_dir,
            spec,
            fmt,
            wanted_markers,
            config=config,
            spec_source=spec_source,
            files=files,
            info=info,
        )
        frames_in_file = None
    else:
        points = _read_3d(
            trial_dir, spec, fmt, rate=rate, unit=unit, spec_source=spec_source, files=files
        )
        unit = points.unit if points.unit is not None else unit
        markers, xyz, frames_in_file = points.markers, points.xyz, points.frames
        residual = np.full(xyz.shape[:2], np.nan)
        reconstruction_info = _file_residual_info(points)
    frames, xyz, residual = _frame_axis(
        frames_in_file,
        xyz,
        residual,
        first_frame=int(spec.get("first_frame", 1)),
        source=main_file(files),
    )
    channel_column = _channel_columns(
        channels_of, markers, source=main_file(files), spec_source=spec_source
    )
    unit_to_m = _UNIT_TO_M[unit]
    lab = spec.get("lab_frame") or {}
    rotation = None if lab.get("rotation") is None else np.asarray(lab["rotation"], dtype=float)
    origin = None if lab.get("origin_m") is None else np.asarray(lab["origin_m"], dtype=float)
    lab_xyz = to_lab_frame(
        xyz,
        unit_to_m=unit_to_m,
        rotation=rotation,
        origin_m=origin,
        source=spec_source,
        tolerance=float(config["rotation_orthonormal_tolerance"]),
    )
    data, units, gaps, marker_of_channel = _filled_channels(
        lab_xyz, residual * unit_to_m, channel_column, markers, frames, config, reconstruction_info
    )
    info.update(
        {
            "frames": frames.tolist(),
            "frame_rate_hz": rate,
            "landmark_channels": {
                role: [c for c, _ in pairs] for role, pairs in channels_of.items()
            },
            "markers": marker_of_channel,
            "length_unit": unit,
            "unit_to_m": unit_to_m,
            "lab_frame": {
                "rotation": (np.eye(3) if rotation is None else rotation).tolist(),
                "origin_m": (np.zeros(3) if origin is None else origin).tolist(),
            },
            "reconstruction": reconstruction_info,
            "gaps": gaps,
            "settings": {"kinematics": dict(config)},
        }
    )
    time = (frames - 1) / rate
    return TimeSeries(time, data, units=units, info=info)


def _file_residual_info(points: Any) -> dict[str, Any]:
    """The reconstruction record of a 3-D export: the file's own residuals, if it has them."""
    info: dict[str, Any] = {"reconstructed_here": False}
    if points.residuals is not None:
        info["file_residual_median"] = {
            m: nan_stat(np.nanmedian, points.residuals[:, i]) for i, m in enumerate(points.markers)
        }
        info["file_residual_note"] = (
            "DLTdv xyzres: RMS of the DLT equations (about pixels), not metres"
        )
    for key in ("filter_hz",):
        if key in points.info:
            info[key] = points.info[key]
    return info


def _channel_columns(
    channels_of: Mapping[str, list[tuple[str, str]]],
    markers: list[str],
    *,
    source: str,
    spec_source: str,
) -> dict[str, int]:
    """The file column of each landmark channel; a marker not in the file names its role."""
    column_of = {m: i for i, m in enumerate(markers)}
    channel_column: dict[str, int] = {}
    for role, pairs in channels_of.items():
        for channel, marker in pairs:
            if marker in column_of:
                channel_column[channel] = column_of[marker]
            elif len(pairs) == 1 and role in column_of:  # a simi column map keyed by the role
                channel_column[channel] = column_of[role]
            else:
                available = ", ".join(markers[:12]) + (" ..." if len(markers) > 12 else "")
                raise DataError(
                    spec_source,
                    f"marker {marker!r} is not in {source} (it has: {available})",
                    where=f"key 'landmarks.{role}'",
                )
    return channel_column


def _filled_channels(
    lab_xyz: np.ndarray,
    residual_m: np.ndarray,
    channel_column: dict[str, int],
    markers: list[str],
    frames: np.ndarray,
    config: Mapping[str, Any],
    reconstruction_info: dict[str, Any],
) -> tuple[dict[str, np.ndarray], dict[str, str], dict[str, Any], dict[str, str]]:
    """Each channel gap-filled (``kinematics.max_gap_frames``), with its residual and fill flags.

    Adds the per-channel residual summaries to ``reconstruction_info["channels"]``.
    """
    data: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    gaps: dict[str, Any] = {}
    marker_of_channel: dict[str, str] = {}
    summaries: dict[str, Any] = {}
    for channel, column in channel_column.items():
        filled, was_filled, report = fill_gaps(
            lab_xyz[:, column],
            max_gap_frames=int(config["max_gap_frames"]),
            window_frames=int(config["gap_spline_window_frames"]),
            frames=frames,
        )
        channel_residual = residual_m[:, column].copy()
        channel_residual[was_filled] = np.nan
        data[channel] = filled
        data[f"residual_{channel}"] = channel_residual
        data[f"gap_filled_{channel}"] = was_filled
        units.update({channel: "m", f"residual_{channel}": "m", f"gap_filled_{channel}": "1"})
        gaps[channel] = report.as_dict()
        marker_of_channel[channel] = markers[column]
        summaries[channel] = {
            "frames_present": int(np.isfinite(lab_xyz[:, column]).all(axis=1).sum()),
            "median_residual_m": nan_stat(np.nanmedian, channel_residual),
            "max_residual_m": nan_stat(np.nanmax, channel_residual),
        }
    reconstruction_info["channels"] = summaries
    for channel, extra in reconstruction_info.pop("rms_px_by_marker", {}).items():
        for ch, marker in marker_of_channel.items():
            if marker == channel:
                summaries[ch]["median_rms_px"] = extra
    return data, units, gaps, marker_of_channel


def _read_3d(
    trial_dir: Path,
    spec: Mapping[str, Any],
    fmt: str,
    *,
    rate: float,
    unit: str,
    spec_source: str,
    files: dict[str, Any],
) -> Any:
    """The points of a 3-D export (``points_3d``), by the reader of ``fmt``."""
    if fmt == "xmalab":
        raise DataError(
            spec_source,
            "the xmalab format needs its 2-D points (use format xmalab3d for a 3-D points export)",
            where="key 'kinematics.points_2d'",
        )
    if fmt == "dltdv" and not spec.get("points_3d"):
        raise DataError(
            spec_source,
            "dltdv needs points_2d (xypts, reconstructed here) or points_3d (xyzpts)",
            where="key 'kinematics.points_2d'",
        )
    if fmt not in POINTS_3D_READERS:
        raise DataError(
            spec_source,
            f"unknown format {fmt!r} (known: {', '.join(FORMATS)})",
            where="key 'kinematics.format'",
        )
    path = kinematics_path(trial_dir, spec, "points_3d", spec_source=spec_source)
    record_file(files, "points_3d", path)
    if fmt == "xmalab3d":
        return POINTS_3D_READERS["xmalab3d"](path)
    if fmt == "dltdv":
        residuals = kinematics_path(
            trial_dir, spec, "residuals_3d", spec_source=spec_source, required=False
        )
        if residuals is not None:
            record_file(files, "residuals_3d", residuals)
        return POINTS_3D_READERS["dltdv"](path, residuals=residuals)
    if fmt == "trc":
        points = POINTS_3D_READERS["trc"](path)
        if "length_unit" in spec and spec["length_unit"] != points.unit:
            raise DataError(
                spec_source,
                f"says {spec['length_unit']!r} but {path} is in {points.unit!r}",
                where="key 'kinematics.length_unit'",
            )
        if points.frame_rate_hz is not None and abs(points.frame_rate_hz - rate) > 1e-6 * rate:
            raise DataError(
                spec_source,
                f"says {rate:g} Hz but {path} has DataRate {points.frame_rate_hz:g}",
                where="key 'kinematics.frame_rate_hz'",
            )
        return points

    table = spec.get("table") or {}
    if not isinstance(table, Mapping):
        raise DataError(spec_source, "must be an object", where="key 'kinematics.table'")
    unknown = set(table) - {"delimiter", "decimal", "skip_lines", "frame_column"}
    if unknown:
        raise DataError(
            spec_source, f"unknown option(s) {sorted(unknown)}", where="key 'kinematics.table'"
        )
    skip = table.get("skip_lines", 0)
    if isinstance(skip, bool) or not isinstance(skip, int) or skip < 0:
        raise DataError(
            spec_source,
            f"must be a non-negative integer, got {skip!r}",
            where="key 'kinematics.table.skip_lines'",
        )
    return POINTS_3D_READERS["simi"](
        path,
        spec.get("columns"),
        delimiter=table.get("delimiter", "\t"),
        decimal=table.get("decimal", "."),
        skip_lines=skip,
        frame_column=table.get("frame_column"),
        spec_source=spec_source,
    )


def _frame_axis(
    frames_in_file: np.ndarray | None,
    xyz: np.ndarray,
    residual: np.ndarray,
    *,
    first_frame: int,
    source: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contiguous frame numbers; rows missing from a frame column become NaN rows (gaps)."""
    n = xyz.shape[0]
    if n == 0:
        raise DataError(source, "has no data rows")
    if frames_in_file is None:
        return first_frame + np.arange(n), xyz, residual
    frames = np.arange(frames_in_file[0], frames_in_file[-1] + 1)
    if len(frames) == n:
        return frames, xyz, residual
    full = np.full((len(frames), *xyz.shape[1:]), np.nan)
    full_residual = np.full((len(frames), *residual.shape[1:]), np.nan)
    rows = frames_in_file - frames[0]
    full[rows] = xyz
    full_residual[rows] = residual
    return frames, full, full_residual
