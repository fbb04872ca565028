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
    force_recordings,
    plate_geometry_from_corners,
    plate_recording,
    resolve_inside,
)

#: How ``groundrun init`` marks a value it could not infer; ``validate`` names each one left.
PLACEHOLDER_PREFIX = "FILL IN:"


def placeholder_problems(spec: Any, source: str, key: str = "") -> list[DataError]:
    """One problem per placeholder value left in a description (keys in file order).

    Examples
    --------
    >>> [str(p) for p in placeholder_problems({"body_mass_kg": "FILL IN: body mass (kg)"}, "trial.json")]
    ["trial.json: key 'body_mass_kg': placeholder left by groundrun init: body mass (kg)"]
    """
    # a placeholder path from lab.json is rebased onto the trial folder ("../FILL IN: …")
    if isinstance(spec, str) and PLACEHOLDER_PREFIX in spec:
        what = spec.partition(PLACEHOLDER_PREFIX)[2].strip()
        return [
            DataError(source, f"placeholder left by groundrun init: {what}", where=f"key '{key}'")
        ]
    if isinstance(spec, dict):
        return [
            p
            for k, v in spec.items()
            for p in placeholder_problems(v, source, f"{key}.{k}" if key else str(k))
        ]
    if isinstance(spec, list):
        return [
            p for i, v in enumerate(spec) for p in placeholder_problems(v, source, f"{key}[{i}]")
        ]
    return []


def schema_problems_beside_placeholders(spec: Any, schema: str, source: str) -> list[DataError]:
    """Schema violations of ``spec``, leaving out those of its placeholders (and their parents')."""
    marked = [p.where.removeprefix("key ").strip("'") for p in placeholder_problems(spec, source)]
    return [
        DataError(source, message, where=f"key '{key}'")
        for key, message in schema_problems(spec, schema)
        # a placeholder's own type error, or its parent's, says nothing more
        if not (key and any(m == key or m.startswith((f"{key}.", f"{key}[")) for m in marked))
    ]


def description_problems(
    folder: Path, spec: dict[str, Any], source: str, *, extra_roots: tuple[Path, ...] = ()
) -> list[DataError]:
    """Every problem with a parsed ``trial.json``: schema violations first, then the semantic checks.

    Parameters
    ----------
    folder : Path
        The trial folder (paths in ``spec`` are relative to it).
    spec : dict
        The parsed ``trial.json``.
    source : str
        Named in the errors.
    extra_roots : tuple of Path
        Folders besides ``folder`` that paths may lie in (a lab description's folder).

    Returns
    -------
    list of DataError
        Empty when the description is usable.
    """
    problems = placeholder_problems(spec, source) + schema_problems_beside_placeholders(
        spec, "trial.schema.json", source
    )
    if problems:
        # still report a mass in grams: checkable on its own, and the commonest slip
        mass = spec.get("body_mass_kg")
        if isinstance(mass, int | float) and not isinstance(mass, bool) and mass > 0:
            problems.extend(_mass_problems(mass, source))
        return problems
    return _semantic_problems(folder, spec, source, extra_roots)


def _unit_hint(value: float, high: float, small_unit: str, unit: str) -> str:
    # Suggest the value divided by 1000 only where that is plausible: 1e308 "grams"
    # are no bird either, and a suggestion of 1e+305 kg would mislead.
    if value / 1000 <= high:
        return f"the value looks like {small_unit}; give {unit} (e.g. {value / 1000:g})"
    return f"not a plausible value in {small_unit} either; give {unit}"


def _mass_problems(mass: float, source: str) -> list[DataError]:
    """``body_mass_kg`` outside any bird (grams or tonnes typed as kilograms)."""
    problems: list[DataError] = []
    low, high = BIRD_MASS_RANGE_KG
    if mass > high:
        problems.append(
            DataError(
                source,
                f"{mass:g} kg exceeds any bird (max {high:g} kg): "
                + _unit_hint(mass, high, "grams", "kilograms"),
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


def _semantic_problems(
    folder: Path, spec: dict[str, Any], source: str, extra_roots: tuple[Path, ...] = ()
) -> list[DataError]:
    problems = _mass_problems(spec["body_mass_kg"], source)
    for key, rel in trial_file_paths(spec):
        try:
            resolve_inside(folder, rel, source=source, key=key, extra_roots=extra_roots)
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
    recordings = force_recordings(spec["forces"])
    problems.extend(_recording_problems(spec, recordings, source))
    for i, plate in enumerate(spec["plates"]):
        recording = recordings.get(plate_recording(plate, recordings))
        if recording is None:
            continue  # named by _recording_problems
        signal = recording.get("signal", "volts")
        problems.extend(_plate_problems(folder, plate, i, signal, source, extra_roots))
    problems.extend(_undistortion_problems(spec["kinematics"], source))
    return problems


def _recording_problems(
    spec: dict[str, Any], recordings: dict[str, dict[str, Any]], source: str
) -> list[DataError]:
    """Recordings missing a key, plates naming no recording or an unknown one, sync naming one."""
    problems = []
    several = bool(spec["forces"].get("recordings"))
    for name, recording in recordings.items():
        for key in ("format", "sample_rate_hz", "signal"):
            if key not in recording:
                problems.append(
                    DataError(
                        source,
                        f"recording {name!r} needs {key!r} (here or in forces)",
                        where=f"key 'forces.recordings.{name}.{key}'",
                    )
                )
    reference = spec["forces"].get("reference_recording")
    if reference is not None and reference not in recordings:
        problems.append(
            DataError(
                source,
                f"no recording {reference!r} (recordings: {', '.join(recordings)})",
                where="key 'forces.reference_recording'",
            )
        )
    for i, plate in enumerate(spec["plates"]):
        name = plate.get("recording")
        if name is None and several and len(recordings) > 1:
            problems.append(
                DataError(
                    source,
                    f"several force recordings ({', '.join(recordings)}): name this plate's",
                    where=f"key 'plates[{i}].recording'",
                )
            )
        elif name is not None and name not in recordings:
            problems.append(
                DataError(
                    source,
                    f"no recording {name!r} in forces (recordings: {', '.join(recordings)})",
                    where=f"key 'plates[{i}].recording'",
                )
            )
        for unit in ("bias_window", "drift_window"):
            if plate.get(f"{unit}_s") is not None and plate.get(f"{unit}_samples") is not None:
                problems.append(
                    DataError(
                        source,
                        f"give {unit}_s or {unit}_samples, not both",
                        where=f"key 'plates[{i}].{unit}_samples'",
                    )
                )
            window = plate.get(f"{unit}_samples")
            if window is not None and not window[0] < window[1]:
                problems.append(
                    DataError(
                        source,
                        f"start {window[0]} must come before stop {window[1]}",
                        where=f"key 'plates[{i}].{unit}_samples'",
                    )
                )
    sync = spec["sync"]
    named = sync.get("trigger_recording")
    if named is not None and named not in recordings:
        problems.append(
            DataError(
                source,
                f"no recording {named!r} in forces (recordings: {', '.join(recordings)})",
                where="key 'sync.trigger_recording'",
            )
        )
    return problems


def _undistortion_problems(kinematics: dict[str, Any], source: str) -> list[DataError]:
    """Known camera distortions whose model and coefficients disagree, or that fold the image."""
    spec = kinematics.get("undistortion") or {}
    model = spec.get("model")
    cameras = spec.get("cameras")
    problems = []
    if cameras and model not in ("opencv", "radial_known"):
        return [
            DataError(
                source,
                f"known coefficients (cameras) need model 'opencv' or 'radial_known', not {model!r}",
                where="key 'kinematics.undistortion.model'",
            )
        ]
    sizes = kinematics.get("image_size_px")
    for c, camera in enumerate(cameras or []):
        key = f"kinematics.undistortion.cameras[{c}]"
        kind = "opencv" if "camera_matrix" in camera else "radial_known"
        if kind != model:
            problems.append(
                DataError(
                    source,
                    f"model {model!r} but camera {c + 1} gives {kind} coefficients",
                    where=f"key '{key}'",
                )
            )
            continue
        size = sizes[c] if sizes and c < len(sizes) else None
        if size is None:
            problems.append(
                DataError(
                    source,
                    "known distortion needs each camera's image size [width, height] (px)",
                    where="key 'kinematics.image_size_px'",
                )
            )
            continue
        problem = known_distortion_problem(camera, size)
        if problem:
            problems.append(DataError(source, problem, where=f"key '{key}'"))
    return problems


def _plate_problems(
    folder: Path,
    plate: dict[str, Any],
    i: int,
    signal: str,
    source: str,
    extra_roots: tuple[Path, ...] = (),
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
                    f"{size:g} m exceeds any force plate ({PLATE_SIZE_MAX_M:g} m): "
                    + _unit_hint(size, PLATE_SIZE_MAX_M, "mm", "metres"),
                    where=f"key '{key}.size_m[{j}]'",
                )
            )
    depth = plate.get("sensor_offset_h_m")
    if depth is not None and depth > SENSOR_DEPTH_MAX_M:
        problems.append(
            DataError(
                source,
                f"{depth:g} m below the surface exceeds any sensor mounting ({SENSOR_DEPTH_MAX_M:g} m): "
                + _unit_hint(depth, SENSOR_DEPTH_MAX_M, "mm", "metres"),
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
                    folder,
                    calibration["file"],
                    source=source,
                    key=f"{key}.calibration.file",
                    extra_roots=extra_roots,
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
    forces = spec["forces"]
    if forces.get("recordings"):
        paths = [
            (f"forces.recordings.{name}.file", r["file"])
            for name, r in forces["recordings"].items()
        ]
    else:
        paths = [("forces.file", forces["file"])]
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


def known_distortion_problem(camera: dict[str, Any], image_size_px: Any) -> str | None:
    """Why a camera's known distortion cannot be right for its image, or None.

    The model maps ideal to distorted pixels and must be invertible over the
    image: the distorted radius must grow with the ideal radius out to the
    farthest image corner (a sign error or coefficients for another unit of
    normalisation fold the image back onto itself), and OpenCV's principal
    point must lie in the image.

    Examples
    --------
    >>> known_distortion_problem({"centre_px": [511.5, 511.5], "radius_px": 490.0, "k": [0.016]}, [1024, 1024]) is None
    True
    >>> known_distortion_problem({"centre_px": [511.5, 511.5], "radius_px": 490.0, "k": [-0.5]}, [1024, 1024])[:38]
    'the distortion folds the image at 0.82'
    >>> known_distortion_problem({"centre_px": [511.5, 511.5], "radius_px": 1.0, "k": [0.016]}, [1024, 1024])[:30]
    'the distortion moves the image'
    """
    width, height = (float(v) for v in image_size_px)
    corners = np.array([[0.0, 0.0], [width - 1, 0.0], [0.0, height - 1], [width - 1, height - 1]])
    if "camera_matrix" in camera:
        matrix = np.asarray(camera["camera_matrix"], dtype=float)
        (fx, _, cx), (_, fy, cy), last = matrix
        if not (fx > 0 and fy > 0 and np.allclose(last, [0.0, 0.0, 1.0])):
            return "camera_matrix must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0"
        if not (0.0 <= cx <= width and 0.0 <= cy <= height):
            return f"the principal point ({cx:g}, {cy:g}) px lies outside the {width:g} x {height:g} px image"
        centre, scale = np.array([cx, cy]), np.array([fx, fy])
        k = [float(camera.get(name, 0.0)) for name in ("k1", "k2", "k3")]
        unit = "focal lengths"
    else:
        centre = np.asarray(camera["centre_px"], dtype=float)
        scale = np.full(2, float(camera["radius_px"]))
        k = [float(v) for v in camera["k"]]
        unit = "radius_px"
    reach = float(np.max(np.hypot(*((corners - centre) / scale).T)))
    r = np.linspace(0.0, reach, 2001)
    # d/dr [r (1 + k1 r^2 + k2 r^4 + ...)] = 1 + 3 k1 r^2 + 5 k2 r^4 + ...
    slope = 1.0 + sum((2 * j + 3) * kj * r ** (2 * j + 2) for j, kj in enumerate(k))
    bad = np.flatnonzero(slope <= 0.0)
    if bad.size:
        return (
            f"the distortion folds the image at {r[bad[0]]:.2g} {unit} from the centre (the image "
            f"reaches {reach:.3g}): are the coefficients' signs or their normalisation right?"
        )
    # A physical bound, not a tuning knob: intensifier and lens distortion moves the image's
    # corners by a few per cent of its size; a quarter of it is a wrong normalisation.
    shift_px = (
        reach * abs(sum(kj * reach ** (2 * j + 2) for j, kj in enumerate(k))) * float(min(scale))
    )
    if shift_px > 0.25 * min(width, height):
        return (
            f"the distortion moves the image's corners by {shift_px:.3g} px, more than a quarter of "
            f"the {width:g} x {height:g} px image: are the coefficients normalised by {unit}?"
        )
    return None
