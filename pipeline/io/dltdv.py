"""DLTdv8 / DLTdv7 "flat" CSV exports: xypts, xyzpts, xyzres, offsets and DLT coefficients.

Formats (as in the real DLTdv8 export in ``lapsansky2022-dltdv8/``):

- ``*_xypts.csv``: ``<pt>_cam<j>_X, <pt>_cam<j>_Y`` (DLTdv8) or ``_U/_V`` (older DLTdv), one row per
  frame, ``NaN`` where not digitized. The header looks like XMALab's, so the format comes from
  ``trial.json``, never guessed. DLTdv's pixels are those its DLT coefficients expect (1-based, y up,
  undistorted unless the project used an undistortion profile); ``trial.json``'s ``pixel_convention``
  still says which.
- ``*_xyzpts.csv``: ``<pt>_X, <pt>_Y, <pt>_Z``; ``*_xyzres.csv``: ``<pt>_dltres`` (DLT residual).
- ``*_offsets.csv``: ``cam<j>_offset``, the per-frame frame offset of each camera (integers). DLTdv
  stores every camera's point at the row of the base camera's frame, so the offsets are recorded,
  not applied again.
- DLT coefficients: 11 rows × n_cameras (:func:`pipeline.io.xmalab.read_dlt_coefficients`); an
  8-row (2-D) DLT is refused.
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
    looks_numeric,
    parse_camera_columns,
    parse_numeric_lines,
    parse_xyz_columns,
    read_text_lines,
    split_fields,
)
from pipeline.io.xmalab import read_dlt_coefficients

__all__ = [
    "read_dlt_coefficients",
    "read_dltdv_offsets",
    "read_dltdv_xypts",
    "read_dltdv_xyzpts",
    "read_dltdv_xyzres",
]


def _header_and_rows(path: str | os.PathLike, what: str) -> tuple[str, list[str], list[str]]:
    source = os.fspath(path)
    lines = read_text_lines(path)
    header = split_fields(lines[0], ",")
    if header and all(looks_numeric(cell) for cell in header if cell):
        raise DataError(
            source,
            f"no header row (a DLTdv {what} file starts with its column names)",
            where="line 1",
        )
    return source, header, data_lines(lines)


def _parse(rows: list[str], *, source: str, header: list[str]):
    return parse_numeric_lines(
        rows, delimiter=",", source=source, first_line_number=2, header=header
    )


def read_dltdv_xypts(
    path: str | os.PathLike, *, offsets: str | os.PathLike | None = None
) -> Points2D:
    """Read a DLTdv ``xypts.csv`` (2-D points of every camera).

    Parameters
    ----------
    path : path-like
        The xypts file, opened read-only.
    offsets : path-like, optional
        The matching ``offsets.csv``; its rows must match the xypts rows and its cameras the xypts cameras.

    Returns
    -------
    Points2D
        ``xy`` (n_frames, n_points, n_cameras, 2) in DLTdv pixels; ``offsets`` (n_frames, n_cameras) if given.
    """
    source, header, rows = _header_and_rows(path, "xypts")
    markers, n_cameras, columns = parse_camera_columns(
        header, source=source, axis_pairs=(("X", "Y"), ("U", "V"))
    )
    values = _parse(rows, source=source, header=header)
    frame_offsets = None
    if offsets is not None:
        frame_offsets = read_dltdv_offsets(offsets)
        if frame_offsets.shape[1] != n_cameras:
            raise DataError(
                offsets,
                f"has {frame_offsets.shape[1]} camera column(s); {source} has {n_cameras} camera(s)",
            )
        if frame_offsets.shape[0] != values.shape[0]:
            raise DataError(
                offsets, f"has {frame_offsets.shape[0]} rows; {source} has {values.shape[0]}"
            )
    return Points2D(markers=markers, xy=values[:, columns], offsets=frame_offsets, source=source)


def read_dltdv_offsets(path: str | os.PathLike) -> np.ndarray:
    """Read a DLTdv ``offsets.csv``: columns ``cam1_offset .. camN_offset``, integer frames.

    Returns
    -------
    ndarray of int, shape (n_frames, n_cameras)
    """
    source, header, rows = _header_and_rows(path, "offsets")
    pattern = re.compile(r"^cam(\d+)_offset$")
    for index, name in enumerate(header):
        match = pattern.match(name)
        if match is None or int(match.group(1)) != index + 1:
            raise DataError(
                source,
                f"unexpected column {name!r} (expected cam{index + 1}_offset)",
                where=f"line 1, column {index + 1}",
            )
    values = _parse(rows, source=source, header=header)
    bad = ~np.isfinite(values) | (values != np.round(values))
    if bad.any():
        row, column = np.argwhere(bad)[0]
        raise DataError(
            source,
            f"offset must be a whole number of frames, got {values[row, column]!r}",
            where=f"line {row + 2}, column {column + 1}",
        )
    return values.astype(np.int64)


def read_dltdv_xyzpts(
    path: str | os.PathLike, *, residuals: str | os.PathLike | None = None
) -> Points3D:
    """Read a DLTdv ``xyzpts.csv`` and, optionally, its ``xyzres.csv``.

    Parameters
    ----------
    path : path-like
        The xyzpts file (object-space unit of the DLT calibration).
    residuals : path-like, optional
        The matching xyzres file; its points and rows must match.

    Returns
    -------
    Points3D
        ``xyz`` (n_frames, n_points, 3); ``residuals`` (n_frames, n_points) DLT residuals when given.
    """
    source, header, rows = _header_and_rows(path, "xyzpts")
    markers, columns, _ = parse_xyz_columns(header, source=source)
    values = _parse(rows, source=source, header=header)
    result = Points3D(markers=markers, xyz=values[:, columns], source=source)
    if residuals is not None:
        residual_markers, residual_values = read_dltdv_xyzres(residuals)
        if residual_markers != markers:
            raise DataError(
                residuals,
                f"points {residual_markers} differ from {source}'s {markers}",
                where="line 1",
            )
        if residual_values.shape[0] != values.shape[0]:
            raise DataError(
                residuals, f"has {residual_values.shape[0]} rows; {source} has {values.shape[0]}"
            )
        result.residuals = residual_values
        result.info["residuals_file"] = os.fspath(residuals)
    return result


def read_dltdv_xyzres(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """Read a DLTdv ``xyzres.csv``: one ``<pt>_dltres`` column per point.

    Returns
    -------
    markers : list of str
    residuals : ndarray, shape (n_frames, n_points)
        DLT residuals (DLTdv's RMS of the reconstruction equations, about pixels).
    """
    source, header, rows = _header_and_rows(path, "xyzres")
    markers = []
    for index, name in enumerate(header):
        if not name.endswith("_dltres") or len(name) == len("_dltres"):
            raise DataError(
                source,
                f"unexpected column {name!r} (expected <pt>_dltres)",
                where=f"line 1, column {index + 1}",
            )
        markers.append(name[: -len("_dltres")])
    values = _parse(rows, source=source, header=header)
    return markers, values
