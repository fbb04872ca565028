"""Image-intensifier distortion as an OpenCV-style radial-tangential model, fitted to a matched grid.

An alternative to the local weighted mean (:mod:`pipeline.physics.xray.undistort_grid`) for
intensifiers whose distortion is close to radial: few parameters, smooth beyond the grid's dots
up to its support radius. Pixels are canonical (0-based, y down).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.physics.xray.grid_detect import GridMatch, lattice_positions
from pipeline.physics.xray.undistort_grid import MODEL_SCHEMA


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
    # SciPy submodules load only when this is called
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
