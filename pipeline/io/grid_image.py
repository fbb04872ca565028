"""Calibration-grid images (PNG, TIFF, ...): read-only, as 2-D arrays."""

from __future__ import annotations

import os

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import open_raw


def read_grid_image(path: str | os.PathLike) -> np.ndarray:
    """Read a calibration-grid image (PNG, TIFF, ...) read-only as a 2-D array (8 or 16 bit)."""
    import cv2  # optional heavy library: OpenCV loads only when a grid image is read

    try:
        with open_raw(path, "rb") as handle:
            buffer = np.frombuffer(handle.read(), dtype=np.uint8)
    except FileNotFoundError:
        raise DataError(path, "grid image not found") from None
    image = (
        cv2.imdecode(buffer, cv2.IMREAD_GRAYSCALE | cv2.IMREAD_ANYDEPTH) if buffer.size else None
    )
    if image is None:
        raise DataError(path, "not an image OpenCV can read")
    return image
