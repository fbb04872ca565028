"""XMALab "MayaCam 2.0" camera calibrations (text), as read by Autoscoper.

One file per camera, key blocks separated by blank lines::

    image size
    1760,1760

    camera matrix
    8673.95205439,0,794.139276646
    0,8724.06439459,866.791017756
    0,0,1

    rotation
    0.0019,-0.0377,0.9993
    ...

    translation
    -68.631716187
    125.474103605
    1368.54674372

``image size`` is width, height (px); ``camera matrix`` the intrinsics ``K`` for 0-based, y-down
pixels; ``rotation`` ``R`` and ``translation`` ``t`` (mm) take object space to the camera frame, so
that ``x ~ K (R X + t)``. :mod:`pipeline.physics.xray.dlt` converts this to DLT coefficients and back.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import write_text_atomic
from pipeline.io.landmark_data import parse_numeric_rows, read_text_lines

_BLOCKS = {"image size": (1, 2), "camera matrix": (3, 3), "rotation": (3, 3), "translation": (3, 1)}


@dataclass
class MayaCamCalibration:
    """One camera of an XMALab MayaCam 2.0 calibration.

    Attributes
    ----------
    image_size_px : tuple of int
        (width, height) in pixels.
    camera_matrix : ndarray, shape (3, 3)
        Intrinsics ``K`` (px), canonical 0-based y-down pixels.
    rotation : ndarray, shape (3, 3)
        Object space → camera rotation.
    translation : ndarray, shape (3,)
        Object space → camera translation (object-space unit, mm for XMALab).
    source : str
        File read ("" if built in memory).
    """

    image_size_px: tuple[int, int]
    camera_matrix: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    source: str = ""

    @property
    def camera_centre(self) -> np.ndarray:
        """Position of the x-ray source (camera centre) in object space, ``-Rᵀ t``."""
        return -self.rotation.T @ self.translation


def read_mayacam(
    path: str | os.PathLike, *, rotation_tolerance: float = 1e-6
) -> MayaCamCalibration:
    """Read one MayaCam 2.0 calibration file (read-only).

    Parameters
    ----------
    path : path-like
    rotation_tolerance : float
        Allowed ``max |R Rᵀ − I|`` (settings ``kinematics.rotation_orthonormal_tolerance``).

    Returns
    -------
    MayaCamCalibration

    Raises
    ------
    DataError
        A missing, repeated or unknown block, a block of the wrong shape, a bad number (naming its
        line), a non-rotation ``rotation``, or an intrinsic matrix whose last row is not (0, 0, 1).
    """
    source = os.fspath(path)
    lines = read_text_lines(path)
    blocks: dict[str, tuple[int, list[list[str]]]] = {}
    index = 0
    while index < len(lines):
        name = lines[index].strip().lower()
        if not name:
            index += 1
            continue
        if name not in _BLOCKS:
            raise DataError(
                source,
                f"unknown block {lines[index].strip()!r} (expected one of {', '.join(_BLOCKS)})",
                where=f"line {index + 1}",
            )
        if name in blocks:
            raise DataError(source, f"block {name!r} appears twice", where=f"line {index + 1}")
        start = index + 1
        index = start
        rows = []
        while (
            index < len(lines)
            and lines[index].strip()
            and lines[index].strip().lower() not in _BLOCKS
        ):
            rows.append(
                [
                    cell.strip()
                    for cell in lines[index].replace("\t", ",").split(",")
                    if cell.strip() != ""
                ]
            )
            index += 1
        blocks[name] = (start + 1, rows)
    for name in _BLOCKS:
        if name not in blocks:
            raise DataError(source, f"missing block {name!r}")
    values = {}
    for name, (n_rows, n_columns) in _BLOCKS.items():
        line, rows = blocks[name]
        if name == "translation" and len(rows) == 1 and len(rows[0]) == 3:
            rows = [[cell] for cell in rows[0]]  # also accept "tx,ty,tz" on one line
        if len(rows) != n_rows or any(len(row) != n_columns for row in rows):
            shape = f"{len(rows)} row(s) of {sorted({len(r) for r in rows})} value(s)"
            raise DataError(
                source,
                f"block {name!r} must be {n_rows} x {n_columns} numbers, got {shape}",
                where=f"line {line}",
            )
        values[name] = parse_numeric_rows(rows, source=source, first_line_number=line)
        if not np.isfinite(values[name]).all():
            raise DataError(source, f"block {name!r} has a non-finite number", where=f"line {line}")
    width, height = values["image size"][0]
    if width != round(width) or height != round(height) or width <= 0 or height <= 0:
        raise DataError(
            source,
            f"image size must be two positive integers, got {width:g}, {height:g}",
            where=f"line {blocks['image size'][0]}",
        )
    K = values["camera matrix"]
    if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0 or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise DataError(
            source,
            "camera matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0",
            where=f"line {blocks['camera matrix'][0]}",
        )
    R = values["rotation"]
    deviation = float(np.abs(R @ R.T - np.eye(3)).max())
    if deviation > rotation_tolerance or np.linalg.det(R) < 0:
        raise DataError(
            source,
            f"rotation is not a proper rotation (max |R Rᵀ - I| = {deviation:.2e}, det = {np.linalg.det(R):.6f})",
            where=f"line {blocks['rotation'][0]}",
        )
    return MayaCamCalibration(
        image_size_px=(int(width), int(height)),
        camera_matrix=K,
        rotation=R,
        translation=values["translation"][:, 0].copy(),
        source=source,
    )


def format_mayacam(calibration: MayaCamCalibration) -> str:
    """The MayaCam 2.0 text of a calibration (12 significant digits, as XMALab writes)."""

    def row(values) -> str:
        return ",".join(f"{value:.12g}" for value in values)

    width, height = calibration.image_size_px
    parts = [
        "image size",
        f"{width},{height}",
        "",
        "camera matrix",
        *(row(r) for r in calibration.camera_matrix),
        "",
        "rotation",
        *(row(r) for r in calibration.rotation),
        "",
        "translation",
        *(f"{value:.12g}" for value in calibration.translation),
    ]
    return "\n".join(parts) + "\n"


def write_mayacam(path: str | os.PathLike, calibration: MayaCamCalibration) -> None:
    """Write a MayaCam 2.0 file atomically (for outputs and synthetic trials, never beside raw data)."""
    write_text_atomic(path, format_mayacam(calibration))
