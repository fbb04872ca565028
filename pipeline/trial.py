"""The trial folder model: ``trial.json`` loaded, schema-checked and resolved.

A trial folder holds ``trial.json`` (validated by ``data_schemas/trial.schema.json``)
and the lab's exports (x-ray landmarks under ``xray/``, force-plate files under
``force/``); any other file, such as the ``truth.json`` of a synthetic trial, is
ignored. See ``docs/trial_folder.md`` for a complete example and
``docs/contracts.md`` for the keys the stages rely on.

Lab frame (paper section 2.1): x the direction of travel, y up, z lateral
(right-handed). A trial run towards −x is rotated by 180° about y (x → −x,
z → −z), so the frame stays right-handed and +x is the travel direction; the
flip is recorded (:attr:`Trial.mirrored`).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import open_raw

TRIAL_FILE = "trial.json"

# Physical bounds, not tuning knobs: the lightest bird (bee hummingbird, ~1.6 g)
# and the heaviest living one (ostrich, up to ~156 kg). A quail's 210 g typed as
# "210" lands above the upper bound and is refused as grams.
BIRD_MASS_RANGE_KG = (0.0015, 160.0)

# Physical bounds of a force plate, not tuning knobs: no plate is longer than a few
# metres, no sensor sits half a metre below its surface. A quail plate's 0.09 m
# typed as 90 (mm) or h = 5 (mm) lands above them and is refused; the acceptance
# criterion "CoP outside its plate" would otherwise never fire.
PLATE_SIZE_MAX_M = 5.0
SENSOR_DEPTH_MAX_M = 0.5

# Sensor axes -> lab axes when trial.json gives no rotation: sensor x forward,
# sensor y to the bird's left (lab -z), sensor z up (lab y).
DEFAULT_PLATE_ROTATION = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

# Rotation by 180 degrees about the lab y axis: maps a -x trial onto +x.
MIRROR_ABOUT_Y = np.diag([-1.0, 1.0, -1.0])

_TORQUE_TO_NM = {"N·m": 1.0, "N·mm": 1e-3}


@dataclass(frozen=True)
class PlateSpec:
    """One force plate as described in ``trial.json`` (SI units).

    Attributes
    ----------
    id : int
        Plate number (1-based, as in the lab).
    channels : dict of str to str
        Component (``"Fx"`` … ``"Mz"``, or ``"CoPx"`` … for ``lab_grf``) -> file column.
    size_m : ndarray, shape (2,) or None
        Surface length along lab x and width along lab z (m).
    origin_m : ndarray, shape (3,)
        Lab position of the plate-surface centre (m).
    rotation : ndarray, shape (3, 3)
        Sensor axes -> lab axes (proper rotation; sensor z is the surface normal).
    sensor_offset_h_m : float
        Depth of the sensor origin below the surface (m), the ``h`` of the CoP formula.
    surface_centre_xy_m : ndarray, shape (2,)
        Surface centre in sensor x, y (m).
    calibration_matrix : ndarray, shape (6, 6) or None
        Volts -> (N, N·m), torque rows already converted to N·m; None for calibrated files.
    calibration_source : str or None
        ``"trial.json"`` or the ATI ``.cal`` file the matrix came from.
    torque_unit : str
        Unit of the file's (or the matrix's) torque rows: ``"N·m"`` or ``"N·mm"``.
    bias_window_s : tuple of float or None
        Unloaded interval (s, force clock) whose mean is subtracted.
    drift_window_s : tuple of float or None
        Unloaded interval at the end, for linear drift removal.
    leg : str
        ``"left"``, ``"right"`` or ``"infer"``.
    """

    id: int
    channels: dict[str, str]
    size_m: np.ndarray | None
    origin_m: np.ndarray
    rotation: np.ndarray
    sensor_offset_h_m: float
    surface_centre_xy_m: np.ndarray
    calibration_matrix: np.ndarray | None
    calibration_source: str | None
    torque_unit: str
    bias_window_s: tuple[float, float] | None
    drift_window_s: tuple[float, float] | None
    leg: str

    @property
    def torque_to_nm(self) -> float:
        """Factor from the file's torque unit to N·m (1 or 1e-3)."""
        return _TORQUE_TO_NM[self.torque_unit]


@dataclass(frozen=True)
class Trial:
    """A loaded trial folder.

    Attributes
    ----------
    trial_dir : Path
        The folder (absolute).
    spec : dict
        ``trial.json`` as parsed (for keys the dataclass does not lift out).
    trial_id, animal_id, species : str
    body_mass_kg : float
    date : str or None
    direction_of_travel : str
        ``"+x"`` or ``"-x"`` as recorded in the lab.
    kinematics, forces, sync, landmarks : dict
        The corresponding ``trial.json`` sections.
    plates : tuple of PlateSpec
    segment_table : str
    """

    trial_dir: Path
    spec: dict[str, Any]
    trial_id: str
    animal_id: str
    species: str
    body_mass_kg: float
    date: str | None
    direction_of_travel: str
    kinematics: dict[str, Any]
    forces: dict[str, Any]
    plates: tuple[PlateSpec, ...]
    sync: dict[str, Any]
    landmarks: dict[str, Any]
    segment_table: str
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def source(self) -> str:
        """The ``trial.json`` path, for error messages."""
        return str(self.trial_dir / TRIAL_FILE)

    @property
    def mirrored(self) -> bool:
        """True when the trial ran towards −x and is rotated onto +x."""
        return self.direction_of_travel == "-x"

    @property
    def travel_rotation(self) -> np.ndarray:
        """(3, 3) rotation from the recorded lab frame to the travel frame (+x = travel)."""
        return MIRROR_ABOUT_Y.copy() if self.mirrored else np.eye(3)

    def path(self, relative: str | os.PathLike, *, key: str = "path") -> Path:
        """Resolve ``relative`` inside the trial folder.

        Parameters
        ----------
        relative : str or path-like
            A path relative to the trial folder, as written in ``trial.json``.
        key : str
            The ``trial.json`` key it came from, named in the error.

        Returns
        -------
        Path
            The absolute path (the file need not exist).

        Raises
        ------
        DataError
            If the path is absolute or leaves the folder (``..``, symlinks out).
        """
        return resolve_inside(self.trial_dir, relative, source=self.source, key=key)

    def to_travel_frame(self, vectors: np.ndarray) -> np.ndarray:
        """Rotate lab-frame vectors or points, shape (..., 3), into the travel frame."""
        vectors = np.asarray(vectors, dtype=float)
        if not self.mirrored:
            return vectors
        return vectors @ MIRROR_ABOUT_Y.T


def resolve_inside(folder: Path, relative: str | os.PathLike, *, source: str, key: str) -> Path:
    """``folder / relative``, refusing absolute paths and paths that escape ``folder``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> resolve_inside(root, "force/plates.lvm", source="trial.json", key="forces.file").name
    'plates.lvm'
    >>> resolve_inside(root, "../other/trial.json", source="trial.json", key="forces.file")
    Traceback (most recent call last):
    ...
    pipeline.errors.DataError: trial.json: key 'forces.file': path '../other/trial.json' leaves the trial folder
    """
    text = os.fspath(relative)
    if os.path.isabs(text) or text.startswith(("/", "\\")):
        raise DataError(
            source, f"path {text!r} must be relative to the trial folder", where=f"key {key!r}"
        )
    root = Path(folder).resolve()
    candidate = (root / text).resolve()
    if candidate != root and root not in candidate.parents:
        raise DataError(source, f"path {text!r} leaves the trial folder", where=f"key {key!r}")
    return candidate


def read_trial_json(trial_dir: str | os.PathLike) -> tuple[Path, dict[str, Any]]:
    """Parse ``trial_dir/trial.json`` (no schema check): ``(folder, spec)``."""
    folder = Path(trial_dir).resolve()
    path = folder / TRIAL_FILE
    if not folder.is_dir():
        raise DataError(trial_dir, "is not a folder")
    if not path.is_file():
        raise DataError(path, "not found (a trial folder holds trial.json)")
    try:
        with open_raw(path, "r", encoding="utf-8") as handle:
            spec = json.load(handle)
    except json.JSONDecodeError as exc:
        raise DataError(
            path, f"not valid JSON ({exc.msg})", where=f"line {exc.lineno}, column {exc.colno}"
        ) from None
    except UnicodeDecodeError:
        raise DataError(path, "not UTF-8 text") from None
    if not isinstance(spec, dict):
        raise DataError(path, "must hold a JSON object", where="key '(top level)'")
    return folder, spec


def trial_problems(trial_dir: str | os.PathLike) -> tuple[Trial | None, list[DataError]]:
    """Load a trial and list every problem with ``trial.json`` itself.

    Returns
    -------
    trial : Trial or None
        The trial when ``trial.json`` is usable, else None.
    problems : list of DataError
        Every schema violation (each naming its key), unit-by-range problems
        (body mass in grams), non-rotations, bad paths and unreadable
        calibration files. Empty when ``trial`` is usable.
    """
    from pipeline.schemas import schema_problems

    try:
        folder, spec = read_trial_json(trial_dir)
    except DataError as exc:
        return None, [exc]
    source = str(folder / TRIAL_FILE)
    problems = [
        DataError(source, message, where=f"key '{key}'")
        for key, message in schema_problems(spec, "trial.schema.json")
    ]
    if problems:
        # still report a mass in grams: checkable on its own, and the commonest slip
        mass = spec.get("body_mass_kg")
        if isinstance(mass, int | float) and not isinstance(mass, bool) and mass > 0:
            problems.extend(_mass_problems(mass, source))
        return None, problems
    problems.extend(_semantic_problems(folder, spec, source))
    if problems:
        return None, problems
    return _build_trial(folder, spec, source), []


def load_trial(trial_dir: str | os.PathLike) -> Trial:
    """Load and validate one trial folder.

    Parameters
    ----------
    trial_dir : str or path-like
        Folder holding ``trial.json``.

    Returns
    -------
    Trial
        With plates converted to SI (calibration torque rows in N·m) and every
        path checked to stay inside the folder.

    Raises
    ------
    DataError
        The first problem found, naming the key (see :func:`trial_problems`
        for all of them).
    """
    trial, problems = trial_problems(trial_dir)
    if problems:
        first = problems[0]
        more = (
            f" (and {len(problems) - 1} more problem(s); run 'groundrun validate')"
            if len(problems) > 1
            else ""
        )
        raise DataError(first.source, first.problem + more, where=first.where)
    assert trial is not None
    return trial


def find_trials(root: str | os.PathLike) -> list[Path]:
    """Trial folders at ``root``: ``root`` itself if it holds ``trial.json``, else its sub-folders that do.

    Parameters
    ----------
    root : str or path-like
        A trial folder or a folder of trial folders (one level deep).

    Returns
    -------
    list of Path
        Sorted by name.

    Raises
    ------
    DataError
        If ``root`` is not a folder or holds no trial folder.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataError(root, "is not a folder")
    if (root / TRIAL_FILE).is_file():
        return [root]
    found = sorted(
        child for child in root.iterdir() if child.is_dir() and (child / TRIAL_FILE).is_file()
    )
    if not found:
        raise DataError(root, f"holds no {TRIAL_FILE} and no sub-folder with one")
    return found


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
    for key, rel in _paths_in(spec):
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
                from pipeline.ingest.forceplate import read_ati_calibration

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


# Corners given beside origin_m / size_m must agree with them to this much (m): a
# typing tolerance, not a tuning knob (1 mm, the paper's CoP resolution).
CORNER_AGREEMENT_M = 1e-3


def plate_geometry_from_corners(corners_m: Any) -> tuple[np.ndarray, np.ndarray]:
    """Surface centre (3,) and size (length along lab x, width along lab z) (2,) from four corners (m).

    Examples
    --------
    >>> centre, size = plate_geometry_from_corners(
    ...     [[0.09, 0, 0.04], [0.0, 0, 0.04], [0.0, 0, -0.04], [0.09, 0, -0.04]])
    >>> centre.round(6).tolist(), size.round(6).tolist()
    ([0.045, 0.0, 0.0], [0.09, 0.08])
    """
    corners = np.asarray(corners_m, dtype=float)
    size = np.array([np.ptp(corners[:, 0]), np.ptp(corners[:, 2])])
    return corners.mean(axis=0), size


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


def _paths_in(spec: dict[str, Any]) -> list[tuple[str, str]]:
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


def _build_plate(folder: Path, plate: dict[str, Any], i: int, source: str) -> PlateSpec:
    calibration = plate.get("calibration") or {}
    matrix = None
    cal_source = None
    torque_unit = calibration.get("torque_unit", "N·m")
    if calibration.get("file"):
        from pipeline.ingest.forceplate import read_ati_calibration

        path = resolve_inside(
            folder, calibration["file"], source=source, key=f"plates[{i}].calibration.file"
        )
        matrix, torque_unit = read_ati_calibration(path)
        cal_source = str(path)
    elif calibration.get("matrix") is not None:
        matrix = np.asarray(calibration["matrix"], dtype=float)
        cal_source = "trial.json"
    if matrix is not None:
        matrix = matrix.copy()
        matrix[3:] *= _TORQUE_TO_NM[torque_unit]
    rotation = (
        np.asarray(plate["rotation"], dtype=float)
        if "rotation" in plate
        else DEFAULT_PLATE_ROTATION.copy()
    )
    origin = plate.get("origin_m", [0.0, 0.0, 0.0])
    size = plate.get("size_m")
    if "corners_m" in plate:
        centre, extent = plate_geometry_from_corners(plate["corners_m"])
        origin = plate.get("origin_m", centre)
        size = plate.get("size_m", extent)
    return PlateSpec(
        id=int(plate["id"]),
        channels=dict(plate["channels"]),
        size_m=np.asarray(size, dtype=float) if size is not None else None,
        origin_m=np.asarray(origin, dtype=float),
        rotation=rotation,
        sensor_offset_h_m=float(plate.get("sensor_offset_h_m", 0.0)),
        surface_centre_xy_m=np.asarray(plate.get("surface_centre_xy_m", [0.0, 0.0]), dtype=float),
        calibration_matrix=matrix,
        calibration_source=cal_source,
        torque_unit=torque_unit,
        bias_window_s=tuple(plate["bias_window_s"])
        if plate.get("bias_window_s") is not None
        else None,
        drift_window_s=tuple(plate["drift_window_s"])
        if plate.get("drift_window_s") is not None
        else None,
        leg=plate.get("leg", "infer"),
    )


def _build_trial(folder: Path, spec: dict[str, Any], source: str) -> Trial:
    plates = tuple(_build_plate(folder, plate, i, source) for i, plate in enumerate(spec["plates"]))
    known = {
        "schema_version",
        "trial_id",
        "animal_id",
        "species",
        "body_mass_kg",
        "date",
        "direction_of_travel",
        "kinematics",
        "forces",
        "plates",
        "sync",
        "landmarks",
        "segment_table",
    }
    return Trial(
        trial_dir=folder,
        spec=spec,
        trial_id=spec["trial_id"],
        animal_id=spec["animal_id"],
        species=spec["species"],
        body_mass_kg=float(spec["body_mass_kg"]),
        date=spec.get("date"),
        direction_of_travel=spec["direction_of_travel"],
        kinematics=dict(spec["kinematics"]),
        forces=dict(spec["forces"]),
        plates=plates,
        sync=dict(spec["sync"]),
        landmarks=dict(spec["landmarks"]),
        segment_table=spec["segment_table"],
        extra={k: v for k, v in spec.items() if k not in known},
    )


def kinematics_problems(trial: Trial, kinematics: Any, *, settings: Any = None) -> list[DataError]:
    """Landmarks whose units or direction contradict ``trial.json`` (detectable by range).

    Parameters
    ----------
    trial : Trial
    kinematics : TimeSeries
        From :func:`pipeline.kinematics.load_trial_kinematics`, in the recorded lab
        frame (before the travel-frame rotation), positions in m.
    settings : Settings, optional
        ``[kinematics]`` ``leg_length_range_m`` and ``min_hip_height_leg_lengths``;
        default the packaged settings.

    Returns
    -------
    list of DataError
        * a landmark holding no finite point in any frame (NaN-only channel, key
          ``landmarks.<role>``);
        * the median hip–toe-tip distance of a leg outside
          ``kinematics.leg_length_range_m`` (key ``kinematics.length_unit``: mm read
          as m, or the reverse);
        * hips not above the toe tips along lab y (y not up), or travelling more
          along z than along x (key ``kinematics.lab_frame``);
        * hips that move towards −x in the travel frame over the trial (key
          ``direction_of_travel``: a −x run labelled +x or the reverse, which would
          otherwise give supplementary angles and negative apertures, silently).

        Roles missing from ``kinematics`` are skipped (the stages name them).
    """
    problems: list[DataError] = []
    channels = kinematics.info.get("landmark_channels") or {
        name: [name]
        for name, values in kinematics.data.items()
        if np.ndim(values) == 2 and np.shape(values)[1] == 3
    }
    for role, names in channels.items():
        names = [names] if isinstance(names, str) else list(names)
        markers = trial.landmarks.get(role, names)
        markers = [markers] if isinstance(markers, str) else list(markers)
        for name, marker in zip(names, markers + names[len(markers) :]):
            values = kinematics.data.get(name)
            if values is not None and not np.isfinite(values).any():
                problems.append(
                    DataError(
                        trial.source,
                        f"marker {marker!r} ({name}) holds no reconstructed point in any frame "
                        "(NaN-only: not digitized, or not in two cameras)",
                        where=f"key 'landmarks.{role}'",
                    )
                )
    if settings is None:
        from pipeline.settings import load_settings

        settings = load_settings()
    low, high = (float(v) for v in settings["kinematics"]["leg_length_range_m"])
    min_height = float(settings["kinematics"]["min_hip_height_leg_lengths"])
    unit = trial.kinematics.get("length_unit", "m")
    for side in ("l", "r"):
        hip, toe = kinematics.data.get(f"hip_{side}"), kinematics.data.get(f"toe_tip_{side}")
        if hip is None or toe is None:
            continue
        distance = np.linalg.norm(np.asarray(hip, float) - np.asarray(toe, float), axis=1)
        distance = distance[np.isfinite(distance)]
        if distance.size == 0:
            continue
        median = float(np.median(distance))
        height = np.asarray(hip, float)[:, 1] - np.asarray(toe, float)[:, 1]
        height = height[np.isfinite(height)]
        if low <= median <= high and height.size and np.median(height) < min_height * median:
            problems.append(
                DataError(
                    trial.source,
                    f"the hip_{side} is not above toe_tip_{side} along lab y (median height "
                    f"{np.median(height):.3g} m for a {median:.3g} m leg): is y not up? (a DLT "
                    "space with z up needs kinematics.lab_frame.rotation)",
                    where="key 'kinematics.lab_frame'",
                )
            )
        if not low <= median <= high:
            problems.append(
                DataError(
                    trial.source,
                    f"the hip_{side}-toe_tip_{side} distance is {median:.4g} m (median), outside any bird's "
                    f"{low:g}..{high:g} m: are the landmarks in another unit than {unit!r}?",
                    where="key 'kinematics.length_unit'",
                )
            )
    hips = [kinematics.data.get(role) for role in ("hip_l", "hip_r")]
    hips = [np.asarray(h, dtype=float) for h in hips if h is not None]
    if hips:
        x = trial.to_travel_frame(np.mean(hips, axis=0))[:, 0]
        finite = np.flatnonzero(np.isfinite(x))
        if finite.size >= 2:
            travelled = float(x[finite[-1]] - x[finite[0]])
            centre = trial.to_travel_frame(np.mean(hips, axis=0))
            sideways = float(centre[finite[-1], 2] - centre[finite[0], 2])
            if abs(sideways) > abs(travelled):
                problems.append(
                    DataError(
                        trial.source,
                        f"the hips travel {abs(sideways):.3g} m along lab z but {abs(travelled):.3g} m "
                        "along x: x is not the direction of travel (set kinematics.lab_frame.rotation)",
                        where="key 'kinematics.lab_frame'",
                    )
                )
            elif travelled < 0:
                problems.append(
                    DataError(
                        trial.source,
                        f"the hips move {-travelled:.3g} m towards -x of the travel frame over the trial: "
                        f"the bird runs the other way than {trial.direction_of_travel!r}",
                        where="key 'direction_of_travel'",
                    )
                )
    return problems


def validate_trial(trial_dir: str | os.PathLike, settings: Any) -> list[DataError]:
    """Every problem found in a trial folder, without processing it.

    See :func:`validation_report`; this returns only the problems.
    """
    return validation_report(trial_dir, settings)[0]


def validation_report(
    trial_dir: str | os.PathLike, settings: Any
) -> tuple[list[DataError], list[str]]:
    """Check a trial folder end to end without processing it.

    Parameters
    ----------
    trial_dir : str or path-like
        The trial folder.
    settings : Settings
        Thresholds used by the readers (``[forceplate]``, ``[sync]``, ``[kinematics]``).

    Returns
    -------
    problems : list of DataError
        Schema violations (each naming its key), unit-by-range problems,
        missing files, every force-reader problem (rates, stream lengths,
        NaN-only or saturated channels, mV for V or N), a trigger that never
        fires, the kinematics reader's problems, landmarks whose unit or
        direction contradicts ``trial.json`` (:func:`kinematics_problems`), and a
        force record that does not cover the kinematic frames.
    notes : list of str
        Checks that were skipped, and why.
    """
    notes: list[str] = []
    trial, problems = trial_problems(trial_dir)
    if trial is None:
        return problems, notes
    missing_kinematics = False
    for key, rel in _paths_in(trial.spec):
        if key == "forces.file" or key.startswith("plates["):
            continue
        path = trial.path(rel, key=key)
        if not path.exists():
            missing_kinematics = missing_kinematics or key.startswith("kinematics.")
            problems.append(
                DataError(
                    trial.source,
                    f"file {rel!r} not found in the trial folder",
                    where=f"key {key!r}",
                )
            )
    from pipeline.ingest.forces import force_problems
    from pipeline.sync import force_offset_from_spec, frame_at_time_zero, synchronize

    plates, force_errors = force_problems(trial, settings)
    problems.extend(force_errors)
    frame_rate = float(trial.kinematics["frame_rate_hz"])

    def offset_for(kinematics):
        first = plates[0]
        return force_offset_from_spec(
            trial.sync,
            force_time=first.time,
            trigger_values=first["trigger"] if "trigger" in first else None,
            force_rate_hz=float(trial.forces["sample_rate_hz"]),
            frame_zero=frame_at_time_zero(kinematics, frame_rate_hz=frame_rate),
            frame_rate_hz=frame_rate,
            trigger_fraction=settings["sync"]["trigger_fraction"],
            source=first.info.get("file", trial.source),
        )

    forces_ok = bool(plates) and not force_errors
    if forces_ok:
        try:
            offset_for(None)  # does the trigger fire at all?
        except DataError as exc:
            problems.append(exc)
            forces_ok = False
    try:
        from pipeline.kinematics import load_trial_kinematics
    except ImportError:
        notes.append(
            "kinematics not checked: pipeline.kinematics.load_trial_kinematics is not available yet"
        )
        return problems, notes
    if missing_kinematics:  # listed above; the reader would only report it again
        notes.append("kinematics not read: a file named in trial.json is missing")
        return problems, notes
    try:
        kinematics = load_trial_kinematics(
            trial.trial_dir, trial.kinematics, trial.landmarks, settings=settings
        )
    except DataError as exc:
        problems.append(exc)
        return problems, notes
    problems.extend(kinematics_problems(trial, kinematics, settings=settings))
    if forces_ok:
        try:
            offset, edge = offset_for(kinematics)
            synchronize(
                kinematics,
                plates,
                force_offset_s=offset,
                method=trial.sync["method"],
                trigger_time_s=edge,
                require_full_overlap=bool(settings["sync"]["require_full_overlap"]),
                rate_tolerance=settings["sync"]["rate_tolerance"],
                min_fz_n=settings["forceplate"]["cop_min_fz_n"],
                source=trial.source,
            )
        except DataError as exc:
            problems.append(exc)
    return problems, notes
