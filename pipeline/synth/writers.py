"""Writing a synthetic trial in the lab's formats (text produced deterministically, no timestamps).

Kinematics: XMALab 2-D points CSV (``<marker>_cam<j>_X/_Y``, ``NaN`` where not digitized)
or DLTdv ``xypts.csv`` (same header style), with the headerless 11 × n_cameras DLT
coefficient CSV and the calibration-grid PNGs. Forces: LabVIEW ``.lvm`` (tab separated,
decimal commas, one time column; written with :func:`pipeline.ingest.lvm.format_lvm`),
plain CSV, or TDMS (npTDMS). Every writer returns the bytes or text so that the same
trial always gives the same files; files are written atomically.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np

from pipeline.fileio import atomic_path, write_text_atomic

KINEMATICS_FORMATS = ("xmalab", "dltdv")
FORCE_FORMATS = ("lvm", "csv", "tdms")


def _number(value: float, digits: int) -> str:
    return "NaN" if not np.isfinite(value) else f"{value:.{digits}f}"


def points_2d_csv(markers: list[str], pixels: np.ndarray, *, digits: int = 4) -> str:
    """XMALab / DLTdv 2-D points text.

    Parameters
    ----------
    markers : list of str
    pixels : ndarray, shape (n_frames, n_markers, n_cameras, 2)
        Pixel coordinates (NaN where not digitized).

    Examples
    --------
    >>> print(points_2d_csv(["a"], np.array([[[[1.0, 2.0], [3.0, np.nan]]]])), end="")
    a_cam1_X,a_cam1_Y,a_cam2_X,a_cam2_Y
    1.0000,2.0000,3.0000,NaN
    """
    n_frames, n_markers, n_cameras, _ = pixels.shape
    header = ",".join(f"{m}_cam{c + 1}_{axis}" for m in markers for c in range(n_cameras) for axis in "XY")
    flat = pixels.reshape(n_frames, -1)
    lines = [header] + [",".join(_number(v, digits) for v in row) for row in flat]
    return "\n".join(lines) + "\n"


def dlt_csv(coefficients: np.ndarray) -> str:
    """Headerless 11 × n_cameras DLT coefficient CSV (columns = cameras).

    Examples
    --------
    >>> dlt_csv(np.arange(22.0).reshape(2, 11)).splitlines()[0]
    '0,11'
    """
    columns = np.asarray(coefficients, dtype=float).T  # (11, n_cameras)
    return "\n".join(",".join(f"{v:.15g}" for v in row) for row in columns) + "\n"


def lvm_text(time_s: np.ndarray, channels: dict[str, np.ndarray]) -> str:
    """LabVIEW ``.lvm`` text in volts: tab separated, decimal commas, one time column."""
    from pipeline.ingest.lvm import format_lvm

    return format_lvm(time_s, channels, decimal_separator=",", x_columns="One", date="2012/05/03", clock="10:00:00,000")


def force_csv_text(time_s: np.ndarray, channels: dict[str, np.ndarray]) -> str:
    """Plain CSV: ``time`` then one column per channel (volts), 6 decimals."""
    names = list(channels)
    lines = ["time," + ",".join(names)]
    data = np.column_stack([time_s] + [channels[n] for n in names])
    lines += [",".join(f"{v:.6f}" for v in row) for row in data]
    return "\n".join(lines) + "\n"


def tdms_bytes(time_s: np.ndarray, channels: dict[str, np.ndarray], *, group: str = "Forces") -> bytes:
    """A TDMS file (npTDMS writer): one group, one float64 channel per signal, ``wf_increment`` set."""
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    step = float(time_s[1] - time_s[0])
    buffer = io.BytesIO()
    with TdmsWriter(buffer) as writer:
        objects = [RootObject(properties={"name": "groundrun synthetic trial"}), GroupObject(group, properties={})]
        for name, values in channels.items():
            objects.append(
                ChannelObject(
                    group,
                    name,
                    np.asarray(values, dtype=np.float64),
                    properties={"wf_increment": step, "wf_start_offset": float(time_s[0]), "unit_string": "V"},
                )
            )
        writer.write_segment(objects)
    return buffer.getvalue()


def write_bytes_atomic(destination: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``destination`` atomically."""
    with atomic_path(destination) as tmp:
        tmp.write_bytes(data)
    return Path(destination)


def json_text(obj) -> str:
    """Indented JSON with a trailing newline (floats as Python's shortest round-trip repr)."""
    from pipeline.fileio import _json_default

    return json.dumps(obj, indent=2, default=_json_default) + "\n"


def write_files(folder: str | os.PathLike, files: dict[str, str | bytes]) -> list[Path]:
    """Write ``{relative path: text or bytes}`` under ``folder`` atomically; returns the paths."""
    folder = Path(folder)
    written = []
    for relative, content in sorted(files.items()):
        path = folder / relative
        if isinstance(content, bytes):
            written.append(write_bytes_atomic(path, content))
        else:
            written.append(write_text_atomic(path, content))
    return written
