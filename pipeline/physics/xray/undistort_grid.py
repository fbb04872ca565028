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

Pixel coordinates here are canonical (0-based, y down; :data:`pipeline.physics.xray.dlt.CANONICAL`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.physics.xray.lwm import LocalWeightedMeanMap

MODEL_SCHEMA = "groundrun.undistortion/1"

# Lookup tables by model content, so that a model reused from its JSON file for trial after trial
# (``undistortion.model_file``) is tabulated once per process. Small and bounded.
_TABLES: dict[str, tuple] = {}
_MAX_TABLES = 8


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
        # SciPy submodules load only when this is called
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
