"""A first description of a folder of exports: what ``groundrun init`` infers, and what it cannot.

:func:`inspect_exports` opens every file of a trial folder read-only with the readers that know
its format (force files: their channels and rate; 2-D landmark exports: markers and cameras;
DLT coefficient tables; grid images) and :func:`draft_description` turns the inventory into a
``trial.json`` (and, for a new lab, a ``lab.json``) with every key it can fill and an explicit
placeholder (:data:`PLACEHOLDER_PREFIX`) for each it cannot; ``groundrun validate`` names each
placeholder left (:func:`pipeline.trial.checks.placeholder_problems`).

What it infers: the file formats and paths, force channel names mapped to plates
(``Fx1 … Mz1`` / ``Fx_1`` / ``1Fx`` … patterns), the trigger channel (a name with ``trig`` or
``ttl``), the force rate, landmark roles whose marker names say which they are (``hip_l``,
``hipL``, ``L_hip``, ``HIP_L``), the number of cameras. What it cannot: body mass, plate
geometry, calibration, pixel convention, frame rate, the trigger's kinematic frame.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.errors import DataError
from pipeline.io import read_force_file
from pipeline.io.xmalab import read_dlt_coefficients, read_xmalab_2d
from pipeline.trial.checks import PLACEHOLDER_PREFIX

_FORCE_SUFFIXES = {".lvm": "lvm", ".tdms": "tdms", ".c3d": "c3d", ".mot": "mot"}
_COMPONENTS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
_ROLES = (
    "beak_tip", "occiput", "caudal_cervical", "hip_l", "hip_r", "knee_l", "knee_r",
    "intertarsal_l", "intertarsal_r", "tmp_l", "tmp_r", "toe_tip_l", "toe_tip_r",
)  # fmt: skip


def placeholder(what: str) -> str:
    """The placeholder value of a key ``init`` cannot infer (``validate`` names it)."""
    return f"{PLACEHOLDER_PREFIX} {what}"


@dataclass
class ExportInventory:
    """What a folder of exports holds (paths relative to the folder)."""

    folder: Path
    force_files: dict[str, dict[str, Any]] = field(default_factory=dict)
    points_2d: dict[str, dict[str, Any]] = field(default_factory=dict)
    dlt_files: dict[str, int] = field(default_factory=dict)
    grid_images: list[str] = field(default_factory=list)
    unrecognised: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """A human-readable listing, one line each."""
        out = []
        for rel, f in self.force_files.items():
            out.append(
                f"force file {rel}: {f['format']}, {f['sample_rate_hz']:.6g} Hz, "
                f"{len(f['channels'])} channels: {', '.join(f['channels'])}"
            )
        for rel, p in self.points_2d.items():
            out.append(
                f"2-D landmarks {rel}: {p['n_cameras']} camera(s), {len(p['markers'])} markers: "
                f"{', '.join(p['markers'])}"
            )
        for rel, n in self.dlt_files.items():
            out.append(f"DLT coefficients {rel}: {n} camera(s)")
        for rel in self.grid_images:
            out.append(f"grid image {rel}")
        for rel in self.unrecognised:
            out.append(f"not recognised: {rel}")
        return out


def inspect_exports(folder: str | os.PathLike) -> ExportInventory:
    """Open each file of ``folder`` (recursively, read-only) with the reader that knows it.

    Files no reader recognises are listed as such; ``trial.json``, ``truth.json`` and
    ``lab.json`` are skipped.
    """
    folder = Path(folder)
    inventory = ExportInventory(folder)
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        rel = path.relative_to(folder).as_posix()
        if path.name in ("trial.json", "truth.json", "lab.json"):
            continue
        suffix = path.suffix.lower()
        if suffix in _FORCE_SUFFIXES:
            _add_force(inventory, rel, path, _FORCE_SUFFIXES[suffix])
        elif suffix == ".png" or suffix in (".tif", ".tiff", ".bmp"):
            inventory.grid_images.append(rel)
        elif suffix == ".csv":
            _add_csv(inventory, rel, path)
        else:
            inventory.unrecognised.append(rel)
    return inventory


def _add_force(inventory: ExportInventory, rel: str, path: Path, fmt: str) -> bool:
    try:
        raw = read_force_file(path, fmt, sample_rate_hz=1.0)
    except (DataError, ValueError):
        return False
    if raw.n_samples < 2:
        return False
    rate = (raw.n_samples - 1) / float(raw.time[-1] - raw.time[0])
    header = raw.info.get("header") or {}
    inventory.force_files[rel] = {
        "format": fmt,
        "sample_rate_hz": round(rate, 6),
        "channels": list(raw.channels),
        "units": {c: raw.unit(c) for c in raw.channels},
        "absolute_clock": str(header.get("Time_Pref", "")).lower() == "absolute",
    }
    return True


def _add_csv(inventory: ExportInventory, rel: str, path: Path) -> None:
    try:
        points = read_xmalab_2d(path)
        inventory.points_2d[rel] = {
            "format": "xmalab",
            "markers": list(points.markers),
            "n_cameras": int(points.xy.shape[2]),
        }
        return
    except (DataError, ValueError, IndexError):
        pass
    try:
        coefficients = read_dlt_coefficients(path)
        inventory.dlt_files[rel] = int(coefficients.shape[0])
        return
    except (DataError, ValueError, IndexError):
        pass
    if not _add_force(inventory, rel, path, "csv"):
        inventory.unrecognised.append(rel)


def guess_role(marker: str) -> str | None:
    """The landmark role a marker name says it is, or None.

    Examples
    --------
    >>> [guess_role(m) for m in ("hipL", "L_hip", "HIP_R", "toe_tip_l", "kneeX")]
    ['hip_l', 'hip_l', 'hip_r', 'toe_tip_l', None]
    """
    name = marker.lower()
    for role in _ROLES:
        base, _, side = role.rpartition("_")
        if not base or side not in ("l", "r"):
            if name == role:
                return role
            continue
        base_flat = base.replace("_", "")
        candidates = {
            role,
            f"{base_flat}{side}",
            f"{side}_{base}",
            f"{side}{base_flat}",
            f"{base}{side}",
            f"{base_flat}_{side}",
        }
        if name in candidates:
            return role
    return name if name in _ROLES else None


def _plate_channels(channels: list[str]) -> dict[int, dict[str, str]]:
    """Channels named like a plate's components (``Fx1``, ``Fx_1``, ``1Fx``, ``FX1``) -> plate -> component."""
    plates: dict[int, dict[str, str]] = {}
    for channel in channels:
        for component in _COMPONENTS:
            match = re.fullmatch(
                rf"(?:{component}[ _.-]?(\d+)|(\d+)[ _.-]?{component})", channel, re.IGNORECASE
            )
            if match:
                plates.setdefault(int(match.group(1) or match.group(2)), {})[component] = channel
    return {k: v for k, v in sorted(plates.items()) if set(v) >= {"Fx", "Fy", "Fz"}}


def draft_description(
    inventory: ExportInventory, *, trial_id: str, lab: bool
) -> tuple[dict, dict | None]:
    """``(trial.json, lab.json or None)`` drafted from an inventory.

    Parameters
    ----------
    inventory : ExportInventory
    trial_id : str
        Usually the folder's name.
    lab : bool
        Draft a ``lab.json`` too (``--new-lab``): the shared keys go there and the
        ``trial.json`` is ``schema_version`` 2 with only the per-trial ones.
    """
    force = next(iter(inventory.force_files.items()), None)
    forces: dict[str, Any] = {}
    plates: list[dict[str, Any]] = []
    sync: dict[str, Any] = {"method": "trigger", "trigger_channel": placeholder("the trigger channel"),
                            "kinematics_trigger_frame": placeholder("the x-ray frame the trigger marks")}  # fmt: skip
    if force is not None:
        rel, info = force
        forces = {"format": info["format"], "file": rel, "sample_rate_hz": info["sample_rate_hz"],
                  "signal": placeholder("volts, forces or lab_grf")}  # fmt: skip
        units = {u.strip().lower() for u in info["units"].values()}
        if units & {"v", "volt", "volts"}:
            forces["signal"] = "volts"
        elif units & {"n"}:
            forces["signal"] = "forces"
        for plate_id, channels in _plate_channels(info["channels"]).items():
            plate = {
                "id": plate_id,
                "channels": channels,
                "size_m": placeholder("surface length along x, width along z (m)"),
                "origin_m": placeholder("lab position of the surface centre (m)"),
                "sensor_offset_h_m": placeholder("sensor depth below the surface (m)"),
                "calibration": {"file": placeholder("ATI .cal file, or give a 6x6 matrix")}
                if forces["signal"] != "forces"
                else {"torque_unit": placeholder("N·m or N·mm")},
                "bias_window_s": placeholder("an unloaded interval [start, stop] (s from the record's start)"),
                "leg": "infer",
            }  # fmt: skip
            plates.append(plate)
        trigger = [c for c in info["channels"] if re.search("trig|ttl", c, re.IGNORECASE)]
        if trigger:
            sync["trigger_channel"] = trigger[0]
            sync["level_v"] = placeholder("the trigger threshold (V)")
    if not plates:
        plates = [{"id": 1, "channels": placeholder("component -> channel name (Fx, Fy, Fz, Mx, My, Mz)")}]  # fmt: skip
    points = next(iter(inventory.points_2d.items()), None)
    kinematics: dict[str, Any] = {
        "format": "xmalab",
        "frame_rate_hz": placeholder("x-ray frame rate (Hz)"),
        "length_unit": placeholder("mm or m: the DLT calibration object's unit"),
        "pixel_convention": {
            "origin": placeholder("0 or 1"),
            "y_axis": placeholder("down or up"),
            "distorted": placeholder("true or false"),
        },
    }
    landmarks: dict[str, Any] = {}
    if points is not None:
        rel, info = points
        kinematics["points_2d"] = rel
        trunk = [m for m in info["markers"] if re.match(r"(?i)tr(unk)?_?\d", m)]
        for marker in info["markers"]:
            role = guess_role(marker)
            if role and role not in landmarks:
                landmarks[role] = marker
        if trunk:
            landmarks["trunk"] = trunk
    for role in ("hip_l", "hip_r", "toe_tip_l", "toe_tip_r"):
        landmarks.setdefault(role, placeholder(f"the marker of {role}"))
    if inventory.dlt_files:
        kinematics["dlt_coefficients"] = next(iter(inventory.dlt_files))
    else:
        kinematics["dlt_coefficients"] = placeholder("DLT coefficients file")
    if inventory.grid_images:
        kinematics["undistortion"] = {"grid_images": list(inventory.grid_images),
                                      "model": "local_weighted_mean"}  # fmt: skip
    per_trial = {
        "trial_id": trial_id,
        "animal_id": placeholder("the animal's id"),
        "body_mass_kg": placeholder("body mass (kg)"),
    }
    shared = {
        "species": placeholder("species"),
        "direction_of_travel": placeholder("+x or -x"),
        "kinematics": kinematics,
        "forces": forces or placeholder("the force file"),
        "plates": plates,
        "sync": sync,
        "landmarks": landmarks,
        "segment_table": placeholder("builtin:synthetic_quail or your segment table"),
    }
    if not lab:
        return {"schema_version": 1, **per_trial, **shared}, None
    files = {"points_2d": kinematics.pop("points_2d", None)}
    force_file = forces.pop("file", None) if forces else None
    trial = {"schema_version": 2, **per_trial, "kinematics": {"points_2d": files["points_2d"]}}
    if force_file:
        trial["forces"] = {"file": force_file}
    # files of the trial folder are per trial; a lab's calibration files live beside lab.json
    for key in ("dlt_coefficients",):
        if key in kinematics and not str(kinematics[key]).startswith(PLACEHOLDER_PREFIX):
            trial["kinematics"][key] = kinematics.pop(key)
    if "undistortion" in kinematics:
        trial["kinematics"]["undistortion"] = {
            "grid_images": kinematics["undistortion"].pop("grid_images")
        }
    lab_json = {
        "schema_version": 1,
        "lab_id": inventory.folder.resolve().parent.name,
        "defaults": shared,
    }
    return trial, lab_json
