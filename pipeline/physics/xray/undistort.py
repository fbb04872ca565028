"""Undistortion of x-ray pixels: a model fitted to one calibration-grid image, saved and reloaded.

:func:`fit_undistortion` detects and matches the grid's dots
(:mod:`pipeline.physics.xray.grid_detect`) and fits one of two models: XMALab's local
weighted mean (:class:`~pipeline.physics.xray.undistort_grid.UndistortionModel`, default) or a
radial-tangential one (:class:`~pipeline.physics.xray.undistort_radial.RadialUndistortionModel`).
Models are saved as JSON (``groundrun.undistortion/1``) into an output folder and reloaded by
``kinematics.undistortion.model_file``.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import read_json_object, write_json_atomic
from pipeline.physics.xray.grid_detect import detect_grid_dots, match_grid
from pipeline.physics.xray.lwm import fit_local_weighted_mean
from pipeline.physics.xray.undistort_grid import MODEL_SCHEMA, UndistortionModel
from pipeline.physics.xray.undistort_radial import RadialUndistortionModel, fit_radial_model

__all__ = [
    "MODEL_SCHEMA",
    "RadialUndistortionModel",
    "UndistortionModel",
    "fit_undistortion",
    "load_undistortion_model",
    "save_undistortion_model",
    "undistortion_model_from_dict",
]


def fit_undistortion(
    image: np.ndarray,
    *,
    spacing_px: float | None = None,
    centre_px: tuple[float, float] | None = None,
    polarity: str = "bright",
    n_neighbours: int = 12,
    min_area_px: float = 12.0,
    max_area_px: float = 5000.0,
    min_circularity: float = 0.75,
    area_tolerance: float = 0.5,
    match_tolerance: float = 0.3,
    refine_iterations: int = 2,
    lookup_step_px: float = 4.0,
    model: str = "local_weighted_mean",
    source: str = "grid image",
) -> UndistortionModel | RadialUndistortionModel:
    """Detect, match and fit: an :class:`UndistortionModel` from one calibration-grid image.

    Parameters
    ----------
    image : ndarray, shape (height, width)
        The grid image.
    spacing_px, centre_px, polarity
        As in :func:`match_grid` and :func:`detect_grid_dots` (from ``trial.json``'s ``undistortion``).
    n_neighbours, min_area_px, max_area_px, min_circularity, area_tolerance, match_tolerance, refine_iterations, lookup_step_px
        Settings ``kinematics.lwm_neighbours``, ``grid_min_blob_area_px``, ``grid_max_blob_area_px``,
        ``grid_min_circularity``, ``grid_blob_area_tolerance``, ``grid_match_tolerance``,
        ``undistort_refine_iterations``, ``undistort_lookup_step_px``.
    model : {"local_weighted_mean", "radial"}
        XMALab's local weighted mean (default), or an OpenCV-style radial-tangential model
        (:func:`fit_radial_model`), which suits intensifiers whose distortion is close to radial.
    source : str
        Named in errors (the image file).

    Returns
    -------
    UndistortionModel or RadialUndistortionModel
        ``info`` records the spacing, angle, origin, dot counts and the RMS / max residual of the
        fitted maps at the control points (px).

    Raises
    ------
    DataError
        Too few dots found or matched (names ``source``).
    """
    height, width = np.asarray(image).shape[:2]
    dots = detect_grid_dots(
        image,
        polarity=polarity,
        min_area_px=min_area_px,
        max_area_px=max_area_px,
        min_circularity=min_circularity,
        area_tolerance=area_tolerance,
    )
    try:
        match = match_grid(
            dots,
            image_size_px=(width, height),
            spacing_px=spacing_px,
            centre_px=centre_px,
            tolerance=match_tolerance,
        )
    except ValueError as exc:
        raise DataError(source, f"calibration grid not found: {exc}") from None
    if len(match.distorted) < max(3 * n_neighbours, 30):
        raise DataError(
            source,
            f"only {len(match.distorted)} of {len(dots)} dots matched to the grid; need at least {max(3 * n_neighbours, 30)}",
        )
    if model == "radial":
        radial = fit_radial_model(
            match, image_size_px=(int(width), int(height)), spacing_px=spacing_px
        )
        radial.info.update({"n_dots_detected": len(dots), "polarity": polarity})
        return radial
    if model != "local_weighted_mean":
        raise ValueError(f"model must be 'local_weighted_mean' or 'radial', got {model!r}")
    undistort_map = fit_local_weighted_mean(match.distorted, match.ideal, n_neighbours=n_neighbours)
    distort_map = fit_local_weighted_mean(match.ideal, match.distorted, n_neighbours=n_neighbours)
    back = undistort_map(match.distorted) - match.ideal
    error = np.hypot(back[:, 0], back[:, 1])
    info = {
        "n_dots_detected": len(dots),
        "n_dots_matched": len(match.distorted),
        "spacing_px": match.spacing_px,
        "angle_deg": float(np.degrees(match.angle_rad)),
        "origin_px": match.origin_px.tolist(),
        "lattice_deg": match.lattice_deg,
        "polarity": polarity,
        "n_neighbours": n_neighbours,
        "fit_rms_px": float(np.sqrt(np.mean(error**2))),
        "fit_max_px": float(error.max()),
        "max_displacement_px": float(np.hypot(*(match.distorted - match.ideal).T).max()),
    }
    return UndistortionModel(
        image_size_px=(int(width), int(height)),
        undistort_map=undistort_map,
        distort_map=distort_map,
        refine_iterations=refine_iterations,
        lookup_step_px=lookup_step_px,
        info=info,
    )


def save_undistortion_model(
    model: UndistortionModel | RadialUndistortionModel, destination: str | os.PathLike
) -> None:
    """Write a model as JSON atomically (into an output folder, never beside raw data)."""
    write_json_atomic(destination, model.to_dict())


def load_undistortion_model(path: str | os.PathLike) -> UndistortionModel | RadialUndistortionModel:
    """Read a model saved by :func:`save_undistortion_model` (read-only).

    Raises
    ------
    DataError
        Naming the file and the line or key: not found, not UTF-8 JSON (cut short, a NaN),
        or not a model.
    """
    values = read_json_object(path, "undistortion model file")
    return undistortion_model_from_dict(values, source=os.fspath(path))


def undistortion_model_from_dict(
    values: dict[str, Any], *, source: str = "undistortion model"
) -> UndistortionModel | RadialUndistortionModel:
    """Rebuild either kind of model from its ``to_dict()`` (dispatching on ``"model"``)."""
    if isinstance(values, dict) and not isinstance(values.get("info", {}), dict):
        raise DataError(source, "must be an object (the fit's record)", where="key 'info'")
    if isinstance(values, dict) and values.get("model") == "radial":
        return RadialUndistortionModel.from_dict(values, source=source)
    return UndistortionModel.from_dict(values, source=source)
