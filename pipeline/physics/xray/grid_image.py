"""Synthetic calibration-grid images with a known distortion (for tests and synthetic trials).

:func:`render_grid_image` draws what :func:`pipeline.physics.xray.undistort.fit_undistortion` expects:
a square grid of round holes, bright on a darker plate, seen through a circular x-ray field (black
outside), after a known radial distortion (:func:`radial_distort`). Dots are drawn anti-aliased at
4× resolution and averaged down, so their centroids sit at the distorted grid positions to a few
hundredths of a pixel.
"""

from __future__ import annotations

import numpy as np


def radial_distort(
    points: np.ndarray, *, centre_px: tuple[float, float], k1: float, k2: float = 0.0
) -> np.ndarray:
    """Radial (pincushion for k1 > 0) distortion about ``centre_px``: ``c + (p − c)(1 + k1 r² + k2 r⁴)``.

    Parameters
    ----------
    points : array_like, shape (..., 2)
        Undistorted canonical pixels.
    centre_px : (float, float)
        Distortion centre.
    k1, k2 : float
        Coefficients (px⁻², px⁻⁴).

    Returns
    -------
    ndarray, shape (..., 2)

    Examples
    --------
    >>> radial_distort([[110.0, 100.0]], centre_px=(100.0, 100.0), k1=1e-3)
    array([[111., 100.]])
    """
    points = np.asarray(points, dtype=float)
    offset = points - np.asarray(centre_px, dtype=float)
    r2 = (offset**2).sum(axis=-1, keepdims=True)
    return np.asarray(centre_px, dtype=float) + offset * (1.0 + k1 * r2 + k2 * r2**2)


def ideal_grid_points(
    *,
    image_size_px: tuple[int, int],
    spacing_px: float,
    origin_px: tuple[float, float] | None = None,
    angle_deg: float = 0.0,
    lattice: str = "square",
) -> np.ndarray:
    """Ideal grid positions covering the image: ``origin + spacing · Rot(angle) · (i e1 + j e2)``.

    ``e1 = (1, 0)``; ``e2 = (0, 1)`` for a square lattice, ``(cos 60°, sin 60°)`` for a hexagonal one
    (XMALab's perforated plate).

    Returns
    -------
    ndarray, shape (n, 2)
        Canonical pixels of the grid points inside the image.
    """
    width, height = image_size_px
    origin = np.array(
        [(width - 1) / 2, (height - 1) / 2] if origin_px is None else origin_px, dtype=float
    )
    n = int(np.ceil(np.hypot(width, height) / spacing_px)) + 1
    if lattice not in ("square", "hexagonal"):
        raise ValueError(f"lattice must be 'square' or 'hexagonal', got {lattice!r}")
    n = 2 * n if lattice == "hexagonal" else n
    i, j = np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1), indexing="ij")
    phi = np.radians(90.0 if lattice == "square" else 60.0)
    unit = np.stack([i.ravel() + j.ravel() * np.cos(phi), j.ravel() * np.sin(phi)], axis=1)
    angle = np.radians(angle_deg)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    points = origin + spacing_px * unit @ rotation.T
    inside = (
        (points[:, 0] >= 0)
        & (points[:, 0] <= width - 1)
        & (points[:, 1] >= 0)
        & (points[:, 1] <= height - 1)
    )
    return points[inside]


def render_grid_image(
    dot_centres_px: np.ndarray,
    *,
    image_size_px: tuple[int, int],
    dot_radius_px: float = 4.0,
    field_centre_px: tuple[float, float] | None = None,
    field_radius_px: float | None = None,
    plate_level: float = 60.0,
    dot_level: float = 200.0,
    noise_sd: float = 2.0,
    seed: int = 0,
) -> np.ndarray:
    """Draw bright round holes at ``dot_centres_px`` inside a circular field.

    Parameters
    ----------
    dot_centres_px : array_like, shape (n, 2)
        Dot centres (canonical px), usually :func:`radial_distort` of :func:`ideal_grid_points`.
    image_size_px : (int, int)
        (width, height).
    dot_radius_px : float
        Hole radius (px).
    field_centre_px, field_radius_px : optional
        Circular x-ray field (default: centred, radius 0.48 × the smaller side); black outside.
    plate_level, dot_level : float
        Grey levels of the plate and the holes (0–255).
    noise_sd : float
        Standard deviation of added Gaussian noise (grey levels), seeded by ``seed``.

    Returns
    -------
    ndarray of uint8, shape (height, width)
    """
    # OpenCV (heavy) loads only when a grid image is read, detected or drawn
    import cv2

    width, height = image_size_px
    factor = 4
    shift = 4  # cv2 fixed-point bits for sub-pixel circle centres
    canvas = np.full((height * factor, width * factor), plate_level, dtype=np.float32)
    scale = factor * (1 << shift)
    radius = round(dot_radius_px * scale)
    for x, y in np.asarray(dot_centres_px, dtype=float):
        # Canonical pixel centres: pixel (0, 0) covers [-0.5, 0.5]; at 4x its sub-pixels centre at (k + 0.5)/4 - 0.5.
        cx = round(((x + 0.5) * factor - 0.5) * (1 << shift))
        cy = round(((y + 0.5) * factor - 0.5) * (1 << shift))
        cv2.circle(
            canvas,
            (cx, cy),
            radius,
            float(dot_level),
            thickness=-1,
            lineType=cv2.LINE_AA,
            shift=shift,
        )
    image = cv2.resize(canvas, (width, height), interpolation=cv2.INTER_AREA)
    centre = np.array(
        [(width - 1) / 2, (height - 1) / 2] if field_centre_px is None else field_centre_px
    )
    field_radius = 0.48 * min(width, height) if field_radius_px is None else field_radius_px
    ys, xs = np.mgrid[0:height, 0:width]
    image[np.hypot(xs - centre[0], ys - centre[1]) > field_radius] = 0.0
    rng = np.random.default_rng(seed)
    image = image + rng.normal(0.0, noise_sd, image.shape)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)
