"""Writing a synthetic trial in the lab's formats (text produced deterministically, no timestamps).

Kinematics: XMALab 2-D points CSV (``<marker>_cam<j>_X/_Y``, ``NaN`` where not digitized)
or DLTdv ``xypts.csv`` (same header style), with the headerless 11 × n_cameras DLT
coefficient CSV and the calibration-grid PNGs. Forces: LabVIEW ``.lvm`` (tab separated,
decimal commas, one time column; written with :func:`pipeline.io.lvm.format_lvm`),
plain CSV, TDMS (npTDMS) or C3D analogs (ezc3d). Every writer returns the bytes or text so that the same
trial always gives the same files; files are written atomically.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np

from pipeline.fileio import atomic_path, write_text_atomic
from pipeline.io.lvm import format_lvm

KINEMATICS_FORMATS = ("xmalab", "dltdv")
FORCE_FORMATS = ("lvm", "csv", "tdms", "c3d")


def _rows_text(
    values: np.ndarray, digits: int, *, decimal: str = ".", separator: str = ","
) -> list[str]:
    """One text line per row of a 2-D float array, ``digits`` decimals, ``NaN`` for missing cells."""
    _n_rows, n_cols = values.shape
    template = separator.join([f"%.{digits}f"] * n_cols)
    lines = [template % tuple(row) for row in values.tolist()]
    if np.isnan(values).any():
        lines = [line.replace("nan", "NaN") for line in lines]
    if decimal != ".":
        lines = [line.replace(".", decimal) for line in lines]
    return lines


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
    n_frames, _n_markers, n_cameras, _ = pixels.shape
    header = ",".join(
        f"{m}_cam{c + 1}_{axis}" for m in markers for c in range(n_cameras) for axis in "XY"
    )
    lines = [header, *_rows_text(pixels.reshape(n_frames, -1), digits)]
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
    """LabVIEW ``.lvm`` text in volts: tab separated, decimal commas, one time column.

    The layout is exactly :func:`pipeline.io.lvm.format_lvm`'s (``x_columns="One"``,
    decimal commas, 6 decimals; tested byte for byte), with the data block formatted a row at a
    time, which is what makes writing 125 trials fast.
    """
    names = list(channels)
    header = format_lvm(time_s[:2], {n: np.asarray(channels[n][:2]) for n in names}, decimal_separator=",", x_columns="One", date="2012/05/03", clock="10:00:00,000")  # fmt: skip
    header_lines = header.split("\n")[:-3]  # drop the two data rows and the final newline
    samples_line = "Samples\t" + "\t".join(str(len(time_s)) for _ in names) + "\t"
    header_lines = [samples_line if line.startswith("Samples\t") else line for line in header_lines]
    data = np.column_stack([time_s] + [np.asarray(channels[n], dtype=float) for n in names])
    rows = _rows_text(data, 6, decimal=",", separator="\t")
    return "\n".join(header_lines + rows) + "\n"


def force_csv_text(time_s: np.ndarray, channels: dict[str, np.ndarray]) -> str:
    """Plain CSV: ``time`` then one column per channel (volts), 6 decimals."""
    names = list(channels)
    data = np.column_stack([time_s] + [channels[n] for n in names])
    return "\n".join(["time," + ",".join(names), *_rows_text(data, 6)]) + "\n"


def tdms_bytes(
    time_s: np.ndarray, channels: dict[str, np.ndarray], *, group: str = "Forces"
) -> bytes:
    """A TDMS file (npTDMS writer): one group, one float64 channel per signal, ``wf_increment`` set."""
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    step = float(time_s[1] - time_s[0])
    buffer = io.BytesIO()
    with TdmsWriter(buffer) as writer:
        objects = [
            RootObject(properties={"name": "groundrun synthetic trial"}),
            GroupObject(group, properties={}),
        ]
        for name, values in channels.items():
            objects.append(
                ChannelObject(
                    group,
                    name,
                    np.asarray(values, dtype=np.float64),
                    properties={
                        "wf_increment": step,
                        "wf_start_offset": float(time_s[0]),
                        "unit_string": "V",
                    },
                )
            )
        writer.write_segment(objects)
    return buffer.getvalue()


def c3d_bytes(time_s: np.ndarray, channels: dict[str, np.ndarray]) -> bytes:
    """A C3D file (ezc3d writer) with the channels as analogs in volts and no markers.

    Analog rate = the sample rate; ANALOG:LABELS are the channel names, so ``trial.json`` maps
    them like any other file's columns (signal ``volts``). Stored as floats (4 bytes: 1e-7 V).
    """
    import tempfile

    import ezc3d

    rate = 1.0 / float(time_s[1] - time_s[0])
    names = list(channels)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = np.array([rate])
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ()
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = np.array([rate])
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(names)
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = tuple("V" for _ in names)
    c3d["data"]["points"] = np.zeros((4, 0, len(time_s)))
    c3d["data"]["analogs"] = np.vstack([np.asarray(channels[n], dtype=float) for n in names])[None]
    with tempfile.TemporaryDirectory() as folder:  # ezc3d writes only to a path
        path = os.path.join(folder, "plates.c3d")
        c3d.write(path)
        with open(path, "rb") as handle:
            return handle.read()


def write_bytes_atomic(destination: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``destination`` atomically."""
    with atomic_path(destination) as tmp:
        tmp.write_bytes(data)
    return Path(destination)


def _rounded(obj, digits: int):
    if isinstance(obj, float):
        # significant digits, and the same number of decimals: values at round-off level
        # (a 1e-13 speed difference) print as 0 instead of as noise
        return round(float(f"{obj:.{digits}g}"), digits - 1) + 0.0 if np.isfinite(obj) else None
    if isinstance(obj, np.generic):
        return _rounded(obj.item(), digits)
    if isinstance(obj, np.ndarray):
        return _rounded(obj.tolist(), digits)
    if isinstance(obj, dict):
        return {k: _rounded(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_rounded(v, digits) for v in obj]
    return obj


def json_text(obj, *, digits: int = 12) -> str:
    """Indented JSON with a trailing newline, floats rounded to ``digits`` significant digits (and digits − 1 decimals).

    Twelve digits are far beyond any tolerance, and they keep the files byte-identical across
    platforms and library versions whose floating-point results differ in the last bits.
    Non-finite floats (a take-off after the simulation's end) are written as null.
    """
    return json.dumps(_rounded(obj, digits), indent=2) + "\n"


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
