"""Two known x-ray cameras, image-intensifier distortion and calibration-grid images.

The paper's kinematics come from a latero-lateral and a dorso-ventral x-ray view at 1 kHz
(section 2.1.2) with a 38 × 38 cm field (section 3.1). The synthetic cameras are pinhole
cameras 1 m from the track centre, 1024 × 1024 px, 0.62 mm per pixel at the object plane,
so that the circular field (radius 0.48 × 1024 px, as
:func:`pipeline.physics.xray.grid_image.render_grid_image` draws it) spans about 61 cm:
widened from the paper's 38 cm so that every landmark stays in view over the whole
recording. The image intensifier adds a radial pincushion distortion about the image
centre (8 px at the field's edge); a calibration-grid image of that distortion is drawn
with the kinematics engineer's renderer (bright holes every 40 px, the grid origin on the
image centre), which :func:`pipeline.physics.xray.undistort.fit_undistortion` reads.

Object space (the DLT's) is the lab frame in millimetres: x travel, y up, z to the bird's
right. Points are written as an XMALab export would hold them: canonical pixels (0-based,
y down), distorted; the DLT coefficients are for 1-based, y-up, undistorted pixels
(docs/contracts.md, :mod:`pipeline.physics.xray.dlt`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.physics.xray.dlt import DLT_CONVENTION, convention_matrix, dlt_from_projection
from pipeline.physics.xray.grid_image import ideal_grid_points, radial_distort, render_grid_image

IMAGE_SIZE_PX = (1024, 1024)
#: Distance of each camera's centre from the track centre (mm) and focal length (px).
CAMERA_DISTANCE_MM = 1000.0
FOCAL_PX = CAMERA_DISTANCE_MM / 0.62
#: Radial distortion coefficients (px⁻²) of the two intensifiers about the image centre:
#: 8 px (camera 1) and 6 px (camera 2) at r = 490 px.
DISTORTION_K1 = (8.0 / 490.0**3, 6.0 / 490.0**3)
#: Calibration grid: hole spacing (undistorted px) and radius (px).
GRID_SPACING_PX = 40.0
GRID_DOT_RADIUS_PX = 5.0
#: Field radius (px), as render_grid_image draws it.
FIELD_RADIUS_PX = 0.48 * min(IMAGE_SIZE_PX)
#: Lab point (mm) the cameras aim at: the middle of the plates, at mid-body height.
FIELD_CENTRE_MM = (0.0, 70.0, 0.0)


@dataclass(frozen=True)
class XrayCamera:
    """A pinhole camera in canonical pixels (0-based, y down) with its projection matrix.

    Attributes
    ----------
    name : str
        ``"latero_lateral"`` or ``"dorso_ventral"``.
    projection : ndarray, shape (3, 4)
        Lab (mm) → canonical pixels, homogeneous.
    """

    name: str
    projection: np.ndarray
    index: int = 0

    def project_undistorted(self, points_mm: np.ndarray) -> np.ndarray:
        """Canonical undistorted pixels (..., 2) of lab points (..., 3) in mm."""
        p = np.asarray(points_mm, dtype=float) @ self.projection[:, :3].T + self.projection[:, 3]
        return p[..., :2] / p[..., 2:3]

    def project(self, points_mm: np.ndarray) -> np.ndarray:
        """Canonical *distorted* pixels (..., 2): what the digitizer sees on the intensifier image."""
        return distort(self.project_undistorted(points_mm), camera=self.index)

    def dlt_coefficients(self) -> np.ndarray:
        """The 11 DLT coefficients for 1-based, y-up, undistorted pixels (XMALab / DLTdv convention)."""
        to_dlt = convention_matrix(DLT_CONVENTION, image_height=IMAGE_SIZE_PX[1])
        return dlt_from_projection(to_dlt @ self.projection)


def _look_at(name: str, index: int, centre_mm, x_axis, y_axis) -> XrayCamera:
    x_axis = np.asarray(x_axis, dtype=float)
    y_axis = np.asarray(y_axis, dtype=float)
    z_axis = np.cross(x_axis, y_axis)
    rotation = np.vstack([x_axis, y_axis, z_axis])
    centre = np.asarray(centre_mm, dtype=float)
    width, height = IMAGE_SIZE_PX
    intrinsics = np.array(
        [[FOCAL_PX, 0.0, (width - 1) / 2], [0.0, FOCAL_PX, (height - 1) / 2], [0.0, 0.0, 1.0]]
    )
    extrinsics = np.hstack([rotation, (-rotation @ centre)[:, None]])
    return XrayCamera(name, intrinsics @ extrinsics, index)


def default_cameras() -> tuple[XrayCamera, XrayCamera]:
    """The latero-lateral (camera 1, from the bird's right, +z) and dorso-ventral (camera 2, from above) views.

    Examples
    --------
    >>> ll, dv = default_cameras()
    >>> np.round(ll.project_undistorted([[0.0, 70.0, 0.0]]), 6).tolist()
    [[511.5, 511.5]]
    """
    cx, cy, cz = FIELD_CENTRE_MM
    # image right = travel (+x); image down = lab -y (LL) or lab +z (DV)
    ll = _look_at("latero_lateral", 0, (cx, cy, cz + CAMERA_DISTANCE_MM), (1, 0, 0), (0, -1, 0))
    dv = _look_at("dorso_ventral", 1, (cx, cy + CAMERA_DISTANCE_MM, cz), (1, 0, 0), (0, 0, 1))
    return ll, dv


def _image_centre() -> tuple[float, float]:
    width, height = IMAGE_SIZE_PX
    return ((width - 1) / 2, (height - 1) / 2)


def distort(points_px: np.ndarray, *, camera: int) -> np.ndarray:
    """Image-intensifier pincushion distortion of canonical pixels (..., 2) of camera ``camera`` (0-based)."""
    return radial_distort(points_px, centre_px=_image_centre(), k1=DISTORTION_K1[camera])


def inside_field(points_px: np.ndarray, *, margin_px: float = 10.0) -> np.ndarray:
    """Whether distorted canonical pixels (..., 2) lie inside the circular field, ``margin_px`` from its edge."""
    c = np.asarray(_image_centre())
    return np.hypot(*(np.asarray(points_px) - c).T) <= FIELD_RADIUS_PX - margin_px


def grid_image(camera: int) -> np.ndarray:
    """Calibration-grid image (uint8, 1024 × 1024) of camera ``camera``'s (0-based) distortion.

    Holes on the undistorted grid (spacing :data:`GRID_SPACING_PX`, origin the image centre) are
    drawn at their distorted positions inside the circular field, without noise (so that the
    PNG compresses to a few tens of kB and is reproducible byte for byte).
    """
    ideal = ideal_grid_points(image_size_px=IMAGE_SIZE_PX, spacing_px=GRID_SPACING_PX)
    return render_grid_image(
        distort(ideal, camera=camera),
        image_size_px=IMAGE_SIZE_PX,
        dot_radius_px=GRID_DOT_RADIUS_PX,
        noise_sd=0.0,
    )


def png_bytes(image: np.ndarray) -> bytes:
    """Losslessly PNG-encoded bytes of a uint8 image (deterministic for a given image)."""
    import cv2

    ok, buffer = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buffer.tobytes()
