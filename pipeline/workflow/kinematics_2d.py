"""2-D x-ray exports to 3-D landmarks: pixel conventions, undistortion models, DLT reconstruction.

The part of :func:`pipeline.workflow.kinematics.load_trial_kinematics` for the ``xmalab`` and
``dltdv`` formats with ``points_2d``: ``trial.json``'s ``kinematics`` keys and the
``[kinematics]`` settings turned into calls of the readers (:mod:`pipeline.io`) and of
:mod:`pipeline.physics.xray`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.io import POINTS_2D_READERS
from pipeline.io.grid_image import read_grid_image
from pipeline.io.mayacam import read_mayacam
from pipeline.io.xmalab import read_dlt_coefficients
from pipeline.physics.xray import dlt
from pipeline.physics.xray.dlt import PixelConvention
from pipeline.physics.xray.undistort import fit_undistortion, load_undistortion_model
from pipeline.physics.xray.undistort_known import known_distortion
from pipeline.validation import check_option
from pipeline.workflow.kinematics_files import kinematics_path, nan_stat, record_file, resolve_path

# Undistortion models by the SHA-256 of their JSON file, or of their grid image and fit options.
_MODELS: dict[str, Any] = {}


def _pixel_convention(spec: Mapping[str, Any], *, spec_source: str) -> tuple[PixelConvention, bool]:
    """The 2-D export's pixel convention and whether its pixels are distorted.

    The values are checked by the trial schema; here only that a 2-D export gives all three.
    """
    value = spec.get("pixel_convention")
    where = "key 'kinematics.pixel_convention'"
    if not isinstance(value, Mapping):
        raise DataError(
            spec_source,
            "required for 2-D exports (the file does not record its pixel origin, y axis or distortion)",
            where=where,
        )
    for key in ("origin", "y_axis", "distorted"):
        if key not in value:
            raise DataError(
                spec_source,
                "required for 2-D exports (the file does not record it)",
                where=f"key 'kinematics.pixel_convention.{key}'",
            )
    return PixelConvention(int(value["origin"]), value["y_axis"]), bool(value["distorted"])


def _per_camera(value: Any, n_cameras: int, *, key: str, spec_source: str) -> list:
    """``value`` as a list of one entry per camera."""
    if not isinstance(value, list) or len(value) != n_cameras:
        raise DataError(
            spec_source,
            f"must be a list with one entry per camera ({n_cameras})",
            where=f"key '{key}'",
        )
    return value


def reconstruct_from_2d(
    trial_dir: Path,
    spec: Mapping[str, Any],
    fmt: str,
    wanted_markers: list[str],
    *,
    config: Mapping[str, Any],
    spec_source: str,
    extra_roots: tuple[Path, ...] = (),
    files: dict[str, Any],
    info: dict[str, Any],
) -> tuple[list[str], np.ndarray, np.ndarray, dict[str, Any]]:
    """3-D landmarks reconstructed from a 2-D export (paper section 2.1.2).

    Pixels go from the export's convention to canonical ones, are undistorted where
    distorted, go to the DLT's 1-based, y-up convention and are reconstructed by
    least-squares DLT.

    Returns
    -------
    markers : list of str
    xyz : ndarray, shape (n_frames, n_markers, 3)
        In the DLT space's unit; NaN for markers not wanted or not seen by two cameras.
    residual : ndarray, shape (n_frames, n_markers)
        Reconstruction residual, same unit.
    reconstruction : dict
        The provenance record (coefficients, conventions, RMS per marker in px).
    """
    path = kinematics_path(
        trial_dir, spec, "points_2d", spec_source=spec_source, extra_roots=extra_roots
    )
    record_file(files, "points_2d", path)
    if fmt == "xmalab":
        points = POINTS_2D_READERS["xmalab"](path)
    else:
        offsets = kinematics_path(
            trial_dir,
            spec,
            "offsets",
            spec_source=spec_source,
            extra_roots=extra_roots,
            required=False,
        )
        if offsets is not None:
            record_file(files, "offsets", offsets)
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

    image_sizes = _image_sizes(spec, n_cameras, spec_source=spec_source)
    coefficients = _dlt_coefficients(
        trial_dir,
        spec,
        n_cameras,
        image_sizes,
        config=config,
        spec_source=spec_source,
        extra_roots=extra_roots,
        files=files,
    )

    models = _undistortion_models(
        trial_dir,
        spec,
        n_cameras,
        distorted,
        image_sizes,
        config=config,
        spec_source=spec_source,
        extra_roots=extra_roots,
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
            points.markers[s]: nan_stat(np.nanmedian, rms[:, i]) for i, s in enumerate(selected)
        },
    }
    return points.markers, xyz, residual, reconstruction


def _agree(
    image_sizes: list[tuple[int, int] | None], c: int, size: Any, path: Path, spec_source: str
) -> None:
    """Take camera ``c``'s image size from ``path``, or refuse one that contradicts it."""
    if image_sizes[c] is None:
        image_sizes[c] = tuple(size)
    elif tuple(image_sizes[c]) != tuple(size):
        raise DataError(
            spec_source,
            f"camera {c + 1} is {list(image_sizes[c])} px but {path} says {list(size)}",
            where="key 'kinematics.image_size_px'",
        )


def _remember(key: str, model: Any) -> None:
    """Cache ``model`` under ``key``, dropping the oldest of at most 8."""
    if len(_MODELS) >= 8:
        _MODELS.pop(next(iter(_MODELS)))
    _MODELS[key] = model


def _image_sizes(
    spec: Mapping[str, Any], n_cameras: int, *, spec_source: str
) -> list[tuple[int, int] | None]:
    """``kinematics.image_size_px`` per camera, (width, height) px; None where not given."""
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
    return image_sizes


def _dlt_coefficients(
    trial_dir: Path,
    spec: Mapping[str, Any],
    n_cameras: int,
    image_sizes: list[tuple[int, int] | None],
    *,
    config: Mapping[str, Any],
    spec_source: str,
    extra_roots: tuple[Path, ...] = (),
    files: dict[str, Any],
) -> np.ndarray:
    """The 11 DLT coefficients per camera (n_cameras, 11): from a DLT file, or from MayaCam calibrations."""
    if spec.get("dlt_coefficients"):
        dlt_path = kinematics_path(
            trial_dir, spec, "dlt_coefficients", spec_source=spec_source, extra_roots=extra_roots
        )
        record_file(files, "dlt_coefficients", dlt_path)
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
            cam_path = resolve_path(
                trial_dir,
                entry,
                where=f"key 'kinematics.camera_calibrations[{c}]'",
                spec_source=spec_source,
                extra_roots=extra_roots,
            )
            record_file(files, f"camera_calibrations[{c}]", cam_path)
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
    return coefficients


def _undistortion_models(
    trial_dir: Path,
    spec: Mapping[str, Any],
    n_cameras: int,
    distorted: bool,
    image_sizes: list[tuple[int, int] | None],
    *,
    config: Mapping[str, Any],
    spec_source: str,
    extra_roots: tuple[Path, ...] = (),
    files: dict[str, Any],
) -> list[Any]:
    """One undistortion model per camera (None each when the pixels are not distorted).

    Read from ``undistortion.model_file`` (a model saved in an earlier run's
    provenance), or fitted to ``undistortion.grid_images``; cached per process by content.
    """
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
    if value.get("model") in ("opencv", "radial_known"):
        return _known_models(value, n_cameras, image_sizes, spec_source=spec_source)
    if value.get("model_file"):
        return _saved_models(
            trial_dir,
            value,
            n_cameras,
            image_sizes,
            spec_source=spec_source,
            extra_roots=extra_roots,
            files=files,
        )
    return _fitted_models(
        trial_dir,
        value,
        n_cameras,
        image_sizes,
        config=config,
        spec_source=spec_source,
        extra_roots=extra_roots,
        files=files,
    )


def _known_models(
    value: Mapping[str, Any],
    n_cameras: int,
    image_sizes: list[tuple[int, int] | None],
    *,
    spec_source: str,
) -> list[Any]:
    """The models of ``undistortion.cameras``: coefficients given by a calibration made elsewhere."""
    cameras = _per_camera(
        value.get("cameras"),
        n_cameras,
        key="kinematics.undistortion.cameras",
        spec_source=spec_source,
    )
    models = []
    for c, camera in enumerate(cameras):
        if image_sizes[c] is None:
            raise DataError(
                spec_source,
                f"camera {c + 1}: known distortion needs the image size",
                where="key 'kinematics.image_size_px'",
            )
        model = known_distortion(camera, image_size_px=image_sizes[c])
        model.info["source"] = f"kinematics.undistortion.cameras[{c}]"
        models.append(model)
    return models


def _saved_models(
    trial_dir: Path,
    value: Mapping[str, Any],
    n_cameras: int,
    image_sizes: list[tuple[int, int] | None],
    *,
    spec_source: str,
    extra_roots: tuple[Path, ...] = (),
    files: dict[str, Any],
) -> list[Any]:
    """The models of ``undistortion.model_file``, one per camera."""
    models = []
    entries = value["model_file"]
    entries = [entries] * n_cameras if isinstance(entries, str) and n_cameras == 1 else entries
    entries = _per_camera(
        entries, n_cameras, key="kinematics.undistortion.model_file", spec_source=spec_source
    )
    for c, entry in enumerate(entries):
        key = f"kinematics.undistortion.model_file[{c}]"
        if not isinstance(entry, str):
            raise DataError(spec_source, f"must be a path, got {entry!r}", where=f"key '{key}'")
        model_path = resolve_path(
            trial_dir,
            entry,
            where=f"key '{key}'",
            spec_source=spec_source,
            extra_roots=extra_roots,
            inside=False,
        )
        record_file(files, f"undistortion.model_file[{c}]", model_path)
        digest = files[f"undistortion.model_file[{c}]"]["sha256"]
        model = _MODELS.get(digest)
        if model is None:  # a model reused trial after trial is parsed once per process
            model = load_undistortion_model(model_path)
            _remember(digest, model)
        _agree(image_sizes, c, model.image_size_px, model_path, spec_source)
        models.append(model)
    return models


def _fitted_models(
    trial_dir: Path,
    value: Mapping[str, Any],
    n_cameras: int,
    image_sizes: list[tuple[int, int] | None],
    *,
    config: Mapping[str, Any],
    spec_source: str,
    extra_roots: tuple[Path, ...] = (),
    files: dict[str, Any],
) -> list[Any]:
    """A model fitted to each camera's ``undistortion.grid_images`` (options from the settings)."""
    models = []
    entries = _per_camera(
        value.get("grid_images"),
        n_cameras,
        key="kinematics.undistortion.grid_images",
        spec_source=spec_source,
    )
    spacing = value.get("grid_spacing_px")  # > 0, checked by the trial schema
    spacing = None if spacing is None else float(spacing)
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
        image_path = resolve_path(
            trial_dir, entry, where=f"key '{key}'", spec_source=spec_source, extra_roots=extra_roots
        )
        record_file(files, f"undistortion.grid_images[{c}]", image_path)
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
