"""Image-intensifier distortion: calibration-grid detection and XMALab's local weighted-mean mapping.

An x-ray image intensifier bends straight lines (pincushion and S-distortion) and its circular field
crops the picture. As in XMALab, a flat grid of holes (or beads) is imaged, the holes are detected
(``cv2.SimpleBlobDetector``), matched to the ideal grid, and a *local weighted mean* (LWM) mapping
is fitted (Goshtasby 1988, as implemented in XMALab's ``LocalUndistortion``):

- for every control point ``i`` a quadratic ``f_i(x, y) = a0 + a1 x + a2 y + a3 x y + a4 x² + a5 y²``
  is fitted (least squares) to its ``n_neighbours`` nearest control points (itself included);
- its radius of influence ``r_i`` is the distance to the farthest of those neighbours;
- a point ``p`` maps to ``Σ w_i f_i(p) / Σ w_i`` with ``w_i = 1 − 3 R² + 2 R³``,
  ``R = |p − c_i| / r_i``, over the control points with ``R < 1``.

Two LWM maps are fitted: distorted → ideal (to undistort landmarks) and ideal → distorted (to
distort synthetic points, and to refine undistortion by fixed-point iteration as XMALab does). A
point that no control point covers is returned as NaN, never passed through unchanged.

What the fitter expects of the grid image (see docs/kinematics.md): a square or hexagonal grid of round holes
(bright, default) or beads (dark), of known or nearly constant spacing near the centre; the grid's
origin is the dot nearest to ``centre_px`` (default the image centre); everything outside the
circular field dark. The ideal grid is a similarity (origin, rotation, spacing) fitted to the inner
dots, where the distortion is smallest: undistortion is only defined up to such a similarity, which
the DLT calibration absorbs.

Pixel coordinates here are canonical (0-based, y down; :data:`pipeline.kinematics.dlt.CANONICAL`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.errors import DataError

MODEL_SCHEMA = "groundrun.undistortion/1"


@dataclass
class LocalWeightedMeanMap:
    """A fitted local weighted-mean mapping of the image plane.

    Attributes
    ----------
    control_points : ndarray, shape (m, 2)
        Centres of the local quadratics (px, in the map's input space).
    coef_x, coef_y : ndarray, shape (m, 6)
        Quadratic coefficients of the output x and y, in coordinates relative to each control point:
        ``1, dx, dy, dx dy, dx², dy²``.
    radii : ndarray, shape (m,)
        Radius of influence of each control point (px).
    """

    control_points: np.ndarray
    coef_x: np.ndarray
    coef_y: np.ndarray
    radii: np.ndarray

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Map points, shape (..., 2) → (..., 2); NaN where no control point covers a point."""
        points = np.asarray(points, dtype=float)
        flat = points.reshape(-1, 2)
        out = np.full_like(flat, np.nan)
        finite = np.flatnonzero(np.isfinite(flat).all(axis=1))
        for start in range(0, finite.size, _CHUNK):
            rows = finite[start : start + _CHUNK]
            out[rows] = self._evaluate(flat[rows])
        return out.reshape(points.shape)

    def _evaluate(self, query: np.ndarray) -> np.ndarray:
        """Exact LWM at ``query`` (q, 2): every control point i contributes where |p - c_i| < r_i.

        The pairs are found from the control points' side (one ball query per control point, of its
        own radius, in a tree of the query points), so the result is exact for any spread of radii.
        """
        from scipy.spatial import cKDTree

        balls = cKDTree(query).query_ball_point(self.control_points, self.radii)
        counts = np.fromiter((len(b) for b in balls), dtype=np.int64, count=len(balls))
        result = np.full((len(query), 2), np.nan)
        if counts.sum() == 0:
            return result
        q = np.concatenate([np.asarray(b, dtype=np.int64) for b in balls if b])
        i = np.repeat(np.arange(len(balls)), counts)
        dx = query[q, 0] - self.control_points[i, 0]
        dy = query[q, 1] - self.control_points[i, 1]
        ratio = np.minimum(np.hypot(dx, dy) / self.radii[i], 1.0)
        weight = 1.0 - 3.0 * ratio**2 + 2.0 * ratio**3
        dxy, dxx, dyy = dx * dy, dx * dx, dy * dy
        cx, cy = self.coef_x[i], self.coef_y[i]
        fx = (
            cx[:, 0]
            + cx[:, 1] * dx
            + cx[:, 2] * dy
            + cx[:, 3] * dxy
            + cx[:, 4] * dxx
            + cx[:, 5] * dyy
        )
        fy = (
            cy[:, 0]
            + cy[:, 1] * dx
            + cy[:, 2] * dy
            + cy[:, 3] * dxy
            + cy[:, 4] * dxx
            + cy[:, 5] * dyy
        )
        total = np.bincount(q, weights=weight, minlength=len(query))
        covered = total > 0
        result[covered, 0] = (
            np.bincount(q, weights=weight * fx, minlength=len(query))[covered] / total[covered]
        )
        result[covered, 1] = (
            np.bincount(q, weights=weight * fy, minlength=len(query))[covered] / total[covered]
        )
        return result

    def to_dict(self) -> dict[str, Any]:
        return {
            "control_points": self.control_points.tolist(),
            "coef_x": self.coef_x.tolist(),
            "coef_y": self.coef_y.tolist(),
            "radii": self.radii.tolist(),
        }

    @classmethod
    def from_dict(cls, values: dict[str, Any], *, source: str, key: str) -> LocalWeightedMeanMap:
        try:
            control = np.asarray(values["control_points"], dtype=float)
            coef_x = np.asarray(values["coef_x"], dtype=float)
            coef_y = np.asarray(values["coef_y"], dtype=float)
            radii = np.asarray(values["radii"], dtype=float)
        except KeyError as exc:
            raise DataError(source, "missing entry", where=f"key '{key}.{exc.args[0]}'") from None
        except (TypeError, ValueError):
            raise DataError(source, "must hold arrays of numbers", where=f"key '{key}'") from None
        m = len(control)
        if (
            control.shape != (m, 2)
            or coef_x.shape != (m, 6)
            or coef_y.shape != (m, 6)
            or radii.shape != (m,)
            or m < 6
        ):
            raise DataError(
                source,
                "inconsistent shapes (need control_points m x 2, coef_x/coef_y m x 6, radii m, m >= 6)",
                where=f"key '{key}'",
            )
        if not (
            np.isfinite(control).all()
            and np.isfinite(coef_x).all()
            and np.isfinite(coef_y).all()
            and (radii > 0).all()
        ):
            raise DataError(
                source, "non-finite coefficients or non-positive radii", where=f"key '{key}'"
            )
        return cls(control, coef_x, coef_y, radii)


_CHUNK = 20000  # query points per evaluation block (bounds the memory of the pair arrays)

# Lookup tables by model content, so that a model reused from its JSON file for trial after trial
# (``undistortion.model_file``) is tabulated once per process. Small and bounded.
_TABLES: dict[str, tuple] = {}
_MAX_TABLES = 8


def fit_local_weighted_mean(
    source_points: np.ndarray, target_points: np.ndarray, *, n_neighbours: int = 12
) -> LocalWeightedMeanMap:
    """Fit XMALab's local weighted-mean mapping taking ``source_points`` to ``target_points``.

    Parameters
    ----------
    source_points, target_points : array_like, shape (m, 2)
        Corresponding points (px); the map's input space is that of ``source_points``.
    n_neighbours : int
        Points in each local quadratic fit (at least 6; XMALab's default is 12).

    Returns
    -------
    LocalWeightedMeanMap

    Examples
    --------
    An affine map is reproduced exactly (the quadratics contain it):

    >>> rng = np.random.default_rng(0)
    >>> src = rng.uniform(0, 100, (60, 2))
    >>> A = np.array([[1.01, 0.02], [-0.03, 0.99]])
    >>> lwm = fit_local_weighted_mean(src, src @ A.T + 5.0)
    >>> bool(np.allclose(lwm([[50.0, 40.0]]), np.array([[50.0, 40.0]]) @ A.T + 5.0))
    True
    """
    from scipy.spatial import cKDTree

    source_points = np.asarray(source_points, dtype=float)
    target_points = np.asarray(target_points, dtype=float)
    m = len(source_points)
    if n_neighbours < 6:
        raise ValueError(f"a quadratic needs at least 6 neighbours, got {n_neighbours}")
    if m < n_neighbours:
        raise ValueError(f"need at least {n_neighbours} control points, got {m}")
    distance, index = cKDTree(source_points).query(source_points, k=n_neighbours)
    radii = distance[:, -1]
    delta = source_points[index] - source_points[:, None, :]  # (m, k, 2), local coordinates
    scale = np.maximum(radii, 1e-12)[:, None]
    dx, dy = delta[..., 0] / scale, delta[..., 1] / scale  # scaled for conditioning
    basis = np.stack([np.ones_like(dx), dx, dy, dx * dy, dx * dx, dy * dy], axis=-1)  # (m, k, 6)
    pinv = np.linalg.pinv(basis)  # (m, 6, k)
    coef_x = np.einsum("mjk,mk->mj", pinv, target_points[index][..., 0])
    coef_y = np.einsum("mjk,mk->mj", pinv, target_points[index][..., 1])
    unscale = np.stack(
        [np.ones(m), 1 / radii, 1 / radii, 1 / radii**2, 1 / radii**2, 1 / radii**2], axis=1
    )
    return LocalWeightedMeanMap(source_points.copy(), coef_x * unscale, coef_y * unscale, radii)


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


@dataclass
class UndistortionModel:
    """A fitted image-intensifier undistortion of one camera (canonical pixels).

    Attributes
    ----------
    image_size_px : (int, int)
        (width, height) of the images it applies to.
    undistort_map : LocalWeightedMeanMap
        Distorted → ideal.
    distort_map : LocalWeightedMeanMap
        Ideal → distorted.
    refine_iterations : int
        Fixed-point refinement steps of :meth:`undistort` (0: the LWM alone).
    info : dict
        Provenance: grid spacing, angle, number of dots, fit residuals, source image and its SHA-256.
    """

    image_size_px: tuple[int, int]
    undistort_map: LocalWeightedMeanMap
    distort_map: LocalWeightedMeanMap
    refine_iterations: int = 2
    lookup_step_px: float = 4.0
    info: dict[str, Any] = field(default_factory=dict)

    model: str = "local_weighted_mean"

    def undistort(self, points: np.ndarray, *, exact: bool = False) -> np.ndarray:
        """Distorted → undistorted pixels, shape (..., 2); NaN outside the calibrated grid.

        The LWM estimate is refined ``refine_iterations`` times so that :meth:`distort` of the result
        reproduces the input (XMALab's ``transformPoint`` with ``withRefine``). Unless ``exact``, the
        exact mapping is tabulated once on a grid of ``lookup_step_px`` (like XMALab's undistortion
        lookup table) and interpolated bilinearly: the error is ``step² / 8`` times the second derivative
        of the distortion, below 0.01 px for image-intensifier distortions, and thousands of landmarks
        cost milliseconds. Interpolation next to an uncovered (NaN) node gives NaN.
        """
        points = np.asarray(points, dtype=float)
        if exact or self.lookup_step_px <= 0:
            return self._undistort_exact(points)
        from scipy.ndimage import map_coordinates

        origin, step, table_x, table_y = self._lookup_table()
        flat = points.reshape(-1, 2)
        coordinates = np.stack([(flat[:, 1] - origin[1]) / step, (flat[:, 0] - origin[0]) / step])
        finite = np.isfinite(coordinates).all(axis=0)
        coordinates[:, ~finite] = -1.0  # outside the table: cval
        out = np.stack(
            [
                map_coordinates(table_x, coordinates, order=1, mode="constant", cval=np.nan),
                map_coordinates(table_y, coordinates, order=1, mode="constant", cval=np.nan),
            ],
            axis=1,
        )
        out[~finite] = np.nan
        return out.reshape(points.shape)

    def content_digest(self) -> str:
        """SHA-256 of the mapping coefficients and settings (identifies a model across save/load)."""
        import hashlib

        digest = hashlib.sha256()
        for mapping in (self.undistort_map, self.distort_map):
            for array in (mapping.control_points, mapping.coef_x, mapping.coef_y, mapping.radii):
                digest.update(np.ascontiguousarray(array, dtype=float).tobytes())
        digest.update(f"{self.refine_iterations}:{float(self.lookup_step_px)!r}".encode())
        return digest.hexdigest()

    def _lookup_table(self):
        key = self.content_digest()
        cached = _TABLES.get(key)
        if cached is not None:
            return cached
        step = float(self.lookup_step_px)
        low = np.floor(self.undistort_map.control_points.min(axis=0) / step) * step
        high = np.ceil(self.undistort_map.control_points.max(axis=0) / step) * step
        xs = np.arange(low[0], high[0] + step / 2, step)
        ys = np.arange(low[1], high[1] + step / 2, step)
        grid = np.stack(np.meshgrid(xs, ys), axis=-1)  # (ny, nx, 2)
        values = self._undistort_exact(grid)
        table = (low, step, values[..., 0], values[..., 1])
        if len(_TABLES) >= _MAX_TABLES:
            _TABLES.pop(next(iter(_TABLES)))
        _TABLES[key] = table
        return table

    def _undistort_exact(self, points: np.ndarray) -> np.ndarray:
        estimate = self.undistort_map(points)
        for _ in range(self.refine_iterations):
            mismatch = points - self.distort_map(estimate)
            update = estimate + mismatch
            good = np.isfinite(update).all(axis=-1)
            estimate = np.where(good[..., None], update, estimate)
        return estimate

    def distort(self, points: np.ndarray) -> np.ndarray:
        """Undistorted → distorted pixels, shape (..., 2); NaN outside the calibrated grid."""
        return self.distort_map(points)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (for the output's provenance and :func:`save_undistortion_model`)."""
        return {
            "schema": MODEL_SCHEMA,
            "model": self.model,
            "image_size_px": list(self.image_size_px),
            "refine_iterations": int(self.refine_iterations),
            "lookup_step_px": float(self.lookup_step_px),
            "info": self.info,
            "undistort": self.undistort_map.to_dict(),
            "distort": self.distort_map.to_dict(),
        }

    @classmethod
    def from_dict(
        cls, values: dict[str, Any], *, source: str = "undistortion model"
    ) -> UndistortionModel:
        """Rebuild a model from :meth:`to_dict` output; errors name the key."""
        if not isinstance(values, dict):
            raise DataError(source, "must be a JSON object", where="(top level)")
        if values.get("schema") != MODEL_SCHEMA:
            raise DataError(
                source,
                f"must be {MODEL_SCHEMA!r}, got {values.get('schema')!r}",
                where="key 'schema'",
            )
        if values.get("model") != "local_weighted_mean":
            raise DataError(source, f"unknown model {values.get('model')!r}", where="key 'model'")
        size = values.get("image_size_px")
        if not (
            isinstance(size, list)
            and len(size) == 2
            and all(isinstance(v, int) and v > 0 for v in size)
        ):
            raise DataError(
                source, "must be [width, height], positive integers", where="key 'image_size_px'"
            )
        iterations = values.get("refine_iterations", 2)
        if not isinstance(iterations, int) or iterations < 0:
            raise DataError(
                source, "must be a non-negative integer", where="key 'refine_iterations'"
            )
        step = values.get("lookup_step_px", 4.0)
        if not isinstance(step, (int, float)) or step < 0:
            raise DataError(
                source, "must be a non-negative number (0: exact)", where="key 'lookup_step_px'"
            )
        for key in ("undistort", "distort"):
            if not isinstance(values.get(key), dict):
                raise DataError(source, "missing or not an object", where=f"key '{key}'")
        return cls(
            image_size_px=(size[0], size[1]),
            undistort_map=LocalWeightedMeanMap.from_dict(
                values["undistort"], source=source, key="undistort"
            ),
            distort_map=LocalWeightedMeanMap.from_dict(
                values["distort"], source=source, key="distort"
            ),
            refine_iterations=iterations,
            lookup_step_px=float(step),
            info=dict(values.get("info") or {}),
        )


def save_undistortion_model(
    model: UndistortionModel | RadialUndistortionModel, destination: str | os.PathLike
) -> None:
    """Write a model as JSON atomically (into an output folder, never beside raw data)."""
    from pipeline.fileio import write_json_atomic

    write_json_atomic(destination, model.to_dict())


def load_undistortion_model(path: str | os.PathLike) -> UndistortionModel | RadialUndistortionModel:
    """Read a model saved by :func:`save_undistortion_model` (read-only)."""
    import json

    from pipeline.fileio import open_raw

    try:
        with open_raw(path, "r", encoding="utf-8") as handle:
            values = json.load(handle)
    except FileNotFoundError:
        raise DataError(path, "undistortion model file not found") from None
    except json.JSONDecodeError as exc:
        raise DataError(
            path, f"not valid JSON ({exc.msg})", where=f"line {exc.lineno}, column {exc.colno}"
        ) from None
    return undistortion_model_from_dict(values, source=os.fspath(path))


def undistortion_model_from_dict(
    values: dict[str, Any], *, source: str = "undistortion model"
) -> UndistortionModel | RadialUndistortionModel:
    """Rebuild either kind of model from its ``to_dict()`` (dispatching on ``"model"``)."""
    if isinstance(values, dict) and values.get("model") == "radial":
        return RadialUndistortionModel.from_dict(values, source=source)
    return UndistortionModel.from_dict(values, source=source)


def read_grid_image(path: str | os.PathLike) -> np.ndarray:
    """Read a calibration-grid image (PNG, TIFF, ...) read-only as a 2-D array (8 or 16 bit)."""
    import cv2

    from pipeline.fileio import open_raw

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
    from collections import deque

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


def fit_undistortion(
    image: np.ndarray,
    *,
    spacing_px: float | None = None,
    centre_px: tuple[float, float] | None = None,
    polarity: str = "bright",
    n_neighbours: int = 12,
    min_area_px: float = 12.0,
    max_area_px: float = 5000.0,
    min_circularity: float = 0.75,
    area_tolerance: float = 0.5,
    match_tolerance: float = 0.3,
    refine_iterations: int = 2,
    lookup_step_px: float = 4.0,
    model: str = "local_weighted_mean",
    source: str = "grid image",
) -> UndistortionModel | RadialUndistortionModel:
    """Detect, match and fit: an :class:`UndistortionModel` from one calibration-grid image.

    Parameters
    ----------
    image : ndarray, shape (height, width)
        The grid image.
    spacing_px, centre_px, polarity
        As in :func:`match_grid` and :func:`detect_grid_dots` (from ``trial.json``'s ``undistortion``).
    n_neighbours, min_area_px, max_area_px, min_circularity, area_tolerance, match_tolerance, refine_iterations, lookup_step_px
        Settings ``kinematics.lwm_neighbours``, ``grid_min_blob_area_px``, ``grid_max_blob_area_px``,
        ``grid_min_circularity``, ``grid_blob_area_tolerance``, ``grid_match_tolerance``,
        ``undistort_refine_iterations``, ``undistort_lookup_step_px``.
    model : {"local_weighted_mean", "radial"}
        XMALab's local weighted mean (default), or an OpenCV-style radial-tangential model
        (:func:`fit_radial_model`), which suits intensifiers whose distortion is close to radial.
    source : str
        Named in errors (the image file).

    Returns
    -------
    UndistortionModel or RadialUndistortionModel
        ``info`` records the spacing, angle, origin, dot counts and the RMS / max residual of the
        fitted maps at the control points (px).

    Raises
    ------
    DataError
        Too few dots found or matched (names ``source``).
    """
    height, width = np.asarray(image).shape[:2]
    dots = detect_grid_dots(
        image,
        polarity=polarity,
        min_area_px=min_area_px,
        max_area_px=max_area_px,
        min_circularity=min_circularity,
        area_tolerance=area_tolerance,
    )
    try:
        match = match_grid(
            dots,
            image_size_px=(width, height),
            spacing_px=spacing_px,
            centre_px=centre_px,
            tolerance=match_tolerance,
        )
    except ValueError as exc:
        raise DataError(source, f"calibration grid not found: {exc}") from None
    if len(match.distorted) < max(3 * n_neighbours, 30):
        raise DataError(
            source,
            f"only {len(match.distorted)} of {len(dots)} dots matched to the grid; need at least {max(3 * n_neighbours, 30)}",
        )
    if model == "radial":
        radial = fit_radial_model(
            match, image_size_px=(int(width), int(height)), spacing_px=spacing_px
        )
        radial.info.update({"n_dots_detected": len(dots), "polarity": polarity})
        return radial
    if model != "local_weighted_mean":
        raise ValueError(f"model must be 'local_weighted_mean' or 'radial', got {model!r}")
    undistort_map = fit_local_weighted_mean(match.distorted, match.ideal, n_neighbours=n_neighbours)
    distort_map = fit_local_weighted_mean(match.ideal, match.distorted, n_neighbours=n_neighbours)
    back = undistort_map(match.distorted) - match.ideal
    error = np.hypot(back[:, 0], back[:, 1])
    info = {
        "n_dots_detected": len(dots),
        "n_dots_matched": len(match.distorted),
        "spacing_px": match.spacing_px,
        "angle_deg": float(np.degrees(match.angle_rad)),
        "origin_px": match.origin_px.tolist(),
        "lattice_deg": match.lattice_deg,
        "polarity": polarity,
        "n_neighbours": n_neighbours,
        "fit_rms_px": float(np.sqrt(np.mean(error**2))),
        "fit_max_px": float(error.max()),
        "max_displacement_px": float(np.hypot(*(match.distorted - match.ideal).T).max()),
    }
    return UndistortionModel(
        image_size_px=(int(width), int(height)),
        undistort_map=undistort_map,
        distort_map=distort_map,
        refine_iterations=refine_iterations,
        lookup_step_px=lookup_step_px,
        info=info,
    )


@dataclass
class RadialUndistortionModel:
    """OpenCV-style radial-tangential distortion about a fitted centre (canonical pixels).

    With ``u = (p_ideal − centre) / scale`` and ``r² = |u|²``, the distorted point is
    ``centre + scale · d(u)``, ``d(u) = u (1 + k1 r² + k2 r⁴) + (2 p1 ux uy + p2 (r² + 2 ux²),
    p1 (r² + 2 uy²) + 2 p2 ux uy)`` (OpenCV's ``k1, k2, p1, p2``, with a pixel scale instead of a
    focal length). :meth:`undistort` inverts it by OpenCV's fixed-point iteration.

    Attributes
    ----------
    image_size_px : (int, int)
    centre_px : ndarray, shape (2,)
        Distortion centre.
    scale_px : float
        Normalizing radius (px).
    k1, k2, p1, p2 : float
        Coefficients (dimensionless, in units of ``scale_px``).
    support_radius_px : float
        Distorted points farther than this from the centre (beyond the calibrated grid) give NaN.
    iterations : int
        Fixed-point iterations of :meth:`undistort`.
    info : dict
        Provenance (as :class:`UndistortionModel`).
    """

    image_size_px: tuple[int, int]
    centre_px: np.ndarray
    scale_px: float
    k1: float
    k2: float
    p1: float
    p2: float
    support_radius_px: float
    iterations: int = 20
    info: dict[str, Any] = field(default_factory=dict)

    model: str = "radial"

    def _distort_normalized(self, u: np.ndarray) -> np.ndarray:
        x, y = u[..., 0], u[..., 1]
        r2 = x * x + y * y
        radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2
        dx = 2 * self.p1 * x * y + self.p2 * (r2 + 2 * x * x)
        dy = self.p1 * (r2 + 2 * y * y) + 2 * self.p2 * x * y
        return np.stack([x * radial + dx, y * radial + dy], axis=-1)

    def distort(self, points: np.ndarray) -> np.ndarray:
        """Undistorted → distorted pixels, shape (..., 2)."""
        u = (np.asarray(points, dtype=float) - self.centre_px) / self.scale_px
        return self.centre_px + self.scale_px * self._distort_normalized(u)

    def undistort(self, points: np.ndarray, *, exact: bool = False) -> np.ndarray:
        """Distorted → undistorted pixels, shape (..., 2); NaN beyond ``support_radius_px``."""
        points = np.asarray(points, dtype=float)
        target = (points - self.centre_px) / self.scale_px
        u = target.copy()
        for _ in range(self.iterations):
            x, y = u[..., 0], u[..., 1]
            r2 = x * x + y * y
            radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2
            dx = 2 * self.p1 * x * y + self.p2 * (r2 + 2 * x * x)
            dy = self.p1 * (r2 + 2 * y * y) + 2 * self.p2 * x * y
            u = np.stack([(target[..., 0] - dx) / radial, (target[..., 1] - dy) / radial], axis=-1)
        out = self.centre_px + self.scale_px * u
        outside = np.hypot(*np.moveaxis(points - self.centre_px, -1, 0)) > self.support_radius_px
        out[outside] = np.nan
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": MODEL_SCHEMA,
            "model": "radial",
            "image_size_px": list(self.image_size_px),
            "centre_px": [float(v) for v in self.centre_px],
            "scale_px": float(self.scale_px),
            "k1": float(self.k1),
            "k2": float(self.k2),
            "p1": float(self.p1),
            "p2": float(self.p2),
            "support_radius_px": float(self.support_radius_px),
            "iterations": int(self.iterations),
            "info": self.info,
        }

    @classmethod
    def from_dict(
        cls, values: dict[str, Any], *, source: str = "undistortion model"
    ) -> RadialUndistortionModel:
        if values.get("schema") != MODEL_SCHEMA:
            raise DataError(
                source,
                f"must be {MODEL_SCHEMA!r}, got {values.get('schema')!r}",
                where="key 'schema'",
            )
        size = values.get("image_size_px")
        if not (
            isinstance(size, list)
            and len(size) == 2
            and all(isinstance(v, int) and v > 0 for v in size)
        ):
            raise DataError(
                source, "must be [width, height], positive integers", where="key 'image_size_px'"
            )
        numbers = {}
        for key in ("scale_px", "k1", "k2", "p1", "p2", "support_radius_px"):
            value = values.get(key)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not np.isfinite(value)
            ):
                raise DataError(
                    source, f"must be a finite number, got {value!r}", where=f"key '{key}'"
                )
            numbers[key] = float(value)
        centre = values.get("centre_px")
        if not (
            isinstance(centre, list)
            and len(centre) == 2
            and all(isinstance(v, (int, float)) for v in centre)
        ):
            raise DataError(source, "must be [x, y]", where="key 'centre_px'")
        iterations = values.get("iterations", 20)
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
            raise DataError(source, "must be a positive integer", where="key 'iterations'")
        return cls(
            image_size_px=(size[0], size[1]),
            centre_px=np.array(centre, dtype=float),
            iterations=iterations,
            info=dict(values.get("info") or {}),
            **numbers,
        )


def fit_radial_model(
    match: GridMatch, *, image_size_px: tuple[int, int], spacing_px: float | None = None
) -> RadialUndistortionModel:
    """Fit :class:`RadialUndistortionModel` and the ideal grid jointly to matched grid dots.

    Unknowns: the ideal grid's origin, rotation and (unless ``spacing_px`` is given) spacing, the
    distortion centre and ``k1, k2, p1, p2``; ``scipy.optimize.least_squares`` on the distance
    between the distorted ideal grid and the detected dots. The distortion is the identity to first
    order at its centre, which fixes the grid's scale.

    Parameters
    ----------
    match : GridMatch
        From :func:`match_grid` (its ``ideal`` grid is the starting guess).
    image_size_px : (int, int)
    spacing_px : float, optional
        Known ideal spacing.

    Returns
    -------
    RadialUndistortionModel
    """
    from scipy.optimize import least_squares

    indices = lattice_positions(match.indices, match.lattice_deg)
    detected = match.distorted
    scale = float(np.hypot(*(detected - match.origin_px).T).max())
    fixed_spacing = spacing_px is not None

    def unpack(theta):
        ox, oy, angle = theta[:3]
        spacing = spacing_px if fixed_spacing else match.spacing_px * np.exp(theta[3])
        rest = theta[3:] if fixed_spacing else theta[4:]
        return np.array([ox, oy]), angle, spacing, rest[:2], rest[2:]

    def model_of(theta):
        origin, angle, spacing, centre, coefficients = unpack(theta)
        rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        ideal = origin + spacing * indices @ rotation.T
        radial = RadialUndistortionModel(
            image_size_px, centre, scale, *coefficients, support_radius_px=np.inf
        )
        return ideal, radial

    def residual(theta):
        ideal, radial = model_of(theta)
        return (radial.distort(ideal) - detected).ravel()

    start = (
        [*match.origin_px, match.angle_rad]
        + ([] if fixed_spacing else [0.0])
        + [*match.origin_px, 0, 0, 0, 0]
    )
    # Bounds keep the centre in the image and the decentering terms small: a centre far outside the
    # field, traded against p1, p2 and the grid's scale, is a near-degenerate direction of this model.
    width, height = image_size_px
    inf = np.inf
    lower = (
        [-inf, -inf, -inf]
        + ([] if fixed_spacing else [-0.2])
        + [0.0, 0.0, -inf, -inf, -0.05, -0.05]
    )
    upper = (
        [inf, inf, inf]
        + ([] if fixed_spacing else [0.2])
        + [width - 1.0, height - 1.0, inf, inf, 0.05, 0.05]
    )
    solution = least_squares(
        residual,
        np.array(start, dtype=float),
        method="trf",
        bounds=(lower, upper),
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
    )
    ideal, radial = model_of(solution.x)
    error = np.hypot(*(radial.undistort(detected) - ideal).T)
    radial.support_radius_px = float(np.hypot(*(detected - radial.centre_px).T).max())
    _, angle, spacing, _, _ = unpack(solution.x)
    radial.info = {
        "n_dots_matched": len(detected),
        "spacing_px": float(spacing),
        "angle_deg": float(np.degrees(angle)),
        "origin_px": unpack(solution.x)[0].tolist(),
        "lattice_deg": match.lattice_deg,
        "fit_rms_px": float(np.sqrt(np.mean(error**2))),
        "fit_max_px": float(error.max()),
        "max_displacement_px": float(np.hypot(*(detected - ideal).T).max()),
        "optimizer_status": int(solution.status),
        "optimizer_message": str(solution.message),
    }
    return radial
