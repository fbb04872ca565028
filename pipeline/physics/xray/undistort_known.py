"""Known camera distortion, given as coefficients instead of fitted to a grid image.

A lab whose cameras were calibrated elsewhere (OpenCV's ``calibrateCamera``, a vendor's
report) writes the coefficients in its description (``kinematics.undistortion.cameras``):

* :class:`OpenCVDistortion`: OpenCV's camera matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``
  and ``k1, k2, p1, p2, k3``; undistorted with :func:`cv2.undistortPoints` (iterated to 1e-12) back into
  pixels of the same camera matrix.
* :class:`RadialDistortion`: a radial model about ``centre_px`` normalised by ``radius_px``,
  ``distorted = c + (u − c)(1 + k1 r² + k2 r⁴ + …)``, ``r = |u − c| / radius_px``; undistorted
  by Newton's method on the radius (exact to 1e-12 px).

Both map ideal → distorted canonical pixels (0-based, y down), OpenCV's convention, and
both undistort points anywhere in the image (no support radius: the coefficients are the
calibration, there is no grid to leave).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Iterations and tolerance of the inversions: far below a digitizing error.
UNDISTORT_ITERATIONS = 100
UNDISTORT_TOLERANCE = 1e-12


@dataclass
class OpenCVDistortion:
    """OpenCV's pinhole distortion: camera matrix and ``(k1, k2, p1, p2, k3)``.

    Attributes
    ----------
    camera_matrix : ndarray, shape (3, 3)
    coefficients : ndarray, shape (5,)
        ``k1, k2, p1, p2, k3``.
    image_size_px : (int, int)
        Width, height.
    """

    camera_matrix: np.ndarray
    coefficients: np.ndarray
    image_size_px: tuple[int, int]
    info: dict[str, Any] = field(default_factory=dict)
    model: str = "opencv"

    def distort(self, points: np.ndarray) -> np.ndarray:
        """Ideal → distorted pixels, shape (..., 2) (OpenCV's forward model)."""
        points = np.asarray(points, dtype=float)
        (fx, _, cx), (_, fy, cy), _ = self.camera_matrix
        k1, k2, p1, p2, k3 = self.coefficients
        x = (points[..., 0] - cx) / fx
        y = (points[..., 1] - cy) / fy
        r2 = x * x + y * y
        radial = 1.0 + k1 * r2 + k2 * r2**2 + k3 * r2**3
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd * fx + cx, yd * fy + cy], axis=-1)

    def undistort(self, points: np.ndarray) -> np.ndarray:
        """Distorted → ideal pixels, shape (..., 2); NaN stays NaN."""
        import cv2  # deferred: OpenCV is loaded only by trials that need it

        points = np.asarray(points, dtype=float)
        flat = points.reshape(-1, 2)
        out = np.full(flat.shape, np.nan)
        finite = np.isfinite(flat).all(axis=1)
        if finite.any():
            criteria = (
                cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
                UNDISTORT_ITERATIONS,
                UNDISTORT_TOLERANCE,
            )
            ideal = cv2.undistortPoints(
                flat[finite].reshape(-1, 1, 2),
                self.camera_matrix,
                self.coefficients,
                R=None,
                P=self.camera_matrix,
                criteria=criteria,
            )
            out[finite] = ideal.reshape(-1, 2)
        return out.reshape(points.shape)

    def to_dict(self) -> dict[str, Any]:
        """The model as given (for the provenance)."""
        k1, k2, p1, p2, k3 = (float(v) for v in self.coefficients)
        return {
            "model": self.model,
            "camera_matrix": self.camera_matrix.tolist(),
            "k1": k1, "k2": k2, "p1": p1, "p2": p2, "k3": k3,
            "image_size_px": list(self.image_size_px),
            "info": dict(self.info),
        }  # fmt: skip


@dataclass
class RadialDistortion:
    """Radial distortion about a centre, normalised by a radius: ``c + (u − c)(1 + Σ kⱼ r²ʲ)``.

    Attributes
    ----------
    centre_px : ndarray, shape (2,)
    radius_px : float
        Normalisation radius (px): ``r = |u − c| / radius_px``.
    k : ndarray, shape (m,)
        ``k1, k2, …`` (dimensionless).
    image_size_px : (int, int)

    Examples
    --------
    >>> model = RadialDistortion(np.array([100.0, 100.0]), 10.0, np.array([0.1]), (200, 200))
    >>> model.distort(np.array([[110.0, 100.0]])).tolist()
    [[111.0, 100.0]]
    >>> model.undistort(np.array([[111.0, 100.0]])).round(9).tolist()
    [[110.0, 100.0]]
    """

    centre_px: np.ndarray
    radius_px: float
    k: np.ndarray
    image_size_px: tuple[int, int]
    info: dict[str, Any] = field(default_factory=dict)
    model: str = "radial_known"

    def _factor(self, r: np.ndarray) -> np.ndarray:
        return 1.0 + sum(kj * r ** (2 * j + 2) for j, kj in enumerate(self.k))

    def distort(self, points: np.ndarray) -> np.ndarray:
        """Ideal → distorted pixels, shape (..., 2)."""
        offset = np.asarray(points, dtype=float) - self.centre_px
        r = np.hypot(offset[..., 0], offset[..., 1]) / self.radius_px
        return self.centre_px + offset * self._factor(r)[..., None]

    def undistort(self, points: np.ndarray) -> np.ndarray:
        """Distorted → ideal pixels, shape (..., 2), by Newton's method on the radius."""
        offset = np.asarray(points, dtype=float) - self.centre_px
        target = np.hypot(offset[..., 0], offset[..., 1]) / self.radius_px
        r = target.copy()
        for _ in range(UNDISTORT_ITERATIONS):
            value = r * self._factor(r) - target
            slope = 1.0 + sum((2 * j + 3) * kj * r ** (2 * j + 2) for j, kj in enumerate(self.k))
            step = value / slope
            r = r - step
            if np.nanmax(np.abs(step), initial=0.0) * self.radius_px < UNDISTORT_TOLERANCE:
                break
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(target > 0, r / target, 1.0)
        return self.centre_px + offset * scale[..., None]

    def to_dict(self) -> dict[str, Any]:
        """The model as given (for the provenance)."""
        return {
            "model": self.model,
            "centre_px": self.centre_px.tolist(),
            "radius_px": float(self.radius_px),
            "k": self.k.tolist(),
            "image_size_px": list(self.image_size_px),
            "info": dict(self.info),
        }


def known_distortion(
    camera: dict[str, Any], *, image_size_px: tuple[int, int]
) -> OpenCVDistortion | RadialDistortion:
    """The model of one ``kinematics.undistortion.cameras`` entry (schema-checked).

    Examples
    --------
    >>> known_distortion({"centre_px": [0, 0], "radius_px": 1, "k": [0.0]}, image_size_px=(2, 2)).model
    'radial_known'
    """
    size = (int(image_size_px[0]), int(image_size_px[1]))
    if "camera_matrix" in camera:
        coefficients = np.array([float(camera.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3")])
        return OpenCVDistortion(
            np.asarray(camera["camera_matrix"], dtype=float), coefficients, size
        )
    return RadialDistortion(
        np.asarray(camera["centre_px"], dtype=float),
        float(camera["radius_px"]),
        np.asarray(camera["k"], dtype=float),
        size,
    )
