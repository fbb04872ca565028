"""Calibration-grid detection: the dots of an x-ray grid image found and matched to the ideal grid.

What the detector expects of the grid image (see docs/kinematics.md): a square or hexagonal grid
of round holes (bright, default) or beads (dark), of known or nearly constant spacing near the
centre; the grid's origin is the dot nearest to ``centre_px`` (default the image centre);
everything outside the circular field dark. The ideal grid is a similarity (origin, rotation,
spacing) fitted to the inner dots, where the distortion is smallest. Pixels are canonical
(0-based, y down).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass
class GridMatch:
    """Detected grid dots matched to the ideal grid.

    Attributes
    ----------
    distorted : ndarray, shape (m, 2)
        Detected dot centres (px).
    indices : ndarray of int, shape (m, 2)
        Grid indices (i along the grid's x direction, j along its y direction); (0, 0) is the origin dot.
    ideal : ndarray, shape (m, 2)
        Ideal (undistorted) positions (px).
    spacing_px : float
        Ideal grid spacing.
    angle_rad : float
        Rotation of the grid's i-axis from the image x-axis.
    origin_px : ndarray, shape (2,)
        Ideal position of the origin dot.
    lattice_deg : float
        Angle between the grid's two index directions: 90 (square) or 60 / 120 (hexagonal).
    """

    distorted: np.ndarray
    indices: np.ndarray
    ideal: np.ndarray
    spacing_px: float
    angle_rad: float
    origin_px: np.ndarray
    lattice_deg: float = 90.0


def detect_grid_dots(
    image: np.ndarray,
    *,
    polarity: str = "bright",
    min_area_px: float = 12.0,
    max_area_px: float = 5000.0,
    min_circularity: float = 0.75,
    area_tolerance: float = 0.5,
) -> np.ndarray:
    """Centres of the grid's holes (bright) or beads (dark) with ``cv2.SimpleBlobDetector``.

    Each blob centre is then refined to the intensity-weighted centroid (background subtracted) in a
    window of the blob's size, which is accurate to a few hundredths of a pixel for anti-aliased dots.
    Blobs whose area differs from the median by more than ``area_tolerance`` (a fraction) are dropped:
    they are dots cropped by the circular field, whose centroids are biased.

    Parameters
    ----------
    image : ndarray, shape (height, width)
        Grey-scale grid image (8 or 16 bit, or float).
    polarity : {"bright", "dark"}
        Bright holes on a dark plate, or dark beads on a bright background.
    min_area_px, max_area_px : float
        Blob area limits (px²).
    min_circularity : float
        ``4 π area / perimeter²`` of an accepted blob.
    area_tolerance : float
        Allowed relative deviation of a blob's area from the median blob area.

    Returns
    -------
    ndarray, shape (n, 2)
        Dot centres (canonical px), in detection order.
    """
    # OpenCV (heavy) loads only when a grid image is read, detected or drawn
    import cv2

    if polarity not in ("bright", "dark"):
        raise ValueError(f"polarity must be 'bright' or 'dark', got {polarity!r}")
    grey = np.asarray(image, dtype=float)
    if grey.ndim != 2:
        raise ValueError(f"the grid image must be grey-scale (2-D), got shape {grey.shape}")
    low, high = np.percentile(grey, [0.5, 99.5])
    scaled = np.clip((grey - low) / max(high - low, 1e-12), 0, 1)
    if polarity == "dark":
        scaled = 1.0 - scaled
    image8 = np.round(scaled * 255).astype(np.uint8)
    params = cv2.SimpleBlobDetector_Params()
    params.filterByColor = True
    params.blobColor = 255
    params.filterByArea = True
    params.minArea = float(min_area_px)
    params.maxArea = float(max_area_px)
    params.filterByCircularity = True
    params.minCircularity = float(min_circularity)
    params.filterByConvexity = False
    params.filterByInertia = False
    params.minThreshold = 20
    params.maxThreshold = 235
    params.thresholdStep = 10
    params.minDistBetweenBlobs = 2.0
    keypoints = cv2.SimpleBlobDetector_create(params).detect(image8)
    if not keypoints:
        return np.empty((0, 2))
    centres = np.array([kp.pt for kp in keypoints], dtype=float)
    sizes = np.array([kp.size for kp in keypoints], dtype=float)  # diameters
    areas = np.pi * (sizes / 2) ** 2
    median = np.median(areas)
    keep = np.abs(areas - median) <= area_tolerance * median
    centres, sizes = centres[keep], sizes[keep]
    return np.array([_refine_centroid(scaled, c, s) for c, s in zip(centres, sizes)]).reshape(-1, 2)


def _refine_centroid(intensity: np.ndarray, centre: np.ndarray, diameter: float) -> np.ndarray:
    """Background-subtracted intensity centroid in a square window around one blob."""
    height, width = intensity.shape
    half = int(np.ceil(0.5 * diameter + 2))
    x0, y0 = round(centre[0]), round(centre[1])
    if x0 - half < 0 or y0 - half < 0 or x0 + half >= width or y0 + half >= height:
        return centre
    window = intensity[y0 - half : y0 + half + 1, x0 - half : x0 + half + 1]
    ys, xs = np.mgrid[-half : half + 1, -half : half + 1]
    ring = np.hypot(xs, ys) >= half - 0.5
    background = np.median(window[ring])
    mass = np.clip(window - background, 0, None)
    mass[np.hypot(xs, ys) > half] = 0.0
    total = mass.sum()
    if total <= 0:
        return centre
    return np.array([x0 + (mass * xs).sum() / total, y0 + (mass * ys).sum() / total])


def match_grid(
    dots: np.ndarray,
    *,
    image_size_px: tuple[int, int],
    spacing_px: float | None = None,
    centre_px: tuple[float, float] | None = None,
    tolerance: float = 0.3,
    inner_radius_spacings: float = 3.5,
) -> GridMatch:
    """Match detected dots to a square grid and build the ideal grid.

    The dot nearest to ``centre_px`` (default the image centre) is the origin (0, 0); its nearest
    neighbours give the two grid directions (i: the one closest to the image's +x, j: to +y). The grid
    is grown outwards: a neighbour's position is predicted by linear extrapolation along the grid line
    (which follows the local distortion) and the nearest dot within ``tolerance`` × the local spacing
    is accepted. The ideal grid is the similarity ``origin + spacing · Rot(angle) · (i, j)`` fitted by
    least squares to the dots within ``inner_radius_spacings`` of the origin (spacing fixed when given).

    Parameters
    ----------
    dots : array_like, shape (n, 2)
        Detected dot centres (px).
    image_size_px : (int, int)
        (width, height).
    spacing_px : float, optional
        Known ideal spacing (px); estimated from the inner dots when None.
    centre_px : (float, float), optional
        Where the origin dot is (approximately).
    tolerance : float
        Accepted distance from the prediction, as a fraction of the local spacing.
    inner_radius_spacings : float
        Radius (in spacings) of the dots the ideal similarity is fitted to.

    Returns
    -------
    GridMatch

    Raises
    ------
    ValueError
        Fewer than 9 dots, or no two perpendicular neighbours of the origin dot.
    """
    # SciPy submodules load only when this is called
    from scipy.spatial import cKDTree

    dots = np.asarray(dots, dtype=float)
    if len(dots) < 9:
        raise ValueError(f"found only {len(dots)} grid dots; at least 9 are needed")
    tree = cKDTree(dots)
    width, height = image_size_px
    centre = np.array(
        [(width - 1) / 2, (height - 1) / 2] if centre_px is None else centre_px, dtype=float
    )
    origin = int(tree.query(centre)[1])
    distance, neighbours = tree.query(dots[origin], k=min(7, len(dots)))
    near = neighbours[1:][
        distance[1:] <= 1.3 * distance[1]
    ]  # the 4 (square) or 6 (hexagonal) neighbours
    vectors = dots[near] - dots[origin]
    a1 = vectors[np.argmax(vectors[:, 0])]
    others = vectors[~np.all(vectors == a1, axis=1)]
    if len(others) == 0:
        raise ValueError("the dot at the grid origin has no neighbours")
    a2 = others[np.argmax(others[:, 1])]
    between = np.degrees(
        np.arccos(np.clip(a1 @ a2 / (np.linalg.norm(a1) * np.linalg.norm(a2)), -1, 1))
    )
    lattice_deg = next(
        (ideal for ideal in (90.0, 60.0, 120.0) if abs(between - ideal) < 12.0), None
    )
    if lattice_deg is None:
        raise ValueError(
            f"the dots nearest the grid origin form neither a square nor a hexagonal grid "
            f"(neighbours {between:.0f} deg apart)"
        )
    basis = {(1, 0): a1, (0, 1): a2, (-1, 0): -a1, (0, -1): -a2}
    assigned: dict[tuple[int, int], int] = {(0, 0): origin}
    used = {origin}
    queue = deque([(0, 0)])
    while queue:
        node = queue.popleft()
        position = dots[assigned[node]]
        for step, default in basis.items():
            target = (node[0] + step[0], node[1] + step[1])
            if target in assigned:
                continue
            behind = (node[0] - step[0], node[1] - step[1])
            stride = position - dots[assigned[behind]] if behind in assigned else default
            predicted = position + stride
            distance, candidate = tree.query(predicted)
            if distance <= tolerance * np.linalg.norm(stride) and candidate not in used:
                assigned[target] = int(candidate)
                used.add(int(candidate))
                queue.append(target)
    indices = np.array(list(assigned), dtype=int)
    distorted = dots[list(assigned.values())]
    # a1 has the largest x and a2 the largest y component, so (a1, a2) is right-handed in the
    # y-down image for any grid rotation: index (i, j) maps to o + s Rot(angle) (i e1 + j e2), with
    # e1 = (1, 0) and e2 = (cos φ, sin φ), φ = 90° (square) or 60° / 120° (hexagonal).
    unit = lattice_positions(indices, lattice_deg)
    inner = np.hypot(unit[:, 0], unit[:, 1]) <= inner_radius_spacings
    origin_px, spacing, angle = _fit_similarity(unit[inner], distorted[inner], spacing_px)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    ideal = origin_px + spacing * unit @ rotation.T
    return GridMatch(
        distorted, indices, ideal, float(spacing), float(angle), origin_px, lattice_deg
    )


def lattice_positions(indices: np.ndarray, lattice_deg: float = 90.0) -> np.ndarray:
    """Unit-spacing positions ``i e1 + j e2`` of grid indices, shape (m, 2).

    Examples
    --------
    >>> lattice_positions(np.array([[1, 1]]), 60.0).round(6).tolist()
    [[1.5, 0.866025]]
    """
    phi = np.radians(lattice_deg)
    indices = np.asarray(indices, dtype=float)
    return np.stack(
        [indices[:, 0] + indices[:, 1] * np.cos(phi), indices[:, 1] * np.sin(phi)], axis=1
    )


def _fit_similarity(indices: np.ndarray, points: np.ndarray, spacing: float | None):
    """Least-squares ``points ≈ o + s Rot(θ) (i, j)``; ``s`` fixed when ``spacing`` is given."""
    w = indices[:, 0] + 1j * indices[:, 1]  # complex numbers: z = o + c w with c = s e^{iθ}
    z = points[:, 0] + 1j * points[:, 1]
    offset, factor = _complex_fit(w, z)
    angle = float(np.angle(factor))
    if spacing is not None:
        factor = spacing * np.exp(1j * angle)
        offset = np.mean(z - factor * w)
    return np.array([offset.real, offset.imag]), float(abs(factor)), angle


def _complex_fit(w: np.ndarray, z: np.ndarray) -> tuple[complex, complex]:
    design = np.stack([np.ones_like(w), w], axis=1)
    solution, *_ = np.linalg.lstsq(design, z, rcond=None)
    return complex(solution[0]), complex(solution[1])
