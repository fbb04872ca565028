"""Checks of a trial description itself: ``trial.json`` against its schema, then what a schema cannot say.

Units by range (a body mass in grams, plate sizes in mm), rotations that are not
rotations, paths that leave the folder, plate channels the signal needs, corner
geometry, unreadable calibration files. Nothing here reads the data files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.io.ati_calibration import read_ati_calibration
from pipeline.schemas import schema_problems
from pipeline.trial.model import (
    BIRD_MASS_RANGE_KG,
    CORNER_AGREEMENT_M,
    PLATE_SIZE_MAX_M,
    SENSOR_DEPTH_MAX_M,
    plate_geometry_from_corners,
    resolve_inside,
)


def description_problems(folder: Path, spec: dict[str, Any], source: str) -> list[DataError]:
    """Every problem with a parsed ``trial.json``: schema violations first, then the semantic checks.

    Parameters
    ----------
    folder : Path
        The trial folder (paths in ``spec`` are relative to it).
    spec : dict
        The parsed ``trial.json``.
    source : str
        Named in the errors.

    Returns
    -------
    list of DataError
        Empty when the description is usable.
    """
    problems = [
        DataError(source, message, where=f"key '{key}'")
        for key, message in schema_problems(spec, "trial.schema.json")
    ]
    if problems:
        # still report a mass in grams: checkable on its own, and the commonest slip
        mass = spec.get("body_mass_kg")
        if isinstance(mass, int | float) and not isinstance(mass, bool) and mass > 0:
            problems.extend(_mass_problems(mass, source))
        return problems
    return _semantic_problems(folder, spec, source)


def _mass_problems(mass: float, source: str) -> list[DataError]:
    """``body_mass_kg`` outside any bird (grams or tonnes typed as kilograms)."""
    problems: list[DataError] = []
    low, high = BIRD_MASS_RANGE_KG
    if mass > high:
        problems.append(
            DataError(
                source,
                f"{mass:g} kg exceeds any bird (max {high:g} kg): the value looks like grams; give kilograms (e.g. {mass / 1000:g})",
                where="key 'body_mass_kg'",
            )
        )
    elif mass < low:
        problems.append(
            DataError(
                source,
                f"{mass:g} kg is below any bird (min {low:g} kg): is it in tonnes?",
                where="key 'body_mass_kg'",
            )
        )
    return problems


def _semantic_problems(folder: Path, spec: dict[str, Any], source: str) -> list[DataError]:
    problems = _mass_problems(spec["body_mass_kg"], source)
    for key, rel in trial_file_paths(spec):
        try:
            resolve_inside(folder, rel, source=source, key=key)
        except DataError as exc:
            problems.append(exc)
    rotations = [
        (
            "kinematics.lab_frame.rotation",
            (spec["kinematics"].get("lab_frame") or {}).get("rotation"),
        )
    ]
    rotations += [
        (f"plates[{i}].rotation", p.get("rotation")) for i, p in enumerate(spec["plates"])
    ]
    for key, matrix in rotations:
        if matrix is not None:
            problem = _rotation_problem(np.asarray(matrix, dtype=float))
            if problem:
                problems.append(DataError(source, problem, where=f"key '{key}'"))
    ids = [p["id"] for p in spec["plates"]]
    for i, plate_id in enumerate(ids):
        if plate_id in ids[:i]:
            problems.append(
                DataError(
                    source, f"plate id {plate_id} is used twice", where=f"key 'plates[{i}].id'"
                )
            )
    signal = spec["forces"]["signal"]
    for i, plate in enumerate(spec["plates"]):
        problems.extend(_plate_problems(folder, plate, i, signal, source))
    return problems


def _plate_problems(
    folder: Path, plate: dict[str, Any], i: int, signal: str, source: str
) -> list[DataError]:
    problems = []
    key = f"plates[{i}]"
    channels = plate["channels"]
    needed = (
        ("Fx", "Fy", "Fz", "CoPx", "CoPy", "CoPz")
        if signal == "lab_grf"
        else ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    )
    for component in needed:
        if component not in channels:
            problems.append(
                DataError(
                    source,
                    f"signal {signal!r} needs a {component!r} channel",
                    where=f"key '{key}.channels'",
                )
            )
    if "corners_m" in plate:
        problems.extend(_corner_problems(plate, key, source))
    for j, size in enumerate(plate.get("size_m") or []):
        if size > PLATE_SIZE_MAX_M:
            problems.append(
                DataError(
                    source,
                    f"{size:g} m exceeds any force plate ({PLATE_SIZE_MAX_M:g} m): the value looks "
                    f"like mm; give metres (e.g. {size / 1000:g})",
                    where=f"key '{key}.size_m[{j}]'",
                )
            )
    depth = plate.get("sensor_offset_h_m")
    if depth is not None and depth > SENSOR_DEPTH_MAX_M:
        problems.append(
            DataError(
                source,
                f"{depth:g} m below the surface exceeds any sensor mounting ({SENSOR_DEPTH_MAX_M:g} m): "
                f"the value looks like mm; give metres (e.g. {depth / 1000:g})",
                where=f"key '{key}.sensor_offset_h_m'",
            )
        )
    if signal == "lab_grf":
        return problems
    if "sensor_offset_h_m" not in plate:
        problems.append(
            DataError(
                source,
                "required for the centre of pressure (sensor depth below the surface, m)",
                where=f"key '{key}.sensor_offset_h_m'",
            )
        )
    if "origin_m" not in plate and "corners_m" not in plate:
        problems.append(
            DataError(
                source,
                "required (lab position of the plate-surface centre, m), or corners_m",
                where=f"key '{key}.origin_m'",
            )
        )
    calibration = plate.get("calibration") or {}
    if signal == "volts":
        has_matrix = calibration.get("matrix") is not None
        has_file = calibration.get("file") is not None
        if has_matrix == has_file:
            problems.append(
                DataError(
                    source,
                    "signal 'volts' needs exactly one of 'matrix' (6x6) or 'file' (ATI .cal)",
                    where=f"key '{key}.calibration'",
                )
            )
        elif has_matrix and "torque_unit" not in calibration:
            problems.append(
                DataError(
                    source,
                    "required with a matrix: 'N·m' or 'N·mm' per V",
                    where=f"key '{key}.calibration.torque_unit'",
                )
            )
        elif has_file:
            try:
                path = resolve_inside(
                    folder, calibration["file"], source=source, key=f"{key}.calibration.file"
                )
                read_ati_calibration(path)
            except DataError as exc:
                problems.append(exc)
    elif "torque_unit" not in calibration:
        problems.append(
            DataError(
                source,
                "required for signal 'forces': the file's torque unit, 'N·m' or 'N·mm'",
                where=f"key '{key}.calibration.torque_unit'",
            )
        )
    for window_key in ("bias_window_s", "drift_window_s"):
        window = plate.get(window_key)
        if window is not None and not window[0] < window[1]:
            problems.append(
                DataError(
                    source,
                    f"start must be before stop; got {window}",
                    where=f"key '{key}.{window_key}'",
                )
            )
    return problems


def _corner_problems(plate: dict[str, Any], key: str, source: str) -> list[DataError]:
    corners = np.asarray(plate["corners_m"], dtype=float)
    where = f"key '{key}.corners_m'"
    if np.ptp(corners[:, 1]) > CORNER_AGREEMENT_M:
        return [
            DataError(
                source,
                "the corners are not at one height: the surface must be level (lab y up)",
                where=where,
            )
        ]
    centre, size = plate_geometry_from_corners(corners)
    edges = np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1)
    if (
        abs(edges[0] - edges[2]) > CORNER_AGREEMENT_M
        or abs(edges[1] - edges[3]) > CORNER_AGREEMENT_M
    ):
        return [
            DataError(
                source,
                "the corners do not form a rectangle (in order around the edge)",
                where=where,
            )
        ]
    problems = []
    if (
        "origin_m" in plate
        and np.linalg.norm(centre - np.asarray(plate["origin_m"], float)) > CORNER_AGREEMENT_M
    ):
        problems.append(
            DataError(
                source,
                f"origin_m {plate['origin_m']} is not the corners' centre {centre.round(4).tolist()}",
                where=where,
            )
        )
    if (
        "size_m" in plate
        and np.max(np.abs(size - np.asarray(plate["size_m"], float))) > CORNER_AGREEMENT_M
    ):
        problems.append(
            DataError(
                source,
                f"size_m {plate['size_m']} is not the corners' extent along x and z {size.round(4).tolist()}",
                where=where,
            )
        )
    return problems


def _rotation_problem(matrix: np.ndarray, tolerance: float = 1e-6) -> str | None:
    # A tolerance on orthonormality, not a tuning knob: 1e-6 admits 6-digit typed matrices.
    if not np.allclose(matrix @ matrix.T, np.eye(3), atol=tolerance):
        return "is not orthonormal (R Rᵀ ≠ I)"
    if np.linalg.det(matrix) < 0:
        return "is a reflection (det = −1), not a rotation; the lab frame is right-handed"
    return None


def trial_file_paths(spec: dict[str, Any]) -> list[tuple[str, str]]:
    """The ``(key, relative path)`` of every file a schema-valid ``trial.json`` names."""
    paths = [("forces.file", spec["forces"]["file"])]
    kin = spec["kinematics"]
    for name in ("points_2d", "points_3d", "dlt_coefficients", "offsets"):
        if kin.get(name):
            paths.append((f"kinematics.{name}", kin[name]))
    for j, image in enumerate((kin.get("undistortion") or {}).get("grid_images", []) or []):
        paths.append((f"kinematics.undistortion.grid_images[{j}]", image))
    for i, plate in enumerate(spec["plates"]):
        cal_file = (plate.get("calibration") or {}).get("file")
        if cal_file:
            paths.append((f"plates[{i}].calibration.file", cal_file))
    if not spec["segment_table"].startswith("builtin:"):
        paths.append(("segment_table", spec["segment_table"]))
    return paths
