"""The local weighted-mean (LWM) mapping of XMALab (Goshtasby 1988): a smooth map fitted to control points.

For every control point ``i`` a quadratic ``f_i(x, y) = a0 + a1 x + a2 y + a3 x y + a4 x² + a5 y²``
is fitted (least squares) to its ``n_neighbours`` nearest control points (itself included); its
radius of influence ``r_i`` is the distance to the farthest of those neighbours; a point ``p`` maps
to ``Σ w_i f_i(p) / Σ w_i`` with ``w_i = 1 − 3 R² + 2 R³``, ``R = |p − c_i| / r_i``, over the
control points with ``R < 1``. A point that no control point covers maps to NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.errors import DataError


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
        # SciPy submodules load only when this is called
        from scipy.spatial import cKDTree

        # each query point's sums run over the control points in their order (the balls
        # concatenated), whatever the order within a ball: the balls need no sorting
        balls = cKDTree(query).query_ball_point(
            self.control_points, self.radii, return_sorted=False
        )
        counts = np.fromiter((len(b) for b in balls), dtype=np.int64, count=len(balls))
        result = np.full((len(query), 2), np.nan)
        if counts.sum() == 0:
            return result
        q = np.concatenate([np.asarray(b, dtype=np.int64) for b in balls if b])
        i = np.repeat(np.arange(len(balls)), counts)
        # one contiguous row per quantity of the control points: gathered by i one at a time
        centre_x, centre_y, radius, *coefficients = np.ascontiguousarray(
            np.column_stack([self.control_points, self.radii, self.coef_x, self.coef_y]).T
        )
        dx = query[:, 0][q] - centre_x[i]
        dy = query[:, 1][q] - centre_y[i]
        ratio = np.minimum(np.hypot(dx, dy) / radius[i], 1.0)
        weight = 1.0 - 3.0 * ratio**2 + 2.0 * ratio**3
        dxy, dxx, dyy = dx * dy, dx * dx, dy * dy

        def quadratic(c: list[np.ndarray]) -> np.ndarray:
            return (
                c[0][i]
                + c[1][i] * dx
                + c[2][i] * dy
                + c[3][i] * dxy
                + c[4][i] * dxx
                + c[5][i] * dyy
            )

        fx = quadratic(coefficients[:6])
        fy = quadratic(coefficients[6:])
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
        """The fitted map as a JSON-ready dict (:meth:`from_dict` reads it back)."""
        return {
            "control_points": self.control_points.tolist(),
            "coef_x": self.coef_x.tolist(),
            "coef_y": self.coef_y.tolist(),
            "radii": self.radii.tolist(),
        }

    @classmethod
    def from_dict(cls, values: dict[str, Any], *, source: str, key: str) -> LocalWeightedMeanMap:
        """The map saved by :meth:`to_dict`; a missing or malformed entry is a :class:`~pipeline.errors.DataError` naming ``source`` and ``key``."""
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
    # SciPy submodules load only when this is called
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
