"""Direct linear transformation (DLT): camera models, pixel conventions and 3-D reconstruction.

The paper's kinematics come from two x-ray views, latero-lateral and dorso-ventral, at 1 kHz
(Andrada et al. 2013, section 2.1.2); a landmark digitized in both views is reconstructed in 3-D
and then taken into the sagittal (x-y) plane of the lab frame (section 2.1.4 uses sagittal-plane
angles).

Camera model
    11 DLT coefficients L1..L11 (L12 = 1) map object space (X, Y, Z) to pixels::

        u = (L1 X + L2 Y + L3 Z + L4) / (L9 X + L10 Y + L11 Z + 1)
        v = (L5 X + L6 Y + L7 Z + L8) / (L9 X + L10 Y + L11 Z + 1)

    i.e. the 3 × 4 projection matrix ``P = [[L1..L4], [L5..L8], [L9, L10, L11, 1]]``.

Pixel conventions
    ``PixelConvention(origin, y_axis)``; the *canonical* convention here is OpenCV's and XMALab's
    internal one: 0-based, y down, the centre of the top-left pixel at (0, 0). For an image of height
    ``H`` the transformation from canonical (x0, y0) is::

        origin o, y down:  x = x0 + o,  y = y0 + o
        origin o, y up:    x = x0 + o,  y = (H - 1 - y0) + o

    so for 1-based pixels ``y_up = H + 1 - y_down`` and for 0-based ``y_up = H - 1 - y_down``
    (XMALab's ``save2dPoints``: ``y = H - y - 1``, then ``+ 1`` for 1-based). XMALab's and DLTdv's DLT
    coefficients expect 1-based, y-up, undistorted pixels (:data:`DLT_CONVENTION`). An XMALab MayaCam
    2.0 calibration (``K``, ``R``, ``t``) projects to canonical pixels: ``x0 ~ K (R X + t)``.

Reconstruction
    Least squares on the four (two cameras) linear DLT equations per point; one degree of freedom is
    left for two cameras. Two residuals are kept per point: the DLTdv-style RMS of the equations
    (``rms_px``, about pixels) and ``residual``, in object-space units: with ``d_c`` the distance of
    the reconstructed point from camera ``c``'s ray through the observed pixel,
    ``residual = sqrt(2 Σ d_c² / (2 n − 3))``, which for two cameras equals the gap between the two
    rays when the point sits midway between them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from pipeline.errors import DataError
from pipeline.io.mayacam import MayaCamCalibration


@dataclass(frozen=True)
class PixelConvention:
    """Where pixel coordinates start and which way y points.

    Parameters
    ----------
    origin : {0, 1}
        Coordinate of the centre of the first pixel.
    y_axis : {"down", "up"}
        Direction of increasing y in the image.
    """

    origin: int = 0
    y_axis: str = "down"

    def __post_init__(self) -> None:
        if self.origin not in (0, 1):
            raise ValueError(f"pixel origin must be 0 or 1, got {self.origin!r}")
        if self.y_axis not in ("down", "up"):
            raise ValueError(f"y_axis must be 'down' or 'up', got {self.y_axis!r}")


#: OpenCV / XMALab internal pixels: 0-based, y down (the undistortion works in these).
CANONICAL = PixelConvention(0, "down")
#: What XMALab's and DLTdv's DLT coefficients expect: 1-based, y up.
DLT_CONVENTION = PixelConvention(1, "up")


def convention_matrix(
    convention: PixelConvention, *, image_height: float | None = None
) -> np.ndarray:
    """Homogeneous 3 × 3 matrix taking canonical pixels to ``convention``.

    Parameters
    ----------
    convention : PixelConvention
    image_height : float, optional
        Image height ``H`` in pixels; required when ``convention.y_axis == "up"``.

    Returns
    -------
    ndarray, shape (3, 3)

    Examples
    --------
    >>> convention_matrix(DLT_CONVENTION, image_height=100) @ [0.0, 0.0, 1.0]
    array([  1., 100.,   1.])
    """
    o = float(convention.origin)
    if convention.y_axis == "down":
        return np.array([[1.0, 0.0, o], [0.0, 1.0, o], [0.0, 0.0, 1.0]])
    if image_height is None:
        raise ValueError("a y-up pixel convention needs the image height")
    return np.array([[1.0, 0.0, o], [0.0, -1.0, image_height - 1.0 + o], [0.0, 0.0, 1.0]])


def convert_pixels(
    xy: np.ndarray,
    *,
    source: PixelConvention,
    target: PixelConvention,
    image_height: float | None = None,
) -> np.ndarray:
    """Re-express pixel coordinates from one convention in another.

    Parameters
    ----------
    xy : array_like, shape (..., 2)
        Pixel coordinates in ``source`` (NaN stays NaN).
    source, target : PixelConvention
    image_height : float, optional
        Image height in pixels; needed when either convention has y up.

    Returns
    -------
    ndarray, shape (..., 2)

    Examples
    --------
    >>> convert_pixels([[0.0, 0.0]], source=CANONICAL, target=DLT_CONVENTION, image_height=480)
    array([[  1., 480.]])
    >>> convert_pixels([[1.0, 480.0]], source=DLT_CONVENTION, target=CANONICAL, image_height=480)
    array([[0., 0.]])
    """
    xy = np.asarray(xy, dtype=float)
    if source == target:
        return xy.copy()
    height = image_height
    to_canonical = np.linalg.inv(convention_matrix(source, image_height=height))
    transform = convention_matrix(target, image_height=height) @ to_canonical
    out = np.empty_like(xy)
    out[..., 0] = transform[0, 0] * xy[..., 0] + transform[0, 1] * xy[..., 1] + transform[0, 2]
    out[..., 1] = transform[1, 0] * xy[..., 0] + transform[1, 1] * xy[..., 1] + transform[1, 2]
    return out


def projection_from_dlt(coefficients: np.ndarray) -> np.ndarray:
    """3 × 4 projection matrix (or matrices) from 11 DLT coefficients.

    Parameters
    ----------
    coefficients : array_like, shape (..., 11)

    Returns
    -------
    ndarray, shape (..., 3, 4)
        ``[[L1, L2, L3, L4], [L5, L6, L7, L8], [L9, L10, L11, 1]]``.
    """
    coefficients = np.asarray(coefficients, dtype=float)
    if coefficients.shape[-1] != 11:
        raise ValueError(f"DLT coefficients must have 11 entries, got shape {coefficients.shape}")
    ones = np.ones((*coefficients.shape[:-1], 1))
    return np.concatenate([coefficients, ones], axis=-1).reshape((*coefficients.shape[:-1], 3, 4))


def dlt_from_projection(projection: np.ndarray) -> np.ndarray:
    """11 DLT coefficients from a 3 × 4 projection matrix, normalized so that ``P[2, 3] = 1``.

    Raises
    ------
    ValueError
        If ``P[2, 3]`` is zero: the object-space origin lies in the camera's focal plane and the
        11-coefficient DLT cannot represent the camera (shift the object-space origin).
    """
    projection = np.asarray(projection, dtype=float)
    scale = projection[..., 2, 3]
    if np.any(np.abs(scale) < 1e-12 * np.abs(projection).max(axis=(-2, -1))):
        raise ValueError("P[2, 3] is zero: the object-space origin is in the camera's focal plane")
    normalized = projection / scale[..., None, None]
    return normalized.reshape((*projection.shape[:-2], 12))[..., :11].copy()


def projection_from_mayacam(
    camera_matrix: np.ndarray,
    rotation: np.ndarray,
    translation: np.ndarray,
    *,
    image_height: float | None = None,
    convention: PixelConvention = DLT_CONVENTION,
) -> np.ndarray:
    """Projection matrix of an XMALab MayaCam 2.0 camera, for pixels in ``convention``.

    Parameters
    ----------
    camera_matrix : array_like, shape (3, 3)
        Intrinsics ``K`` (px) for canonical (0-based, y-down) pixels.
    rotation : array_like, shape (3, 3)
        World-to-camera rotation ``R``.
    translation : array_like, shape (3,)
        World-to-camera translation ``t`` (object-space unit, mm for XMALab).
    image_height : float, optional
        Needed when ``convention`` has y up.
    convention : PixelConvention
        Pixel convention of the result (default: the DLT's 1-based, y-up).

    Returns
    -------
    ndarray, shape (3, 4)
        ``T K [R | t]`` with ``T`` from :func:`convention_matrix`.
    """
    extrinsic = np.hstack(
        [np.asarray(rotation, float), np.asarray(translation, float).reshape(3, 1)]
    )
    return (
        convention_matrix(convention, image_height=image_height)
        @ np.asarray(camera_matrix, float)
        @ extrinsic
    )


def mayacam_from_projection(
    projection: np.ndarray,
    *,
    image_height: float | None = None,
    convention: PixelConvention = DLT_CONVENTION,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decompose a projection matrix into MayaCam 2.0 ``K``, ``R``, ``t`` (canonical pixels).

    The inverse of :func:`projection_from_mayacam`: the pixel convention is undone, then the left
    3 × 3 block is RQ-decomposed into an upper-triangular ``K`` with positive diagonal and
    ``K[2, 2] = 1``, and a proper rotation ``R`` (det +1). ``K`` may have a small skew ``K[0, 1]`` if
    the projection is not exactly a pinhole camera (a free DLT has 11 parameters, a zero-skew pinhole 10).

    Parameters
    ----------
    projection : array_like, shape (3, 4)
    image_height : float, optional
        Needed when ``convention`` has y up.
    convention : PixelConvention
        Pixel convention ``projection`` maps to.

    Returns
    -------
    camera_matrix : ndarray, shape (3, 3)
    rotation : ndarray, shape (3, 3)
    translation : ndarray, shape (3,)
    """
    canonical = np.linalg.solve(
        convention_matrix(convention, image_height=image_height), np.asarray(projection, float)
    )
    if np.linalg.det(canonical[:, :3]) < 0:
        canonical = (
            -canonical
        )  # P is defined up to scale, sign included: pick the one with det(R) = +1
    upper, rotation = scipy.linalg.rq(canonical[:, :3])
    signs = np.diag(np.sign(np.diag(upper)))
    upper = upper @ signs
    rotation = signs @ rotation
    translation = np.linalg.solve(upper, canonical[:, 3])
    return upper / upper[2, 2], rotation, translation


def project(coefficients: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Project object-space points through one camera's DLT.

    Parameters
    ----------
    coefficients : array_like, shape (11,)
        DLT coefficients.
    points : array_like, shape (..., 3)
        Object-space coordinates (unit of the calibration).

    Returns
    -------
    ndarray, shape (..., 2)
        Pixel coordinates in the DLT's convention.

    Examples
    --------
    >>> L = np.array([1.0, 0, 0, 5, 0, 1.0, 0, 7, 0, 0, 0])
    >>> project(L, [[1.0, 2.0, 3.0]])
    array([[6., 9.]])
    """
    P = projection_from_dlt(coefficients)
    points = np.asarray(points, dtype=float)
    homogeneous = points @ P[:, :3].T + P[:, 3]
    return homogeneous[..., :2] / homogeneous[..., 2:3]


@dataclass
class Reconstruction:
    """Result of :func:`reconstruct_points`.

    Attributes
    ----------
    xyz : ndarray, shape (n_points, 3)
        Object-space coordinates (calibration unit); NaN where fewer than two cameras saw the point.
    residual : ndarray, shape (n_points,)
        Ray residual in object-space units (see the module docstring); NaN where not reconstructed.
    rms_px : ndarray, shape (n_points,)
        DLTdv-style RMS residual of the DLT equations (about pixels).
    n_cameras : ndarray of int, shape (n_points,)
        Cameras used for each point.
    """

    xyz: np.ndarray
    residual: np.ndarray
    rms_px: np.ndarray
    n_cameras: np.ndarray


def reconstruct_points(pixels: np.ndarray, coefficients: np.ndarray) -> Reconstruction:
    """Least-squares DLT reconstruction of points seen by two or more cameras.

    Parameters
    ----------
    pixels : array_like, shape (n_cameras, n_points, 2)
        Undistorted pixel coordinates in the DLT's convention (1-based, y up for XMALab/DLTdv); NaN
        where a camera did not see the point.
    coefficients : array_like, shape (n_cameras, 11)
        DLT coefficients of each camera.

    Returns
    -------
    Reconstruction
        Points seen by fewer than two cameras are NaN.

    Examples
    --------
    >>> cam1 = np.array([100.0, 0, 0, 50, 0, 100, 0, 60, 0, 0, 0.001])  # looks along +z
    >>> cam2 = np.array([0.0, 0, 100, 40, 0, 100, 0, 60, 0.001, 0, 0])  # looks along +x
    >>> xyz = np.array([[0.1, 0.2, 0.3]])
    >>> uv = np.stack([project(cam1, xyz), project(cam2, xyz)])
    >>> result = reconstruct_points(uv, np.stack([cam1, cam2]))
    >>> np.allclose(result.xyz, xyz), bool(result.residual[0] < 1e-9)
    (True, True)
    """
    pixels = np.asarray(pixels, dtype=float)
    coefficients = np.asarray(coefficients, dtype=float)
    n_cameras, _n_points = pixels.shape[:2]
    if coefficients.shape != (n_cameras, 11):
        raise ValueError(f"need coefficients of shape ({n_cameras}, 11), got {coefficients.shape}")
    seen = np.isfinite(pixels).all(axis=-1)  # (n_cameras, n_points)
    used = seen.sum(axis=0)
    # Rows of the linear system, one pair per camera: a · X = b, written out per component so
    # that 10^5 points cost a few array operations per camera.
    rows = []
    for c in range(n_cameras):
        L = coefficients[c]
        u = np.where(seen[c], pixels[c, :, 0], 0.0)
        v = np.where(seen[c], pixels[c, :, 1], 0.0)
        weight = seen[c].astype(float)
        a_u = [(L[0] - u * L[8]) * weight, (L[1] - u * L[9]) * weight, (L[2] - u * L[10]) * weight]
        a_v = [(L[4] - v * L[8]) * weight, (L[5] - v * L[9]) * weight, (L[6] - v * L[10]) * weight]
        rows.append((a_u, (u - L[3]) * weight))
        rows.append((a_v, (v - L[7]) * weight))

    def total(i: int, j: int) -> np.ndarray:
        return sum(a[i] * a[j] for a, _ in rows)

    n00, n01, n02, n11, n12, n22 = (
        total(0, 0),
        total(0, 1),
        total(0, 2),
        total(1, 1),
        total(1, 2),
        total(2, 2),
    )
    rhs = [sum(a[i] * b for a, b in rows) for i in range(3)]
    # Cramer's rule on the symmetric 3 x 3 normal equations.
    c00 = n11 * n22 - n12 * n12
    c01 = n02 * n12 - n01 * n22
    c02 = n01 * n12 - n02 * n11
    c11 = n00 * n22 - n02 * n02
    c12 = n01 * n02 - n00 * n12
    c22 = n00 * n11 - n01 * n01
    determinant = n00 * c00 + n01 * c01 + n02 * c02
    scale = np.maximum(np.abs(n00 * n11 * n22), np.finfo(float).tiny)
    ok = (used >= 2) & (np.abs(determinant) > 1e-12 * scale)
    with np.errstate(invalid="ignore", divide="ignore"):
        inverse_det = np.where(ok, 1.0 / np.where(ok, determinant, 1.0), np.nan)
    x = (c00 * rhs[0] + c01 * rhs[1] + c02 * rhs[2]) * inverse_det
    y = (c01 * rhs[0] + c11 * rhs[1] + c12 * rhs[2]) * inverse_det
    z = (c02 * rhs[0] + c12 * rhs[1] + c22 * rhs[2]) * inverse_det
    xyz = np.stack([x, y, z], axis=1)
    safe = np.where(ok[:, None], xyz, 0.0)
    sum_sq = sum(
        (a[0] * safe[:, 0] + a[1] * safe[:, 1] + a[2] * safe[:, 2] - b) ** 2 for a, b in rows
    )
    ray_sq = _ray_distance_squared(pixels, coefficients, safe, seen)
    dof = np.where(ok, 2 * used - 3, 1)
    rms_px = np.where(ok, np.sqrt(sum_sq / dof), np.nan)
    residual = np.where(ok, np.sqrt(2.0 * ray_sq / dof), np.nan)
    return Reconstruction(xyz=xyz, residual=residual, rms_px=rms_px, n_cameras=used)


def _ray_distance_squared(
    pixels: np.ndarray, coefficients: np.ndarray, xyz: np.ndarray, seen: np.ndarray
) -> np.ndarray:
    """Sum over cameras of the squared distance of each point from the camera's ray through its pixel, (n_points,)."""
    total = np.zeros(xyz.shape[0])
    for c, L in enumerate(coefficients):
        P = projection_from_dlt(L)
        M_inv = np.linalg.inv(P[:, :3])
        centre = -M_inv @ P[:, 3]
        u = np.where(seen[c], pixels[c, :, 0], 0.0)
        v = np.where(seen[c], pixels[c, :, 1], 0.0)
        direction = [M_inv[i, 0] * u + M_inv[i, 1] * v + M_inv[i, 2] for i in range(3)]
        norm = np.sqrt(direction[0] ** 2 + direction[1] ** 2 + direction[2] ** 2)
        d = [component / norm for component in direction]
        o = [xyz[:, i] - centre[i] for i in range(3)]
        # |o x d|² for unit d: no cancellation, unlike |o|² - (o·d)²
        cross_sq = (
            (o[1] * d[2] - o[2] * d[1]) ** 2
            + (o[2] * d[0] - o[0] * d[2]) ** 2
            + (o[0] * d[1] - o[1] * d[0]) ** 2
        )
        total += np.where(seen[c], cross_sq, 0.0)
    return total


def to_lab_frame(
    points: np.ndarray,
    *,
    unit_to_m: float,
    rotation: np.ndarray | None = None,
    origin_m: np.ndarray | None = None,
    source: str = "trial.json",
    where: str = "key 'kinematics.lab_frame'",
    tolerance: float = 1e-6,
) -> np.ndarray:
    """Object-space (calibration) coordinates to lab-frame metres: ``p_lab = R (s p) + o``.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Coordinates in the calibration's unit.
    unit_to_m : float
        Metres per calibration unit (1e-3 for mm).
    rotation : array_like, shape (3, 3), optional
        DLT space → lab rotation (default identity); must be orthonormal with det +1.
    origin_m : array_like, shape (3,), optional
        Lab position (m) of the DLT-space origin (default 0).
    source, where : str
        Named in the error if ``rotation`` is not a proper rotation.
    tolerance : float
        Allowed ``max |R Rᵀ − I|``.

    Returns
    -------
    ndarray, shape (..., 3)
        Lab-frame coordinates in metres.
    """
    R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    o = np.zeros(3) if origin_m is None else np.asarray(origin_m, dtype=float)
    if R.shape != (3, 3) or o.shape != (3,):
        raise DataError(source, "rotation must be 3 x 3 and origin_m 3 numbers", where=where)
    if np.abs(R @ R.T - np.eye(3)).max() > tolerance or np.linalg.det(R) < 0:
        raise DataError(
            source, "rotation is not a proper rotation matrix (orthonormal, det +1)", where=where
        )
    return (np.asarray(points, dtype=float) * unit_to_m) @ R.T + o


def sagittal_plane(points_lab: np.ndarray) -> np.ndarray:
    """The sagittal-plane (x forward, y up) coordinates of lab-frame points (section 2.1.4).

    Parameters
    ----------
    points_lab : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 2)
    """
    return np.asarray(points_lab, dtype=float)[..., :2].copy()


def dlt_from_mayacam(calibration, *, convention: PixelConvention = DLT_CONVENTION) -> np.ndarray:
    """11 DLT coefficients of a :class:`~pipeline.io.mayacam.MayaCamCalibration`.

    Parameters
    ----------
    calibration : MayaCamCalibration
    convention : PixelConvention
        Pixels the coefficients are for (default XMALab's DLT: 1-based, y up).

    Returns
    -------
    ndarray, shape (11,)
    """
    projection = projection_from_mayacam(
        calibration.camera_matrix,
        calibration.rotation,
        calibration.translation,
        image_height=calibration.image_size_px[1],
        convention=convention,
    )
    return dlt_from_projection(projection)


def mayacam_from_dlt(
    coefficients: np.ndarray,
    *,
    image_size_px: tuple[int, int],
    convention: PixelConvention = DLT_CONVENTION,
):
    """A MayaCam 2.0 calibration from 11 DLT coefficients (see :func:`mayacam_from_projection`).

    Parameters
    ----------
    coefficients : array_like, shape (11,)
    image_size_px : (int, int)
        (width, height) of the camera's images.
    convention : PixelConvention
        Pixels the coefficients are for.

    Returns
    -------
    MayaCamCalibration
    """
    K, R, t = mayacam_from_projection(
        projection_from_dlt(coefficients), image_height=image_size_px[1], convention=convention
    )
    return MayaCamCalibration(
        image_size_px=tuple(int(v) for v in image_size_px),
        camera_matrix=K,
        rotation=R,
        translation=t,
    )
