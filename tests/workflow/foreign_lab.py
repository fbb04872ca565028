"""A lab the project did not write: trial files rendered by independent code, described by lab.json.

Only the bird's motion and its truth come from ``pipeline.synth`` (a gait, a skeleton, the
template parameters the gait was built from). Every file is written here, with numpy, OpenCV
and the format descriptions of the docs, never with groundrun's writers or its camera model:

* two OpenCV pinhole cameras (1280 × 1024 px, their own intrinsics), lens distortion
  k1, k2, p1, p2 applied by :func:`cv2.projectPoints`; pixels exported 0-based, y down, in an
  XMALab-style CSV; DLT coefficients computed here for 1-based, y-up, undistorted pixels,
  in metres;
* the bird runs towards −x of the lab's frame;
* one LabVIEW file per plate (``X_Columns No``, ``Time_Pref Absolute`` with X0 = 0 and the
  segment's wall-clock ``Date`` / ``Time``: plate 2's record starts 23 ms after plate 1's),
  calibrated loads in N and N·m at 2 kHz, sensors turned 90° about the vertical (sensor x
  to the lab's +z); a constant offset on every channel; noise 2 mN (and 2e-5 N·m);
* a ``Sync`` channel in plate 1's file: a 0 → 5 V step whose first 5 V sample is the first
  x-ray frame.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

WIDTH, HEIGHT = 1280, 1024
FORCE_RATE_HZ = 2000.0
LEAD_S = 0.150  # force records start this long before the first x-ray frame
PLATE2_DELAY_S = 0.023
MIRROR = np.diag([-1.0, 1.0, -1.0])  # travel frame -> this lab's frame (runs towards -x)
#: sensor axes -> lab axes: sensor x = lab +z, sensor y = lab +x, sensor z = lab +y (up)
SENSOR_ROTATION = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
SENSOR_DEPTH_M = 0.004
PLATE_SIZE_M = (0.09, 0.08)
DISTORTION = np.array([-0.06, 0.012, 4e-4, -3e-4, 0.0])
ROLE_NAMES = {
    "beak_tip": "beak", "occiput": "skull", "caudal_cervical": "neck_base", "hip_l": "hip_left",
    "hip_r": "hip_right", "knee_l": "knee_left", "knee_r": "knee_right",
    "intertarsal_l": "ankle_left", "intertarsal_r": "ankle_right", "tmp_l": "mtp_left",
    "tmp_r": "mtp_right", "toe_tip_l": "toe_left", "toe_tip_r": "toe_right",
    "trunk_1": "back_1", "trunk_2": "back_2", "trunk_3": "back_3",
}  # fmt: skip


def _camera(centre_m, forward, down, focal_px, principal_px):
    """rvec, tvec, K of a camera at ``centre_m`` looking along ``forward`` with image-down ``down``."""
    z = np.asarray(forward, float) / np.linalg.norm(forward)
    y = np.asarray(down, float) / np.linalg.norm(down)
    x = np.cross(y, z)
    rotation = np.vstack([x, y, z])  # world -> camera
    tvec = -rotation @ np.asarray(centre_m, float)
    rvec, _ = cv2.Rodrigues(rotation)
    k = np.array(
        [[focal_px, 0.0, principal_px[0]], [0.0, focal_px, principal_px[1]], [0.0, 0.0, 1.0]]
    )
    return rvec, tvec, k, rotation


CAMERAS = (
    # lateral, from the lab's -z side; image right = lab -x (the direction of travel)
    _camera((0.0, 0.07, -1.3), (0, 0, 1), (0, -1, 0), 2100.0, (641.3, 508.2)),
    # from above; image right = lab -x
    _camera((0.0, 1.3, 0.0), (0, -1, 0), (0, 0, 1), 2050.0, (638.7, 513.9)),
)


def _dlt(rotation, tvec, k):
    """11 DLT coefficients for 1-based, y-up, undistorted pixels (docs/kinematics.md), object in m."""
    projection = k @ np.hstack([rotation, tvec[:, None]])
    to_dlt = np.array([[1.0, 0.0, 1.0], [0.0, -1.0, HEIGHT], [0.0, 0.0, 1.0]])  # u+1, H - v
    p = to_dlt @ projection
    p = p / p[2, 3]
    return np.concatenate([p[0], p[1], p[2, :3]])


def _lvm(channels: dict, units: dict, *, date: str, clock: str, rate: float) -> str:
    """LabVIEW Measurement text, X_Columns No, absolute time preference, decimal point."""
    names = list(channels)
    n = len(names)
    rows = np.column_stack([channels[c] for c in names])
    tab = "\t"
    lines = [
        "LabVIEW Measurement\t", "Writer_Version\t2", "Reader_Version\t2", "Separator\tTab",
        "Decimal_Separator\t.", "Multi_Headings\tNo", "X_Columns\tNo", "Time_Pref\tAbsolute",
        "Operator\tforeign", f"Date\t{date}", f"Time\t{clock}", "***End_of_Header***\t", "\t",
        f"Channels\t{n}" + tab * n, "Samples\t" + tab.join([str(len(rows))] * n) + tab,
        "Date\t" + tab.join([date] * n) + tab, "Time\t" + tab.join([clock] * n) + tab,
        "Y_Unit_Label\t" + tab.join(units[c] for c in names) + tab,
        "X_Dimension\t" + tab.join(["Time"] * n) + tab,
        "X0\t" + tab.join(["0.0000000000000000E+0"] * n) + tab,
        "Delta_X\t" + tab.join([f"{1.0 / rate:.6E}"] * n) + tab,
        "***End_of_Header***" + tab * (n + 1),
        "X_Value\t" + tab.join(names) + "\tComment",
    ]  # fmt: skip
    lines += ["\t" + "\t".join(f"{v:.7f}" for v in row) for row in rows]
    return "\n".join(lines) + "\n"


def write_foreign_trial(trial, folder: Path, *, rng: np.random.Generator) -> dict:
    """Render one synthetic trial's motion as the foreign lab's files; returns its truth."""
    folder.mkdir(parents=True)
    skeleton, gait, truth = trial.skeleton, trial.gait, trial.truth
    time = skeleton.time_s
    roles = list(ROLE_NAMES)
    points = np.stack([skeleton.landmarks[r] for r in roles], axis=1) @ MIRROR.T  # (n, m, 3), m
    header, columns = [], []
    for rvec, tvec, k, _ in CAMERAS:
        pixels, _ = cv2.projectPoints(points.reshape(-1, 1, 3), rvec, tvec, k, DISTORTION)
        pixels = pixels.reshape(len(time), len(roles), 2) + rng.normal(
            0.0, 0.5, (len(time), len(roles), 2)
        )
        assert (
            (pixels > 0).all()
            and (pixels[..., 0] < WIDTH).all()
            and (pixels[..., 1] < HEIGHT).all()
        )
        columns.append(pixels)
    for role in roles:
        for c in range(2):
            header += [f"{ROLE_NAMES[role]}_cam{c + 1}_X", f"{ROLE_NAMES[role]}_cam{c + 1}_Y"]
    table = np.concatenate([np.stack([columns[0][:, m], columns[1][:, m]], axis=1).reshape(len(time), 4) for m in range(len(roles))], axis=1)  # fmt: skip
    lines = [",".join(header)] + [",".join(f"{v:.3f}" for v in row) for row in table]
    (folder / "xray").mkdir()
    (folder / "xray" / "points.csv").write_text("\n".join(lines) + "\n")

    (folder / "force").mkdir()
    n_force = round((time[-1] - time[0] + LEAD_S + 0.1) * FORCE_RATE_HZ)
    for stance in truth["stances"]:
        plate = stance["plate"]
        delay = PLATE2_DELAY_S if plate == 2 else 0.0
        t = time[0] - LEAD_S + delay + np.arange(n_force) / FORCE_RATE_HZ  # kinematic clock
        grf = np.column_stack([gait.leg_force_n(stance["foot"], t), np.zeros(n_force)]) @ MIRROR.T
        centre = MIRROR @ plate_centre_travel(truth, plate)
        cop = MIRROR @ np.array(stance["cop_m"])
        origin = centre - SENSOR_DEPTH_M * np.array([0.0, 1.0, 0.0])
        applied = -grf
        moment = np.cross(cop - origin, applied)
        loads = np.hstack([applied @ SENSOR_ROTATION, moment @ SENSOR_ROTATION])
        loads += rng.normal(0.0, 1.0, loads.shape) * np.array([2e-3] * 3 + [2e-5] * 3)
        loads += rng.uniform(-0.05, 0.05, 6)  # the amplifier's offset, removed by the bias window
        channels = {
            name: loads[:, i] for i, name in enumerate(("Fx", "Fy", "Fz", "Mx", "My", "Mz"))
        }
        units = {
            "Fx": "Newtons",
            "Fy": "Newtons",
            "Fz": "Newtons",
            "Mx": "N.m",
            "My": "N.m",
            "Mz": "N.m",
        }
        if plate == 1:
            channels["Sync"] = np.where(
                np.arange(n_force) >= round(LEAD_S * FORCE_RATE_HZ), 5.0, 0.0
            )
            units["Sync"] = "Volts"
        clock = f"14:02:{7.5 + delay:.6f}"
        (folder / "force" / f"plate{plate}.lvm").write_text(
            _lvm(channels, units, date="2019/07/11", clock=clock, rate=FORCE_RATE_HZ)
        )
    return truth


#: Where the two plates physically are (travel frame, m): in line, 2 mm apart, on the track's
#: centre, where the generator's gaits put the feet.
PLATE_CENTRES_TRAVEL = {1: np.array([-0.046, 0.0, 0.0]), 2: np.array([0.046, 0.0, 0.0])}


def plate_centre_travel(truth: dict, plate: int) -> np.ndarray:
    """A plate's surface centre in the travel frame (m)."""
    return PLATE_CENTRES_TRAVEL[plate]


def write_lab(folder: Path, truth: dict) -> dict:
    """The foreign lab's lab.json and calibration, written from the docs' 'Describe your lab'."""
    (folder / "calibration").mkdir(parents=True, exist_ok=True)
    dlt = np.stack([_dlt(rotation, tvec.ravel(), k) for (_, tvec, k, rotation) in CAMERAS], axis=1)
    (folder / "calibration" / "dlt.csv").write_text(
        "\n".join(",".join(f"{v:.12g}" for v in row) for row in dlt) + "\n"
    )
    plates = []
    for plate in (1, 2):
        plates.append({
            "id": plate, "recording": f"plate{plate}",
            "channels": {c: c for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")},
            "size_m": list(PLATE_SIZE_M),
            "origin_m": (MIRROR @ plate_centre_travel(truth, plate)).tolist(),
            "rotation": SENSOR_ROTATION.tolist(), "sensor_offset_h_m": SENSOR_DEPTH_M,
            "calibration": {"torque_unit": "N·m"}, "bias_window_s": [0.0, 0.05], "leg": "infer",
        })  # fmt: skip
    lab = {
        "schema_version": 1,
        "lab_id": "foreign biplanar lab",
        "defaults": {
            "species": "Coturnix coturnix",
            "direction_of_travel": "-x",
            "kinematics": {
                "format": "xmalab", "frame_rate_hz": 1000.0, "first_frame": 1, "length_unit": "m",
                "dlt_coefficients": "calibration/dlt.csv",
                "pixel_convention": {"origin": 0, "y_axis": "down", "distorted": True},
                "image_size_px": [[WIDTH, HEIGHT], [WIDTH, HEIGHT]],
                "undistortion": {"model": "opencv", "cameras": [
                    {"camera_matrix": k.tolist(), "k1": DISTORTION[0], "k2": DISTORTION[1],
                     "p1": DISTORTION[2], "p2": DISTORTION[3], "k3": DISTORTION[4]}
                    for (_, _, k, _) in CAMERAS]},
            },
            "forces": {"format": "lvm", "sample_rate_hz": FORCE_RATE_HZ, "signal": "forces",
                       "recordings": {"plate1": {}, "plate2": {"alignment": {"method": "clock"}}}},
            "plates": plates,
            "sync": {"method": "trigger", "trigger_channel": "Sync", "level_v": 2.5,
                     "kinematics_trigger_frame": 1},
            "landmarks": {
                **{role: name for role, name in ROLE_NAMES.items() if not role.startswith("trunk_")},
                "trunk": [ROLE_NAMES[f"trunk_{i}"] for i in (1, 2, 3)],
            },
            "segment_table": "builtin:synthetic_quail",
        },
    }  # fmt: skip
    (folder / "lab.json").write_text(json.dumps(lab, indent=1))
    return lab


def write_trial_json(folder: Path, trial_id: str, mass_kg: float) -> None:
    """The per-trial description: ids, mass and files."""
    spec = {
        "schema_version": 2, "trial_id": trial_id, "animal_id": "F1", "body_mass_kg": mass_kg,
        "kinematics": {"points_2d": "xray/points.csv"},
        "forces": {"recordings": {"plate1": {"file": "force/plate1.lvm"},
                                  "plate2": {"file": "force/plate2.lvm"}}},
    }  # fmt: skip
    (folder / "trial.json").write_text(json.dumps(spec, indent=1))
