"""The trial model: :class:`Trial` and :class:`PlateSpec`, built from a checked ``trial.json``.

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

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.io.ati_calibration import read_ati_calibration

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
    recording : str
        The force recording holding the plate's channels (:func:`force_recordings`).
    bias_window_samples, drift_window_samples : tuple of int or None
        The windows in samples from the start of the record, instead of seconds.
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
    recording: str = "main"
    bias_window_samples: tuple[int, int] | None = None
    drift_window_samples: tuple[int, int] | None = None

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
    extra : dict
        Keys of ``trial.json`` the pipeline does not read (``notes``, ``provenance``).
    origins : dict of str to (str, str)
        Each key of the resolved description -> (file, key in that file)
        (:mod:`pipeline.trial.lab`).
    lab_file, lab_sha256, session : Path, str, str or None
        The lab description used, its SHA-256 and the calibration session.
    extra_roots : tuple of Path
        Folders besides the trial folder that paths may lie in (the lab file's folder).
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
    origins: dict[str, tuple[str, str]] = field(default_factory=dict)
    lab_file: Path | None = None
    lab_sha256: str | None = None
    session: str | None = None
    extra_roots: tuple[Path, ...] = ()

    @property
    def recordings(self) -> dict[str, dict[str, Any]]:
        """Recording name -> its complete force-file description (:func:`force_recordings`)."""
        return force_recordings(self.forces)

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
        return resolve_inside(
            self.trial_dir, relative, source=self.source, key=key, extra_roots=self.extra_roots
        )

    def to_travel_frame(self, vectors: np.ndarray) -> np.ndarray:
        """Rotate lab-frame vectors or points, shape (..., 3), into the travel frame."""
        vectors = np.asarray(vectors, dtype=float)
        if not self.mirrored:
            return vectors
        return vectors @ MIRROR_ABOUT_Y.T


def resolve_inside(
    folder: Path,
    relative: str | os.PathLike,
    *,
    source: str,
    key: str,
    extra_roots: tuple[Path, ...] = (),
) -> Path:
    """``folder / relative``, refusing absolute paths and paths that escape ``folder``.

    A path may also lie in one of ``extra_roots`` (the folder of the lab
    description that supplied it, :mod:`pipeline.trial.lab`).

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
    allowed = (root, *(Path(r).resolve() for r in extra_roots))
    if not any(candidate == r or r in candidate.parents for r in allowed):
        raise DataError(source, f"path {text!r} leaves the trial folder", where=f"key {key!r}")
    return candidate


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


def _build_plate(
    folder: Path,
    plate: dict[str, Any],
    i: int,
    source: str,
    extra_roots: tuple[Path, ...] = (),
    recordings: dict[str, dict[str, Any]] | None = None,
) -> PlateSpec:
    calibration = plate.get("calibration") or {}
    matrix = None
    cal_source = None
    torque_unit = calibration.get("torque_unit", "N·m")
    if calibration.get("file"):
        path = resolve_inside(
            folder,
            calibration["file"],
            source=source,
            key=f"plates[{i}].calibration.file",
            extra_roots=extra_roots,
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
        recording=plate_recording(plate, recordings),
        bias_window_samples=_window(plate.get("bias_window_samples")),
        drift_window_samples=_window(plate.get("drift_window_samples")),
    )


def _window(value: Any) -> tuple[int, int] | None:
    return None if value is None else (int(value[0]), int(value[1]))


#: The name of the one recording of a ``forces`` section without ``recordings``.
SINGLE_RECORDING = "main"
#: ``forces`` keys that a recording inherits when it does not give its own.
RECORDING_KEYS = (
    "file", "format", "sample_rate_hz", "signal", "tdms_group", "time_column", "length_unit",
)  # fmt: skip


def force_recordings(forces: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The force files of a trial: recording name -> its complete description.

    A ``forces`` section without ``recordings`` is one recording named ``"main"``;
    otherwise each entry of ``recordings`` falls back on the keys given beside it
    (``format``, ``sample_rate_hz``, ``signal``, ...), so a lab with one file per
    plate writes the shared keys once.

    Examples
    --------
    >>> force_recordings({"format": "lvm", "file": "f.lvm", "sample_rate_hz": 1000.0, "signal": "volts"})["main"]["file"]
    'f.lvm'
    >>> recs = force_recordings({"format": "lvm", "sample_rate_hz": 1000.0, "signal": "volts",
    ...                          "recordings": {"p1": {"file": "p1.lvm"}, "p2": {"file": "p2.csv", "format": "csv"}}})
    >>> [(name, r["format"]) for name, r in recs.items()]
    [('p1', 'lvm'), ('p2', 'csv')]
    """
    shared = {k: v for k, v in forces.items() if k in RECORDING_KEYS}
    if not forces.get("recordings"):
        return {SINGLE_RECORDING: shared}
    return {name: {**shared, **dict(own)} for name, own in forces["recordings"].items()}


def plate_recording(plate: dict[str, Any], recordings: dict[str, dict[str, Any]] | None) -> str:
    """The recording a plate's channels are in: its ``recording`` key, else the only one."""
    if plate.get("recording"):
        return str(plate["recording"])
    if recordings and len(recordings) == 1:
        return next(iter(recordings))
    return SINGLE_RECORDING


def build_trial(folder: Path, spec: dict[str, Any], source: str, *, resolved: Any = None) -> Trial:
    """A :class:`Trial` from a checked, resolved description.

    ``resolved`` is the :class:`pipeline.trial.lab.ResolvedDescription` it came
    from (origins, lab file, session, allowed roots); None for a ``trial.json``
    read on its own.
    """
    extra_roots = tuple(r for r in (resolved.roots if resolved else ()) if r != folder)
    recordings = force_recordings(spec["forces"])
    plates = tuple(
        _build_plate(folder, plate, i, source, extra_roots, recordings)
        for i, plate in enumerate(spec["plates"])
    )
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
        origins=dict(resolved.origins) if resolved else {},
        lab_file=resolved.lab_file if resolved else None,
        lab_sha256=resolved.lab_sha256 if resolved else None,
        session=resolved.session if resolved else None,
        extra_roots=extra_roots,
    )
