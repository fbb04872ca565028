"""Synthetic x-ray cameras: DLT coefficients, distortion and the calibration grid."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.physics.xray.dlt import (
    CANONICAL,
    DLT_CONVENTION,
    convert_pixels,
    project,
    reconstruct_points,
)
from pipeline.synth import imaging


@pytest.fixture(scope="module")
def cameras():
    return imaging.default_cameras()


def test_dlt_coefficients_project_like_the_pinhole_cameras(cameras):
    rng = np.random.default_rng(1)
    points = rng.uniform([-250, 0, -40], [250, 160, 40], (50, 3))
    for cam in cameras:
        canonical = cam.project_undistorted(points)
        dlt_pixels = project(cam.dlt_coefficients(), points)
        back = convert_pixels(
            dlt_pixels,
            source=DLT_CONVENTION,
            target=CANONICAL,
            image_height=imaging.IMAGE_SIZE_PX[1],
        )
        assert np.allclose(back, canonical, atol=1e-9)


def test_two_views_reconstruct_points_exactly(cameras):
    rng = np.random.default_rng(2)
    points = rng.uniform([-250, 0, -40], [250, 160, 40], (30, 3))
    pixels = np.stack(
        [
            convert_pixels(
                c.project_undistorted(points),
                source=CANONICAL,
                target=DLT_CONVENTION,
                image_height=1024,
            )
            for c in cameras
        ],
        axis=0,
    )  # (cameras, n, 2)
    coefficients = np.stack([c.dlt_coefficients() for c in cameras])
    recon = reconstruct_points(pixels, coefficients)
    assert np.allclose(recon.xyz, points, atol=1e-7)


def test_views_are_latero_lateral_and_dorso_ventral(cameras):
    ll, dv = cameras
    base = np.array([[0.0, 70.0, 0.0]])
    up = np.array([[0.0, 80.0, 0.0]])
    right = np.array([[0.0, 70.0, 10.0]])
    assert (
        ll.project_undistorted(up)[0, 1] < ll.project_undistorted(base)[0, 1]
    )  # up is up in the side view
    assert (
        abs(ll.project_undistorted(right)[0, 0] - 511.5) < 1e-9
    )  # depth does not move the side view's centre
    assert (
        dv.project_undistorted(right)[0, 1] > dv.project_undistorted(base)[0, 1]
    )  # lateral is image y from above
    assert abs(dv.project_undistorted(up)[0, 0] - 511.5) < 1e-9


def test_distortion_is_pincushion_about_the_centre():
    centre = np.array([[511.5, 511.5]])
    edge = np.array([[511.5 + 490.0, 511.5]])
    assert np.allclose(imaging.distort(centre, camera=0), centre)
    assert imaging.distort(edge, camera=0)[0, 0] - edge[0, 0] == pytest.approx(8.0)
    assert imaging.distort(edge, camera=1)[0, 0] - edge[0, 0] == pytest.approx(6.0)


@pytest.mark.parametrize("camera", [0, 1])
def test_grid_image_fits_back_to_the_known_distortion(camera):
    from pipeline.physics.xray.undistort import fit_undistortion

    model = fit_undistortion(imaging.grid_image(camera), spacing_px=imaging.GRID_SPACING_PX)
    rng = np.random.default_rng(camera)
    radius = rng.uniform(0, 430, 200)
    angle = rng.uniform(0, 2 * np.pi, 200)
    ideal = 511.5 + np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    recovered = model.undistort(imaging.distort(ideal, camera=camera))
    assert np.max(np.hypot(*(recovered - ideal).T)) < 0.1


def test_png_encoding_is_deterministic():
    image = imaging.grid_image(0)
    assert imaging.png_bytes(image) == imaging.png_bytes(image.copy())
