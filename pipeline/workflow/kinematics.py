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
from pipeline.fileio import sha256_of_file
from pipeline.io import POINTS_2D_READERS, POINTS_3D_READERS
from pipeline.io.grid_image import read_grid_image
from pipeline.io.mayacam import read_mayacam
from pipeline.io.xmalab import read_dlt_coefficients
from pipeline.physics.xray import dlt
from pipeline.physics.xray.dlt import PixelConvention, to_lab_frame
from pipeline.physics.xray.gaps import fill_gaps
from pipeline.physics.xray.undistort import fit_undistortion, load_undistortion_model
from pipeline.timeseries import TimeSeries
from pipeline.validation import check_option, check_range

__all__ = ["FORMATS", "load_trial_kinematics", "resolve_landmarks"]

FORMATS = ("xmalab", "xmalab3d", "dltdv", "simi", "trc")
# Undistortion models by the SHA-256 of their JSON file, or of their grid image and fit options.
_MODELS: dict[str, Any] = {}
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
    if not isinstance(kinematics_spec, Mapping):
        raise DataError(spec_source, "must be an object", where="key 'kinematics'")
    spec = dict(kinematics_spec)
    config = settings["kinematics"]
    channels_of = resolve_landmarks(landmarks, source=spec_source)
    fmt = check_option(spec.get("format"), FORMATS, name="kinematics.format", source=spec_source)
    rate = check_range(
        spec.get("frame_rate_hz"),
        name="kinematics.frame_rate_hz",
        low=0,
        low_inclusive=False,
        unit="Hz",
        source=spec_source,
    )
    first_frame = spec.get("first_frame", 1)
    if isinstance(first_frame, bool) or not isinstance(first_frame, int):
        raise DataError(
            spec_source,
            f"must be an integer frame number, got {first_frame!r}",
            where="key 'kinematics.first_frame'",
        )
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
        markers, xyz, residual, reconstruction_info = _from_2d(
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
        if points.unit is not None:
            unit = points.unit
        markers, xyz, frames_in_file = points.markers, points.xyz, points.frames
        residual = np.full(xyz.shape[:2], np.nan)
        reconstruction_info = {"reconstructed_here": False}
        if points.residuals is not None:
            reconstruction_info["file_residual_median"] = {
                m: _nan_stat(np.nanmedian, points.residuals[:, i]) for i, m in enumerate(markers)
            }
            reconstruction_info["file_residual_note"] = (
                "DLTdv xyzres: RMS of the DLT equations (about pixels), not metres"
            )
        for key in ("filter_hz",):
            if key in points.info:
                reconstruction_info[key] = points.info[key]

    frames, xyz, residual = _frame_axis(
        frames_in_file, xyz, residual, first_frame=first_frame, source=_main_file(files)
    )
    column_of = {m: i for i, m in enumerate(markers)}
    channel_column: dict[str, int] = {}
    for role, pairs in channels_of.items():
        for channel, marker in pairs:
            if marker in column_of:
                channel_column[channel] = column_of[marker]
            elif (
                len(pairs) == 1 and role in column_of
            ):  # a simi column map keyed by the role itself
                channel_column[channel] = column_of[role]
            else:
                available = ", ".join(markers[:12]) + (" ..." if len(markers) > 12 else "")
                raise DataError(
                    spec_source,
                    f"marker {marker!r} is not in {_main_file(files)} (it has: {available})",
                    where=f"key 'landmarks.{role}'",
                )
    unit_to_m = _UNIT_TO_M[unit]
    lab = spec.get("lab_frame") or {}
    if not isinstance(lab, Mapping):
        raise DataError(
            spec_source,
            "must be an object with rotation and origin_m",
            where="key 'kinematics.lab_frame'",
        )

    try:
        rotation = None if lab.get("rotation") is None else np.asarray(lab["rotation"], dtype=float)
        origin = None if lab.get("origin_m") is None else np.asarray(lab["origin_m"], dtype=float)
    except (TypeError, ValueError):
        raise DataError(
            spec_source, "rotation and origin_m must be numbers", where="key 'kinematics.lab_frame'"
        ) from None
    lab_xyz = to_lab_frame(
        xyz,
        unit_to_m=unit_to_m,
        rotation=rotation,
        origin_m=origin,
        source=spec_source,
        tolerance=float(config["rotation_orthonormal_tolerance"]),
    )
    max_gap = int(config["max_gap_frames"])
    data: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    gaps: dict[str, Any] = {}
    marker_of_channel: dict[str, str] = {}
    summaries: dict[str, Any] = {}
    for channel, column in channel_column.items():
        filled, was_filled, report = fill_gaps(
            lab_xyz[:, column],
            max_gap_frames=max_gap,
            window_frames=int(config["gap_spline_window_frames"]),
            frames=frames,
        )
        channel_residual = residual[:, column] * unit_to_m
        channel_residual[was_filled] = np.nan
        data[channel] = filled
        data[f"residual_{channel}"] = channel_residual
        data[f"gap_filled_{channel}"] = was_filled
        units.update({channel: "m", f"residual_{channel}": "m", f"gap_filled_{channel}": "1"})
        gaps[channel] = report.as_dict()
        marker_of_channel[channel] = markers[column]
        summaries[channel] = {
            "frames_present": int(np.isfinite(lab_xyz[:, column]).all(axis=1).sum()),
            "median_residual_m": _nan_stat(np.nanmedian, channel_residual),
            "max_residual_m": _nan_stat(np.nanmax, channel_residual),
        }
    reconstruction_info["channels"] = summaries
    for channel, extra in reconstruction_info.pop("rms_px_by_marker", {}).items():
        for ch, marker in marker_of_channel.items():
            if marker == channel:
                summaries[ch]["median_rms_px"] = extra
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


def _nan_stat(function, values: np.ndarray) -> float | None:
    """``function`` (np.nanmedian, np.nanmax) of the finite values, or None if there are none."""
    values = np.asarray(values, dtype=float)
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return None
    plain = {np.nanmedian: np.median, np.nanmax: np.max}.get(function, function)
    return float(plain(finite))


def _main_file(files: Mapping[str, Any]) -> str:
    for key in ("points_2d", "points_3d"):
        if key in files:
            return files[key]["path"]
    return "the landmark file"


def _trial_path(
    trial_dir: Path,
    spec: Mapping[str, Any],
    key: str,
    *,
    spec_source: str,
    required: bool = True,
    inside: bool = True,
):
    value = spec.get(key)
    if value is None or value == "":
        if required:
            raise DataError(
                spec_source, "required for this format", where=f"key 'kinematics.{key}'"
            )
        return None
    if not isinstance(value, str):
        raise DataError(
            spec_source, f"must be a path (string), got {value!r}", where=f"key 'kinematics.{key}'"
        )
    return _resolve(
        trial_dir, value, where=f"key 'kinematics.{key}'", spec_source=spec_source, inside=inside
    )


def _resolve(
    trial_dir: Path, value: str, *, where: str, spec_source: str, inside: bool = True
) -> Path:
    path = Path(value)
    if not path.is_absolute():
        path = trial_dir / path
    if inside:
        try:
            path.resolve().relative_to(trial_dir.resolve())
        except ValueError:
            raise DataError(
                spec_source, f"{value!r} is outside the trial folder", where=where
            ) from None
    return path


def _record(files: dict, key: str, path: Path) -> None:

    try:
        digest = sha256_of_file(path)
    except FileNotFoundError:
        raise DataError(path, "file not found") from None
    except IsADirectoryError:
        raise DataError(path, "is a folder, not a file") from None
    files[key] = {"path": os.fspath(path), "sha256": digest}


def _read_3d(trial_dir, spec, fmt, *, rate, unit, spec_source, files):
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
    path = _trial_path(trial_dir, spec, "points_3d", spec_source=spec_source)
    _record(files, "points_3d", path)
    if fmt == "xmalab3d":
        return POINTS_3D_READERS["xmalab3d"](path)
    if fmt == "dltdv":
        residuals = _trial_path(
            trial_dir, spec, "residuals_3d", spec_source=spec_source, required=False
        )
        if residuals is not None:
            _record(files, "residuals_3d", residuals)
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


def _frame_axis(frames_in_file, xyz, residual, *, first_frame: int, source: str):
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


def _pixel_convention(spec, *, spec_source):

    value = spec.get("pixel_convention")
    where = "key 'kinematics.pixel_convention'"
    if not isinstance(value, Mapping):
        raise DataError(
            spec_source,
            "required for 2-D exports (the file does not record its pixel origin, y axis or distortion)",
            where=where,
        )
    origin = value.get("origin")
    if isinstance(origin, bool) or origin not in (0, 1):
        raise DataError(
            spec_source,
            f"must be 0 or 1, got {origin!r}",
            where="key 'kinematics.pixel_convention.origin'",
        )
    y_axis = check_option(
        value.get("y_axis"),
        ("down", "up"),
        name="kinematics.pixel_convention.y_axis",
        source=spec_source,
    )
    distorted = value.get("distorted")
    if not isinstance(distorted, bool):
        raise DataError(
            spec_source,
            f"must be true or false, got {distorted!r}",
            where="key 'kinematics.pixel_convention.distorted'",
        )
    return PixelConvention(int(origin), y_axis), distorted


def _per_camera(value, n_cameras, *, key, spec_source):
    if not isinstance(value, list) or len(value) != n_cameras:
        raise DataError(
            spec_source,
            f"must be a list with one entry per camera ({n_cameras})",
            where=f"key '{key}'",
        )
    return value


def _from_2d(trial_dir, spec, fmt, wanted_markers, *, config, spec_source, files, info):

    path = _trial_path(trial_dir, spec, "points_2d", spec_source=spec_source)
    _record(files, "points_2d", path)
    if fmt == "xmalab":
        points = POINTS_2D_READERS["xmalab"](path)
    else:
        offsets = _trial_path(trial_dir, spec, "offsets", spec_source=spec_source, required=False)
        if offsets is not None:
            _record(files, "offsets", offsets)
        points = POINTS_2D_READERS["dltdv"](path, offsets=offsets)
    n_cameras = points.n_cameras
    if n_cameras < 2:
        raise DataError(path, f"has {n_cameras} camera; 3-D reconstruction needs at least 2")
    if points.offsets is not None:
        info["camera_offsets_frames"] = sorted({tuple(row) for row in points.offsets.tolist()})[:10]
    convention, distorted = _pixel_convention(spec, spec_source=spec_source)
    info["pixel_convention"] = {
        "origin": convention.origin,
        "y_axis": convention.y_axis,
        "distorted": distorted,
    }

    image_sizes: list[tuple[int, int] | None] = [None] * n_cameras
    if spec.get("image_size_px") is not None:
        sizes = _per_camera(
            spec["image_size_px"],
            n_cameras,
            key="kinematics.image_size_px",
            spec_source=spec_source,
        )
        for c, size in enumerate(sizes):
            if not (
                isinstance(size, list)
                and len(size) == 2
                and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)
            ):
                raise DataError(
                    spec_source,
                    f"must be [width, height] in pixels, got {size!r}",
                    where=f"key 'kinematics.image_size_px[{c}]'",
                )
            image_sizes[c] = (size[0], size[1])

    if spec.get("dlt_coefficients"):
        dlt_path = _trial_path(trial_dir, spec, "dlt_coefficients", spec_source=spec_source)
        _record(files, "dlt_coefficients", dlt_path)
        coefficients = read_dlt_coefficients(dlt_path, n_cameras=n_cameras)
    elif spec.get("camera_calibrations"):
        entries = _per_camera(
            spec["camera_calibrations"],
            n_cameras,
            key="kinematics.camera_calibrations",
            spec_source=spec_source,
        )
        coefficients = np.empty((n_cameras, 11))
        for c, entry in enumerate(entries):
            if not isinstance(entry, str):
                raise DataError(
                    spec_source,
                    f"must be a path, got {entry!r}",
                    where=f"key 'kinematics.camera_calibrations[{c}]'",
                )
            cam_path = _resolve(
                trial_dir,
                entry,
                where=f"key 'kinematics.camera_calibrations[{c}]'",
                spec_source=spec_source,
            )
            _record(files, f"camera_calibrations[{c}]", cam_path)
            calibration = read_mayacam(
                cam_path, rotation_tolerance=float(config["rotation_orthonormal_tolerance"])
            )
            coefficients[c] = dlt.dlt_from_mayacam(calibration)
            _agree(image_sizes, c, calibration.image_size_px, cam_path, spec_source)
    else:
        raise DataError(
            spec_source,
            "2-D points need dlt_coefficients or camera_calibrations",
            where="key 'kinematics.dlt_coefficients'",
        )

    models = _undistortion_models(
        trial_dir,
        spec,
        n_cameras,
        distorted,
        image_sizes,
        config=config,
        spec_source=spec_source,
        files=files,
    )
    needs_height = distorted or convention != dlt.DLT_CONVENTION
    for c in range(n_cameras):
        if needs_height and image_sizes[c] is None:
            raise DataError(
                spec_source,
                f"camera {c + 1}: the image height is needed to convert {convention.origin}-based, y-{convention.y_axis} pixels",
                where="key 'kinematics.image_size_px'",
            )
    column_of = {m: i for i, m in enumerate(points.markers)}
    selected = sorted({column_of[m] for m in wanted_markers if m in column_of})
    xy = points.xy[:, selected]  # (n_frames, n_selected, n_cameras, 2)
    n_frames = xy.shape[0]
    pixels = np.empty((n_cameras, n_frames * len(selected), 2))
    lost = {}
    for c in range(n_cameras):
        height = None if image_sizes[c] is None else image_sizes[c][1]
        camera_xy = xy[:, :, c].reshape(-1, 2)
        canonical = dlt.convert_pixels(
            camera_xy, source=convention, target=dlt.CANONICAL, image_height=height
        )
        if distorted:
            before = np.isfinite(canonical).all(axis=1)
            canonical = models[c].undistort(canonical)
            lost[f"camera {c + 1}"] = int((before & ~np.isfinite(canonical).all(axis=1)).sum())
        pixels[c] = dlt.convert_pixels(
            canonical, source=dlt.CANONICAL, target=dlt.DLT_CONVENTION, image_height=height
        )
    result = dlt.reconstruct_points(pixels, coefficients)
    xyz = np.full((n_frames, len(points.markers), 3), np.nan)
    residual = np.full((n_frames, len(points.markers)), np.nan)
    xyz[:, selected] = result.xyz.reshape(n_frames, len(selected), 3)
    residual[:, selected] = result.residual.reshape(n_frames, len(selected))
    rms = result.rms_px.reshape(n_frames, len(selected))
    if distorted:
        info["undistortion"] = {}
        for c in range(n_cameras):
            model_dict = models[c].to_dict()
            image = files.get(f"undistortion.grid_images[{c}]")
            if image is not None:  # this trial's copy of the (possibly shared, cached) grid image
                model_dict["info"] = dict(model_dict["info"], image=image["path"])
            info["undistortion"][f"camera {c + 1}"] = model_dict
        info["undistortion_points_outside_grid"] = lost
    reconstruction = {
        "reconstructed_here": True,
        "n_cameras": n_cameras,
        "dlt_pixel_convention": "1-based, y up, undistorted",
        "image_size_px": [list(s) if s else None for s in image_sizes],
        "dlt_coefficients": coefficients.tolist(),
        "residual_definition": "sqrt(2 sum_c d_c^2 / (2 n_cameras - 3)), d_c = distance from camera c's ray (m)",
        "rms_px_by_marker": {
            points.markers[s]: _nan_stat(np.nanmedian, rms[:, i]) for i, s in enumerate(selected)
        },
    }
    return points.markers, xyz, residual, reconstruction


def _agree(image_sizes, c, size, path, spec_source):
    if image_sizes[c] is None:
        image_sizes[c] = tuple(size)
    elif tuple(image_sizes[c]) != tuple(size):
        raise DataError(
            spec_source,
            f"camera {c + 1} is {list(image_sizes[c])} px but {path} says {list(size)}",
            where="key 'kinematics.image_size_px'",
        )


def _undistortion_models(
    trial_dir, spec, n_cameras, distorted, image_sizes, *, config, spec_source, files
):
    if not distorted:
        return [None] * n_cameras

    value = spec.get("undistortion")
    where = "key 'kinematics.undistortion'"
    if not isinstance(value, Mapping):
        raise DataError(
            spec_source,
            "distorted points need an undistortion (grid_images or model_file)",
            where=where,
        )
    models = []
    if value.get("model_file"):
        entries = value["model_file"]
        entries = [entries] * n_cameras if isinstance(entries, str) and n_cameras == 1 else entries
        entries = _per_camera(
            entries, n_cameras, key="kinematics.undistortion.model_file", spec_source=spec_source
        )
        for c, entry in enumerate(entries):
            key = f"kinematics.undistortion.model_file[{c}]"
            if not isinstance(entry, str):
                raise DataError(spec_source, f"must be a path, got {entry!r}", where=f"key '{key}'")
            model_path = _resolve(
                trial_dir, entry, where=f"key '{key}'", spec_source=spec_source, inside=False
            )
            _record(files, f"undistortion.model_file[{c}]", model_path)
            digest = files[f"undistortion.model_file[{c}]"]["sha256"]
            model = _MODELS.get(digest)
            if model is None:  # a model reused trial after trial is parsed once per process
                model = load_undistortion_model(model_path)
                _remember(digest, model)
            _agree(image_sizes, c, model.image_size_px, model_path, spec_source)
            models.append(model)
        return models
    entries = _per_camera(
        value.get("grid_images"),
        n_cameras,
        key="kinematics.undistortion.grid_images",
        spec_source=spec_source,
    )
    spacing = value.get("grid_spacing_px")
    if spacing is not None:
        spacing = check_range(
            spacing,
            name="kinematics.undistortion.grid_spacing_px",
            low=0,
            low_inclusive=False,
            unit="px",
            source=spec_source,
        )
    polarity = check_option(
        value.get("blob_polarity", "bright"),
        ("bright", "dark"),
        name="kinematics.undistortion.blob_polarity",
        source=spec_source,
    )
    model_kind = check_option(
        value.get("model", "local_weighted_mean"),
        ("local_weighted_mean", "radial"),
        name="kinematics.undistortion.model",
        source=spec_source,
    )
    centres = value.get("centre_px")
    if centres is not None:
        centres = _per_camera(
            centres, n_cameras, key="kinematics.undistortion.centre_px", spec_source=spec_source
        )
    for c, entry in enumerate(entries):
        key = f"kinematics.undistortion.grid_images[{c}]"
        if not isinstance(entry, str):
            raise DataError(spec_source, f"must be a path, got {entry!r}", where=f"key '{key}'")
        image_path = _resolve(trial_dir, entry, where=f"key '{key}'", spec_source=spec_source)
        _record(files, f"undistortion.grid_images[{c}]", image_path)
        centre = None
        if centres is not None and centres[c] is not None:
            centre = centres[c]
            if not (
                isinstance(centre, list)
                and len(centre) == 2
                and all(isinstance(v, (int, float)) for v in centre)
            ):
                raise DataError(
                    spec_source,
                    f"must be [x, y] in pixels, got {centre!r}",
                    where=f"key 'kinematics.undistortion.centre_px[{c}]'",
                )
        options = {
            "spacing_px": spacing,
            "centre_px": None if centre is None else tuple(float(v) for v in centre),
            "polarity": polarity,
            "n_neighbours": int(config["lwm_neighbours"]),
            "min_area_px": float(config["grid_min_blob_area_px"]),
            "max_area_px": float(config["grid_max_blob_area_px"]),
            "min_circularity": float(config["grid_min_circularity"]),
            "area_tolerance": float(config["grid_blob_area_tolerance"]),
            "match_tolerance": float(config["grid_match_tolerance"]),
            "refine_iterations": int(config["undistort_refine_iterations"]),
            "lookup_step_px": float(config["undistort_lookup_step_px"]),
            "model": model_kind,
        }
        digest = files[f"undistortion.grid_images[{c}]"]["sha256"]
        cache_key = repr((digest, sorted(options.items())))
        model = _MODELS.get(cache_key)
        if (
            model is None
        ):  # a session's grid image, shared by its trials, is fitted once per process
            model = fit_undistortion(
                read_grid_image(image_path), source=os.fspath(image_path), **options
            )
            model.info.update(
                {"image": os.fspath(image_path), "image_sha256": digest, "model": model_kind}
            )
            _remember(cache_key, model)
        _agree(image_sizes, c, model.image_size_px, image_path, spec_source)
        models.append(model)
    return models


def _remember(key: str, model) -> None:
    if len(_MODELS) >= 8:
        _MODELS.pop(next(iter(_MODELS)))
    _MODELS[key] = model
