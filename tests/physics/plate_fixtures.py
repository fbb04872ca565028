"""Synthetic two-plate trials with known truth, written in the lab's LVM format.

Used by the force-ingest, sync and validate tests and by benchmarks/bench_forces.py.
The truth is the ground reaction in the lab frame; the file holds the voltages a
sensor with a known 6 x 6 calibration would give for it, plus a bias.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np

from pipeline.fileio import write_text_atomic
from pipeline.io.lvm import format_lvm
from pipeline.trial import DEFAULT_PLATE_ROTATION

BODY_MASS_KG = 0.21
RATE_HZ = 1000.0
DURATION_S = 2.0
H_M = 0.005
TRIGGER_TIME_S = 0.2503
PLATE_ORIGINS = ([0.0, 0.0, 0.0], [0.09, 0.0, 0.0])
STANCES_S = ((0.5, 0.9), (0.8, 1.2))


def calibration_matrices(seed: int = 7) -> list[np.ndarray]:
    """Two well-conditioned 6 x 6 matrices: N/V in force rows, N·mm/V in torque rows."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        matrix = np.diag([2.0, 2.0, 4.0, 60.0, 60.0, 50.0]) + rng.normal(
            0, 0.02, (6, 6)
        ) * np.array([[1.0]] * 3 + [[30.0]] * 3)
        out.append(matrix)
    return out


def truth(time: np.ndarray) -> list[dict[str, np.ndarray]]:
    """Per plate: lab-frame ground reaction (n, 3) N, CoP (n, 3) m, free moment (n,) N·m."""
    weight = BODY_MASS_KG * 9.80665
    plates = []
    for origin, (start, stop) in zip(PLATE_ORIGINS, STANCES_S):
        phase = np.clip((time - start) / (stop - start), 0.0, 1.0)
        loaded = (time > start) & (time < stop)
        vertical = np.where(loaded, 1.5 * weight * np.sin(np.pi * phase), 0.0)
        fore_aft = np.where(loaded, -0.2 * weight * np.sin(2 * np.pi * phase), 0.0)
        lateral = np.where(loaded, 0.05 * weight * np.sin(np.pi * phase), 0.0)
        force = np.column_stack([fore_aft, vertical, lateral])
        cop = np.column_stack(
            [origin[0] - 0.02 + 0.04 * phase, np.zeros_like(time), 0.006 + 0.0 * phase]
        )
        free = np.where(loaded, 1e-4 * np.sin(np.pi * phase), 0.0)
        plates.append(
            {"force": force, "cop": cop, "free_moment": free, "origin": np.array(origin, float)}
        )
    return plates


def sensor_volts(
    plate_truth: dict[str, np.ndarray], matrix_si: np.ndarray, bias: np.ndarray
) -> np.ndarray:
    """Voltages (n, 6) that give ``plate_truth`` through ``matrix_si`` (torque rows in N·m/V)."""
    rotation = DEFAULT_PLATE_ROTATION
    applied_force = -plate_truth["force"] @ rotation  # = -R^T g, row-wise
    r = (plate_truth["cop"] - plate_truth["origin"]) @ rotation + np.array([0.0, 0.0, H_M])
    unloaded = ~np.isfinite(r[:, 0])
    r[unloaded] = [0.0, 0.0, H_M]
    applied_moment = np.cross(r, applied_force)
    applied_moment[:, 2] += -plate_truth["free_moment"]
    loads = np.hstack([applied_force, applied_moment])
    return np.linalg.solve(matrix_si, loads.T).T + bias


def trial_spec(
    lvm_name: str = "force/plates.lvm", matrices: list[np.ndarray] | None = None
) -> dict:
    """A complete trial.json (schema_version 1) for the synthetic LVM trial."""
    matrices = matrices if matrices is not None else calibration_matrices()
    plates = []
    for k, (origin, matrix) in enumerate(zip(PLATE_ORIGINS, matrices), start=1):
        plates.append(
            {
                "id": k,
                "channels": {c: f"{c}{k}" for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")},
                "size_m": [0.09, 0.08],
                "origin_m": origin,
                "rotation": DEFAULT_PLATE_ROTATION.tolist(),
                "sensor_offset_h_m": H_M,
                "calibration": {"matrix": matrix.tolist(), "file": None, "torque_unit": "N·mm"},
                "bias_window_s": [0.0, 0.1],
                "leg": "infer",
            }
        )
    return {
        "schema_version": 1,
        "trial_id": "Q1_T03",
        "animal_id": "Q1",
        "species": "Coturnix coturnix",
        "body_mass_kg": BODY_MASS_KG,
        "date": "2012-05-03",
        "direction_of_travel": "+x",
        "kinematics": {
            "format": "xmalab",
            "points_2d": "xray/points2d.csv",
            "points_3d": None,
            "dlt_coefficients": "xray/dlt.csv",
            "offsets": None,
            "frame_rate_hz": 1000.0,
            "first_frame": 1,
            "length_unit": "mm",
            "pixel_convention": {"origin": 0, "y_axis": "down", "distorted": False},
        },
        "forces": {"format": "lvm", "file": lvm_name, "sample_rate_hz": RATE_HZ, "signal": "volts"},
        "plates": plates,
        "sync": {
            "method": "trigger",
            "trigger_channel": "Trigger",
            "level_v": 2.5,
            "kinematics_trigger_frame": 251,
        },
        "landmarks": {
            "beak_tip": "tob",
            "occiput": "occ",
            "caudal_cervical": "cmc",
            "hip_l": "hipL",
            "hip_r": "hipR",
            "knee_l": "kneeL",
            "knee_r": "kneeR",
            "intertarsal_l": "itjL",
            "intertarsal_r": "itjR",
            "tmp_l": "tmpL",
            "tmp_r": "tmpR",
            "toe_tip_l": "tomtL",
            "toe_tip_r": "tomtR",
            "trunk": ["tr1", "tr2", "tr3"],
        },
        "segment_table": "builtin:synthetic_quail",
    }


def force_channels(
    time: np.ndarray | None = None, seed: int = 7
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The LVM columns (volts) of the synthetic trial: Fx1..Mz1, Fx2..Mz2, Trigger."""
    if time is None:
        time = np.arange(int(DURATION_S * RATE_HZ)) / RATE_HZ
    rng = np.random.default_rng(seed + 1)
    channels = {}
    for k, (plate, matrix) in enumerate(zip(truth(time), calibration_matrices(seed)), start=1):
        si = matrix.copy()
        si[3:] *= 1e-3
        volts = sensor_volts(plate, si, rng.uniform(-0.1, 0.1, 6))
        for j, c in enumerate(("Fx", "Fy", "Fz", "Mx", "My", "Mz")):
            channels[f"{c}{k}"] = volts[:, j]
    channels["Trigger"] = np.where(time >= TRIGGER_TIME_S, 5.0, 0.0)
    return time, channels


def write_trial(
    folder: Path,
    *,
    spec: dict | None = None,
    channels: dict | None = None,
    time=None,
    decimal: str = ",",
    unit: str = "Volts",
) -> Path:
    """Write a synthetic trial folder (trial.json + force/plates.lvm + placeholder x-ray files)."""
    folder = Path(folder)
    if channels is None:
        time, channels = force_channels(time)
    spec = copy.deepcopy(spec) if spec is not None else trial_spec()
    units = {name: unit for name in channels}
    write_text_atomic(
        folder / spec["forces"]["file"],
        format_lvm(time, channels, units=units, decimal_separator=decimal),
    )
    for name in ("points_2d", "dlt_coefficients"):
        if spec["kinematics"].get(name):
            write_text_atomic(folder / spec["kinematics"][name], "placeholder\n")
    write_text_atomic(folder / "trial.json", json.dumps(spec, indent=2))
    write_text_atomic(folder / "truth.json", json.dumps({"note": "ignored by the pipeline"}))
    return folder
