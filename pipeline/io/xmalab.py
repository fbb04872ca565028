"""XMALab exports: 2-D points, 3-D points and DLT coefficients (CSV).

Formats, as XMALab writes them (``Trial::save2dPoints``, ``Trial::save3dPoints``):

- **2-D points**: one row per frame, columns ``<marker>_cam<j>_X, <marker>_cam<j>_Y`` with ``j``
  from 1 and all cameras of a marker together; ``NaN`` where a marker was not digitized. With the
  "offset columns" option XMALab prefixes one offset column per camera, but writes their header
  cells ``cam0_offset``, ``cam1_offset`` ... with *no* separating commas (not even before the first
  marker column): ``cam0_offsetcam1_offsetF1_cam1_X,F1_cam1_Y,...``, while each data row has the
  extra ``0,0,`` cells. The export options (distorted or undistorted, 0- or 1-based pixels, y down or
  up) leave no trace in the file: ``trial.json``'s ``pixel_convention`` says which.
- **3-D points**: ``<marker>_X,<marker>_Y,<marker>_Z`` per marker, with an optional leading
  ``Frame`` column (1-based frame numbers) and, for filtered exports, an ``_<f>Hz`` suffix on the
  marker name (``tob_30Hz_X``).
- **DLT coefficients**: a headerless CSV of 11 rows × n_cameras columns, built for 1-based, y-up,
  undistorted pixels (see :mod:`pipeline.physics.xray.dlt`). 8 rows would be a 2-D (planar) DLT,
  which cannot reconstruct 3-D points and is refused.

All files are opened read-only.
"""

from __future__ import annotations

import os
import re

import numpy as np

from pipeline.errors import DataError
from pipeline.io.landmark_data import (
    Points2D,
    Points3D,
    data_lines,
    frame_numbers,
    looks_numeric,
    parse_camera_columns,
    parse_numeric_lines,
    parse_numeric_rows,
    parse_xyz_columns,
    read_text_lines,
    split_fields,
)

_OFFSET_PREFIX = re.compile(r"^((?:cam\d+_offset,?)+)")
_OFFSET_CELL = re.compile(r"cam(\d+)_offset")


def read_xmalab_2d(path: str | os.PathLike) -> Points2D:
    """Read an XMALab 2-D points export.

    Parameters
    ----------
    path : path-like
        The CSV file (opened read-only).

    Returns
    -------
    Points2D
        ``xy`` of shape (n_frames, n_markers, n_cameras, 2) in the file's pixels (convention from
        ``trial.json``); ``offsets`` (n_frames, n_cameras) when the offset columns were exported.

    Raises
    ------
    DataError
        Missing header, unexpected or missing columns, cameras not ``cam1..camN`` for every marker,
        truncated rows, or a cell that is not a number (naming line and column).
    """
    source = os.fspath(path)
    lines = read_text_lines(path)
    header_line = lines[0].strip()
    n_offsets = 0
    match = _OFFSET_PREFIX.match(header_line)
    if match:
        n_offsets = len(_OFFSET_CELL.findall(match.group(1)))
        header_line = header_line[match.end() :]
    header = split_fields(header_line, ",")
    if header and all(looks_numeric(cell) for cell in header if cell):
        raise DataError(
            source, "no header row (export the 2-D points with the header option)", where="line 1"
        )
    markers, n_cameras, columns = parse_camera_columns(header, source=source)
    if n_offsets and n_offsets != n_cameras:
        raise DataError(
            source,
            f"{n_offsets} offset columns for {n_cameras} cameras",
            where="line 1, offset header",
        )
    full_header = [f"cam{j}_offset" for j in range(n_offsets)] + header
    values = parse_numeric_lines(
        data_lines(lines), delimiter=",", source=source, first_line_number=2, header=full_header
    )
    offsets = values[:, :n_offsets] if n_offsets else None
    xy = values[:, n_offsets:][:, columns]
    return Points2D(markers=markers, xy=xy, offsets=offsets, source=source)


def read_xmalab_3d(path: str | os.PathLike) -> Points3D:
    """Read an XMALab 3-D points export (one file for all markers).

    Parameters
    ----------
    path : path-like
        The CSV file (opened read-only).

    Returns
    -------
    Points3D
        ``xyz`` (n_frames, n_markers, 3) in the DLT object-space unit (``trial.json``'s
        ``length_unit``); ``frames`` when the ``Frame`` column is present; ``info["filter_hz"]`` when
        the markers carry the ``_<f>Hz`` suffix of a filtered export.

    Raises
    ------
    DataError
        As :func:`read_xmalab_2d`; also non-integer or non-increasing frame numbers.
    """
    source = os.fspath(path)
    lines = read_text_lines(path)
    header = split_fields(lines[0], ",")
    if header and all(looks_numeric(cell) for cell in header if cell):
        raise DataError(
            source, "no header row (export the 3-D points with the header option)", where="line 1"
        )
    has_frame = header[0].lower() == "frame"
    marker_header = header[1:] if has_frame else header
    markers, columns, suffixes = parse_xyz_columns(
        marker_header, source=source, suffix_pattern=r"(?:_(?P<hz>[0-9]+(?:\.[0-9]+)?)Hz)?"
    )
    if len(set(suffixes)) > 1:
        raise DataError(
            source,
            f"markers filtered at different frequencies: {sorted(set(suffixes))}",
            where="line 1",
        )
    values = parse_numeric_lines(
        data_lines(lines), delimiter=",", source=source, first_line_number=2, header=header
    )
    frames = None
    if has_frame:
        frames = frame_numbers(values[:, 0], source=source, first_line_number=2)
        values = values[:, 1:]
    xyz = values[:, columns]
    info = {"filter_hz": float(suffixes[0])} if suffixes and suffixes[0] else {}
    return Points3D(markers=markers, xyz=xyz, frames=frames, info=info, source=source)


def read_dlt_coefficients(path: str | os.PathLike, *, n_cameras: int | None = None) -> np.ndarray:
    """Read a headerless DLT coefficient file (XMALab, DLTdv): 11 rows × one column per camera.

    Parameters
    ----------
    path : path-like
        The CSV (comma- or whitespace-separated) file, opened read-only.
    n_cameras : int, optional
        Expected number of cameras; a different column count is an error.

    Returns
    -------
    ndarray, shape (n_cameras, 11)
        Coefficients L1..L11 of each camera (L12 = 1). For XMALab, they map object space to 1-based,
        y-up, undistorted pixels.

    Raises
    ------
    DataError
        8 rows (a 2-D DLT), any other row count than 11, a header, ragged rows, a bad number,
        or a camera count other than ``n_cameras``.
    """
    source = os.fspath(path)
    lines = [line for line in read_text_lines(path)]
    while lines and not lines[-1].strip():
        lines.pop()
    delimiter = "," if "," in lines[0] else None
    rows = [split_fields(line, delimiter) for line in lines]
    if len(rows) == 8:
        raise DataError(
            source,
            "has 8 rows: a 2-D (planar) DLT, which cannot reconstruct 3-D points; 11 rows are needed",
        )
    if len(rows) != 11:
        raise DataError(
            source, f"has {len(rows)} rows; a 3-D DLT has 11 rows (one column per camera)"
        )
    values = parse_numeric_rows(
        rows,
        source=source,
        first_line_number=1,
        header=[f"camera {c + 1}" for c in range(len(rows[0]))],
    )
    if not np.isfinite(values).all():
        row, column = np.argwhere(~np.isfinite(values))[0]
        raise DataError(
            source, "DLT coefficients must be finite", where=f"line {row + 1}, column {column + 1}"
        )
    if n_cameras is not None and values.shape[1] != n_cameras:
        raise DataError(
            source,
            f"has coefficients for {values.shape[1]} camera(s); the landmark file has {n_cameras}",
        )
    return values.T.copy()
