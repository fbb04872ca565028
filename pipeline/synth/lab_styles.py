"""Synthetic trials in other labs' conventions, each described by its own ``lab.json``.

``groundrun synth --lab-style NAME`` writes the same birds as the default style (the
generator's draws do not depend on the style), but as another lab would record them,
and writes that lab's description beside the trial folders: ``lab.json`` (plus the files it
names: DLT coefficients, grid images, a segment model) and, per trial, a ``schema_version`` 2
``trial.json`` holding only the per-trial keys. The styles (:data:`LAB_STYLES`) together cover:

``split_labview``
    one LabVIEW ``.lvm`` file per plate with absolute time (``Time_Pref Absolute``, seconds
    since 1904), the second plate's record started 37 ms after the first's (aligned by the
    shared clock); the same channel names in both files; bias windows in samples; a 0 → 5 V
    trigger read at its first sample at or above 2.5 V, marking the **last** x-ray frame;
    grid-image undistortion; a trunk CoM off the segment axis (a JSON segment model).
``minus_x_radial``
    runs towards −x; XMALab points (0-based, y-down pixels) with a **known radial distortion**
    (centre, normalisation radius, k1) instead of grid images; a DLT object space in metres
    (``length_unit: m``); other landmark names; one CSV of calibrated forces (N, N·mm) written
    as European Excel does (``;`` separated, decimal commas) with a time column starting at
    12.5 s; a falling trigger edge whose crossing is interpolated.
``opencv_tdms``
    DLTdv points (1-based, y-up pixels) with OpenCV's camera matrix and k1…k3 for each
    camera; a TDMS file of raw volts whose channels are DAQ names (``Dev1/ai0`` …);
    the trigger on its own channel, interpolated.

Every style's trials are read by the real pipeline from their ``lab.json`` alone
(``tests/test_regression_synthetic.py`` holds each to the default style's tolerances).
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.io.segment_table import load_segment_model, load_segment_table
from pipeline.physics.xray.dlt import DLT_CONVENTION, convention_matrix, dlt_from_projection
from pipeline.synth import forces as F
from pipeline.synth import imaging
from pipeline.synth import writers as W
from pipeline.synth.skeleton import MARKER_NAMES

#: LabVIEW's absolute time of the first plate's first sample: 2012-05-03 10:00:00 UTC in
#: seconds since 1904-01-01 (what ``Time_Pref Absolute`` writes).
LABVIEW_START_S = 3418798800.0
#: How much later the second plate's LabVIEW record starts (samples at 1 kHz).
SPLIT_DELAY_SAMPLES = 37
#: Start of the CSV style's time column (s): a record cut from a longer acquisition.
CSV_TIME_START_S = 12.5
#: The trunk CoM of the off-axis segment model: along the trunk-centroid → caudal-cervical
#: axis, and ventral of it (m), for the generator's 0.2 kg bird.
TRUNK_ALONG_FRACTION = 0.2
TRUNK_NORMAL_M = -0.015

_LOAD_KEYS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
MIRROR = np.diag([-1.0, 1.0, -1.0])


@dataclass(frozen=True)
class LabStyle:
    """How one lab records: formats, frames, names, clocks and distortion."""

    name: str
    direction_of_travel: str = "+x"
    kinematics_format: str = "xmalab"
    length_unit: str = "mm"
    distortion: str = "grid"  # grid | radial_known | opencv
    marker_prefix: str = ""
    marker_case: str = "as_is"  # as_is | upper
    force_layout: str = "split_lvm"  # split_lvm | csv_forces | tdms_volts
    trunk_off_axis: bool = False


LAB_STYLES = {
    "split_labview": LabStyle("split_labview", trunk_off_axis=True, force_layout="split_lvm"),
    "minus_x_radial": LabStyle(
        "minus_x_radial",
        direction_of_travel="-x",
        length_unit="m",
        distortion="radial_known",
        marker_prefix="M_",
        force_layout="csv_forces",
    ),
    "opencv_tdms": LabStyle(
        "opencv_tdms",
        kinematics_format="dltdv",
        distortion="opencv",
        marker_case="upper",
        force_layout="tdms_volts",
    ),
}


def lab_style(name: str) -> LabStyle:
    """The style of that name (``KeyError`` lists none: the CLI's choices are :data:`LAB_STYLES`)."""
    return LAB_STYLES[name]


def marker_name(style: LabStyle, default_name: str) -> str:
    """The style's name of a marker the default style calls ``default_name``."""
    name = default_name.upper() if style.marker_case == "upper" else default_name
    return style.marker_prefix + name


def segment_model_spec() -> dict:
    """The off-axis trunk model: the synthetic table with the trunk CoM ventral of its axis."""
    table = load_segment_table("builtin:synthetic_quail")
    segments = []
    for s in table.segments:
        if s.name == "trunk":
            segments.append(
                {
                    "name": "trunk",
                    "mass_fraction": s.mass_fraction,
                    "frame": {"proximal": "trunk", "distal": "caudal_cervical"},
                    "com": {"along_fraction": TRUNK_ALONG_FRACTION, "normal_m": TRUNK_NORMAL_M},
                }
            )
        elif not s.distal_role:
            segments.append({"name": s.name, "mass_fraction": s.mass_fraction, "point": s.proximal_role})  # fmt: skip
        else:
            segments.append(
                {
                    "name": s.name,
                    "mass_fraction": s.mass_fraction,
                    "frame": {"proximal": s.proximal_role, "distal": s.distal_role},
                    "com": {"along_fraction": s.com_fraction},
                }
            )
    return {
        "schema_version": 1,
        "source": "groundrun synth: the synthetic quail table (illustrative values, not a "
        "measurement) with the trunk CoM moved 1.5 cm ventral of the trunk-centroid to "
        "caudal-cervical axis",
        "segments": segments,
    }


_MODEL: dict = {}


def segment_model():
    """The off-axis model as the pipeline reads it (parsed once per process)."""
    if "model" not in _MODEL:
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "segments.json"
            path.write_text(json.dumps(segment_model_spec()))
            _MODEL["model"] = load_segment_model(path)
    return _MODEL["model"]


def recorded_positions(style: LabStyle, positions_mm: np.ndarray) -> np.ndarray:
    """Travel-frame landmark positions (..., 3) as the lab's frame records them (mirrored for −x)."""
    return positions_mm @ MIRROR.T if style.direction_of_travel == "-x" else positions_mm


def file_pixels(style: LabStyle, pixels: np.ndarray) -> np.ndarray:
    """Canonical distorted pixels (0-based, y down) in the style's export convention."""
    if style.kinematics_format == "dltdv":  # 1-based, y up
        out = pixels.copy()
        out[..., 0] += 1.0
        out[..., 1] = imaging.IMAGE_SIZE_PX[1] - out[..., 1]
        return out
    return pixels


def _dlt_coefficients(style: LabStyle, cameras) -> np.ndarray:
    to_dlt = convention_matrix(DLT_CONVENTION, image_height=imaging.IMAGE_SIZE_PX[1])
    per_unit = np.diag([1000.0, 1000.0, 1000.0, 1.0]) if style.length_unit == "m" else np.eye(4)
    return np.stack([dlt_from_projection(to_dlt @ cam.projection @ per_unit) for cam in cameras])


def _undistortion(style: LabStyle) -> dict:
    centre = [(imaging.IMAGE_SIZE_PX[0] - 1) / 2, (imaging.IMAGE_SIZE_PX[1] - 1) / 2]
    if style.distortion == "radial_known":
        radius = 490.0  # the normalisation radius the lab's calibration report uses (px)
        return {
            "model": "radial_known",
            "cameras": [
                {"centre_px": centre, "radius_px": radius, "k": [k1 * radius**2]}
                for k1 in imaging.DISTORTION_K1
            ],
        }
    if style.distortion == "opencv":
        f = imaging.FOCAL_PX
        matrix = [[f, 0.0, centre[0]], [0.0, f, centre[1]], [0.0, 0.0, 1.0]]
        return {
            "model": "opencv",
            "cameras": [
                {
                    "camera_matrix": matrix,
                    "k1": k1 * f**2,
                    "k2": 0.0,
                    "p1": 0.0,
                    "p2": 0.0,
                    "k3": 0.0,
                }
                for k1 in imaging.DISTORTION_K1
            ],
        }
    return {
        "grid_images": ["calibration/grid_cam1.png", "calibration/grid_cam2.png"],
        "grid_spacing_px": imaging.GRID_SPACING_PX,
        "model": "local_weighted_mean",
    }


def _plate_channels(style: LabStyle, plate_id: int) -> dict:
    if style.force_layout == "split_lvm":
        return {c: c for c in _LOAD_KEYS}  # each plate's own file: the same names
    if style.force_layout == "tdms_volts":
        return {c: f"Dev1/ai{6 * (plate_id - 1) + i}" for i, c in enumerate(_LOAD_KEYS)}
    return {c: f"{c}_{plate_id}" for c in _LOAD_KEYS}


TRIGGER_CHANNEL = {"split_lvm": "Trigger", "csv_forces": "TTL", "tdms_volts": "Dev1/ai12"}


def lab_description(style: LabStyle, *, settings) -> tuple[dict, dict]:
    """``(lab.json, {relative path: content})`` of the style's lab (the same for every trial)."""
    s = settings["synth"]
    rate = float(s["frame_rate_hz"])
    force_rate = float(s["force_rate_hz"])
    files: dict = {}
    cameras = imaging.default_cameras()
    files["calibration/dlt.csv"] = W.dlt_csv(_dlt_coefficients(style, cameras))
    if style.distortion == "grid":
        for c in range(2):
            files[f"calibration/grid_cam{c + 1}.png"] = imaging.png_bytes(imaging.grid_image(c))
    convention = (
        {"origin": 1, "y_axis": "up", "distorted": True}
        if style.kinematics_format == "dltdv"
        else {"origin": 0, "y_axis": "down", "distorted": True}
    )
    mirror = MIRROR if style.direction_of_travel == "-x" else np.eye(3)
    pitch = F.PLATE_SIZE_M[0] + F.PLATE_GAP_M
    plates = []
    bias_samples = [round(v * force_rate) for v in s["bias_window_s"]]
    for plate_id, x in ((1, -pitch / 2), (2, pitch / 2)):
        plate = {
            "id": plate_id,
            "channels": _plate_channels(style, plate_id),
            "size_m": list(F.PLATE_SIZE_M),
            "origin_m": (mirror @ np.array([x, 0.0, 0.0])).tolist(),
            "rotation": (mirror @ F.SENSOR_ROTATION).tolist(),
            "sensor_offset_h_m": F.SENSOR_OFFSET_H_M,
            "leg": "infer",
        }
        if style.force_layout == "csv_forces":
            plate["calibration"] = {"torque_unit": "N·mm"}
            plate["bias_window_s"] = list(s["bias_window_s"])
        else:
            plate["calibration"] = {
                "matrix": F.calibration_matrix(plate_id).tolist(),
                "torque_unit": "N·mm",
            }
            if style.force_layout == "split_lvm":
                plate["bias_window_samples"] = bias_samples
                plate["recording"] = f"plate{plate_id}"
            else:
                plate["bias_window_s"] = list(s["bias_window_s"])
        plates.append(plate)
    if style.force_layout == "split_lvm":
        # the files are per trial (trial.json); the lab says how their clocks align
        forces = {"format": "lvm", "sample_rate_hz": force_rate, "signal": "volts",
                  "recordings": {"plate1": {}, "plate2": {"alignment": {"method": "clock"}}}}  # fmt: skip
        sync = {"method": "trigger", "trigger_channel": "Trigger", "trigger_recording": "plate1",
                "level_v": 2.5, "crossing": "first_sample", "kinematics_trigger_frame": "last"}  # fmt: skip
    elif style.force_layout == "csv_forces":
        forces = {"format": "csv", "sample_rate_hz": force_rate, "signal": "forces",
                  "time_column": "t_s"}  # fmt: skip
        sync = {"method": "trigger", "trigger_channel": "TTL", "level_v": 2.5, "edge": "falling",
                "crossing": "interpolated", "kinematics_trigger_frame": 1}  # fmt: skip
    else:
        forces = {"format": "tdms", "sample_rate_hz": force_rate, "signal": "volts",
                  "tdms_group": "Forces"}  # fmt: skip
        sync = {"method": "trigger", "trigger_channel": TRIGGER_CHANNEL["tdms_volts"],
                "level_v": 2.5, "crossing": "interpolated", "kinematics_trigger_frame": 1}  # fmt: skip
    landmarks = {
        role: marker_name(style, name)
        for role, name in MARKER_NAMES.items()
        if not role.startswith("trunk_") and role != "tail"
    }
    landmarks["trunk"] = [marker_name(style, MARKER_NAMES[f"trunk_{i}"]) for i in (1, 2, 3)]
    segment_table = "builtin:synthetic_quail"
    if style.trunk_off_axis:
        files["segments_trunk_ventral.json"] = W.json_text(segment_model_spec())
        segment_table = "segments_trunk_ventral.json"
    size = [list(imaging.IMAGE_SIZE_PX), list(imaging.IMAGE_SIZE_PX)]
    lab = {
        "schema_version": 1,
        "lab_id": f"groundrun synth, lab style {style.name}",
        "notes": "synthetic lab (groundrun synth --lab-style); every trial's truth is in its truth.json",
        "defaults": {
            "species": "Coturnix coturnix",
            "direction_of_travel": style.direction_of_travel,
            "kinematics": {
                "format": style.kinematics_format,
                "frame_rate_hz": rate,
                "first_frame": 1,
                "length_unit": style.length_unit,
                "pixel_convention": convention,
                "undistortion": _undistortion(style),
                "image_size_px": size,
            },
            "forces": forces,
            "plates": plates,
            "sync": sync,
            "landmarks": landmarks,
            "segment_table": segment_table,
        },
        "sessions": {"2012-05-03": {"kinematics": {"dlt_coefficients": "calibration/dlt.csv"}}},
        "default_session": "2012-05-03",
    }
    return lab, files


def trial_files(
    style: LabStyle,
    *,
    trial_id: str,
    animal_id: str,
    body_mass_kg: float,
    markers: list[str],
    pixels: np.ndarray,
    loads: dict,
    volts: dict,
    n_force: int,
    trigger_index: int,
    force_rate: float,
    plate2_origin_m: np.ndarray | None,
) -> dict:
    """A trial's files in the style's formats, with its ``schema_version`` 2 ``trial.json``.

    Parameters
    ----------
    markers : list of str
        The default style's marker names, in the order of ``pixels``' second axis.
    pixels : ndarray, shape (n_frames, n_markers, 2, 2)
        Canonical distorted pixels of the recorded (lab-frame) positions.
    loads, volts : dict of int to ndarray, shape (n_force, 6)
        Per plate id: the sensor loads (N, N·mm) and their volts (with bias).
    trigger_index : int
        The force sample at which the trigger fires (the first sample past the level).
    plate2_origin_m : ndarray or None
        Plate 2's travel-frame centre when it is moved (the ``cop_off_plate`` variant).
    """
    files: dict = {}
    names = [marker_name(style, m) for m in markers]
    points_name = "xray/xypts.csv" if style.kinematics_format == "dltdv" else "xray/points2d.csv"
    files[points_name] = W.points_2d_csv(names, file_pixels(style, pixels))
    time = np.arange(n_force) / force_rate
    trial_json: dict = {
        "schema_version": 2,
        "lab": "../lab.json",
        "trial_id": trial_id,
        "animal_id": animal_id,
        "body_mass_kg": body_mass_kg,
        "date": "2012-05-03",
        "notes": "synthetic trial (groundrun synth --lab-style); truth in truth.json",
        "kinematics": {"points_2d": points_name},
    }
    if style.force_layout == "split_lvm":
        step = np.zeros(n_force)
        step[trigger_index:] = 5.0  # a TTL step: no sample half-way
        first = {c: volts[1][:, i] for i, c in enumerate(_LOAD_KEYS)}
        first["Trigger"] = step
        files["force/plate1.lvm"] = _absolute_lvm(time, first, LABVIEW_START_S)
        d = SPLIT_DELAY_SAMPLES
        second = {c: volts[2][d:, i] for i, c in enumerate(_LOAD_KEYS)}
        files["force/plate2.lvm"] = _absolute_lvm(time[d:], second, LABVIEW_START_S)
    elif style.force_layout == "csv_forces":
        channels = {f"{c}_{p}": loads[p][:, i] for p in (1, 2) for i, c in enumerate(_LOAD_KEYS)}
        ttl = np.full(n_force, 5.0)
        ttl[trigger_index] = 2.5  # half-way at the trigger's sample: the interpolated crossing
        ttl[trigger_index + 1 :] = 0.0
        channels["TTL"] = ttl
        files["force/forces.csv"] = _excel_csv(time + CSV_TIME_START_S, channels)
    else:
        channels = {f"Dev1/ai{6 * (p - 1) + i}": volts[p][:, i] for p in (1, 2) for i in range(6)}
        channels[TRIGGER_CHANNEL["tdms_volts"]] = F.trigger_signal(n_force, trigger_index)
        files["force/daq.tdms"] = W.tdms_bytes(time, channels)
    if plate2_origin_m is not None:
        mirror = MIRROR if style.direction_of_travel == "-x" else np.eye(3)
        trial_json["plates"] = {"2": {"origin_m": (mirror @ plate2_origin_m).tolist()}}
    if style.force_layout == "split_lvm":
        trial_json["forces"] = {"recordings": {"plate1": {"file": "force/plate1.lvm"},
                                               "plate2": {"file": "force/plate2.lvm"}}}  # fmt: skip
    elif style.force_layout == "csv_forces":
        trial_json["forces"] = {"file": "force/forces.csv"}
    else:
        trial_json["forces"] = {"file": "force/daq.tdms"}
    files["trial.json"] = W.json_text(trial_json)
    return files


def _absolute_lvm(time_s: np.ndarray, channels: dict, start_s: float) -> str:
    """LabVIEW text with absolute time: ``Time_Pref Absolute`` and seconds since 1904."""
    text = W.lvm_text(time_s, channels)
    header, _, data = text.partition("\nX_Value")
    header = header.replace("Time_Pref\tRelative", "Time_Pref\tAbsolute")
    x0 = f"{start_s + time_s[0]:.6f}".replace(".", ",")
    # the segment's wall-clock start (LabVIEW writes it beside absolute stamps): 10:00:00 + t0
    clock = f"10:00:{time_s[0]:09.6f}".replace(".", ",")
    header = "\n".join(
        "Time\t" + "\t".join(clock for _ in channels) + "\t"
        if line.startswith("Time\t") and line.count("\t") > 1
        else line
        for line in header.split("\n")
    )
    header = "\n".join(
        "X0" + "\t" + "\t".join(x0 for _ in channels) + "\t" if line.startswith("X0\t") else line
        for line in header.split("\n")
    )
    names, _, rows = data.partition("\n")
    out = []
    for row, t in zip(rows.rstrip("\n").split("\n"), time_s):
        _, _, rest = row.partition("\t")
        out.append(f"{start_s + t:.6f}".replace(".", ",") + "\t" + rest)
    return header + "\nX_Value" + names + "\n" + "\n".join(out) + "\n"


def _excel_csv(time_s: np.ndarray, channels: dict) -> str:
    """``;``-separated CSV with decimal commas (European Excel), CRLF line ends."""
    names = list(channels)
    data = np.column_stack([time_s] + [channels[n] for n in names])
    rows = W._rows_text(data, 6, decimal=",", separator=";")
    return "\r\n".join(["t_s;" + ";".join(names), *rows]) + "\r\n"
