"""DLT camera models, pixel conventions and least-squares reconstruction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.errors import DataError
from pipeline.io.mayacam import read_mayacam
from pipeline.physics.xray.dlt import (
    CANONICAL,
    DLT_CONVENTION,
    PixelConvention,
    convert_pixels,
    dlt_from_mayacam,
    dlt_from_projection,
    mayacam_from_dlt,
    project,
    projection_from_dlt,
    projection_from_mayacam,
    reconstruct_points,
    sagittal_plane,
    to_lab_frame,
)
from tests.conftest import external_file

SETUPS = ("left_knee", "right_ankle", "wrist")
DATA = Path(__file__).parents[2] / "io" / "data" / "xray"


def real_pair(setup: str):
    return [
        read_mayacam(
            external_file(f"autoscoper-biplanar-calibration/xr_calib_{setup}_cam0{camera}.txt")
        )
        for camera in (1, 2)
    ]


def volume_seen_by_both(calibrations, coefficients, n, *, half_width_mm=30.0, seed=0):
    """Random points in a cube around the point both image centres look at."""
    centres = np.array([[[c.image_size_px[0] / 2, c.image_size_px[1] / 2]] for c in calibrations])
    centre = reconstruct_points(centres, coefficients).xyz[0]
    return centre + np.random.default_rng(seed).uniform(-half_width_mm, half_width_mm, (n, 3))


def test_one_based_y_up_is_height_plus_one_minus_y_down():
    height = 1760
    y_down_1 = np.array([[5.0, 1.0], [5.0, 1760.0], [5.0, 100.25]])
    out = convert_pixels(
        y_down_1, source=PixelConvention(1, "down"), target=DLT_CONVENTION, image_height=height
    )
    np.testing.assert_array_equal(out[:, 1], height + 1 - y_down_1[:, 1])
    np.testing.assert_array_equal(out[:, 0], y_down_1[:, 0])
    zero_based = convert_pixels(
        y_down_1 - 1, source=CANONICAL, target=PixelConvention(0, "up"), image_height=height
    )
    np.testing.assert_array_equal(zero_based[:, 1], height - 1 - (y_down_1[:, 1] - 1))


conventions = st.sampled_from([PixelConvention(o, y) for o in (0, 1) for y in ("down", "up")])


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    conventions, conventions, st.floats(-5000, 5000), st.floats(-5000, 5000), st.integers(1, 4096)
)
def test_pixel_conversions_compose_and_invert(a, b, x, y, height):
    xy = np.array([[x, y]])
    there = convert_pixels(xy, source=a, target=b, image_height=height)
    np.testing.assert_allclose(
        convert_pixels(there, source=b, target=a, image_height=height), xy, atol=1e-9
    )
    via_canonical = convert_pixels(
        convert_pixels(xy, source=a, target=CANONICAL, image_height=height),
        source=CANONICAL,
        target=b,
        image_height=height,
    )
    np.testing.assert_allclose(via_canonical, there, atol=1e-9)


def test_y_up_needs_the_height():
    with pytest.raises(ValueError, match="image height"):
        convert_pixels([[0.0, 0.0]], source=CANONICAL, target=DLT_CONVENTION)


def test_projection_and_coefficients_round_trip():
    rng = np.random.default_rng(3)
    coefficients = rng.normal(size=11)
    np.testing.assert_allclose(dlt_from_projection(projection_from_dlt(coefficients)), coefficients)
    P = projection_from_dlt(coefficients) * -7.5  # any scale, sign included
    np.testing.assert_allclose(dlt_from_projection(P), coefficients)
    with pytest.raises(ValueError, match="focal plane"):
        dlt_from_projection(np.hstack([np.eye(3), np.zeros((3, 1))]))


@pytest.mark.external
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("camera", (0, 1))
def test_real_mayacam_to_dlt_and_back(setup, camera):
    calibration = real_pair(setup)[camera]
    coefficients = dlt_from_mayacam(calibration)
    again = mayacam_from_dlt(coefficients, image_size_px=calibration.image_size_px)
    scale = calibration.camera_matrix[0, 0]
    np.testing.assert_allclose(again.camera_matrix, calibration.camera_matrix, atol=1e-9 * scale)
    np.testing.assert_allclose(again.rotation, calibration.rotation, atol=1e-11)
    np.testing.assert_allclose(again.translation, calibration.translation, atol=1e-8)
    np.testing.assert_allclose(dlt_from_mayacam(again), coefficients, rtol=1e-9, atol=1e-12)


@pytest.mark.external
@pytest.mark.parametrize("setup", SETUPS)
def test_dlt_pixels_agree_with_opencv_projection_in_canonical_pixels(setup):
    """An independent path: cv2.projectPoints of K [R | t] gives 0-based, y-down pixels."""
    import cv2

    calibrations = real_pair(setup)
    coefficients = np.stack([dlt_from_mayacam(c) for c in calibrations])
    points = volume_seen_by_both(calibrations, coefficients, 50)
    for calibration, camera in zip(calibrations, coefficients):
        rvec, _ = cv2.Rodrigues(calibration.rotation)
        expected, _ = cv2.projectPoints(
            points, rvec, calibration.translation, calibration.camera_matrix, None
        )
        dlt_pixels = project(camera, points)
        canonical = convert_pixels(
            dlt_pixels,
            source=DLT_CONVENTION,
            target=CANONICAL,
            image_height=calibration.image_size_px[1],
        )
        np.testing.assert_allclose(canonical, expected[:, 0, :], atol=1e-7)
        # ... and the points are inside both images.
        width, height = calibration.image_size_px
        assert ((canonical >= 0) & (canonical <= [width - 1, height - 1])).all()


@pytest.mark.external
@pytest.mark.parametrize("setup", SETUPS)
def test_biplanar_chain_reconstructs_known_points(setup):
    calibrations = real_pair(setup)
    coefficients = np.stack([dlt_from_mayacam(c) for c in calibrations])
    points = volume_seen_by_both(calibrations, coefficients, 500, seed=1)
    pixels = np.stack([project(camera, points) for camera in coefficients])
    result = reconstruct_points(pixels, coefficients)
    np.testing.assert_allclose(result.xyz, points, atol=1e-8)
    assert np.nanmax(result.residual) < 1e-8 and (result.n_cameras == 2).all()


@pytest.mark.external
@pytest.mark.parametrize("setup", SETUPS)
def test_two_camera_residual_is_bounded_below_by_the_ray_gap(setup):
    """residual = sqrt(2 (d1² + d2²)) >= d1 + d2 >= gap between the rays, equal at the midpoint."""
    calibrations = real_pair(setup)
    coefficients = np.stack([dlt_from_mayacam(c) for c in calibrations])
    points = volume_seen_by_both(calibrations, coefficients, 300, seed=2)
    rng = np.random.default_rng(5)
    pixels = np.stack([project(camera, points) for camera in coefficients]) + rng.normal(
        0, 0.5, (2, 300, 2)
    )
    result = reconstruct_points(pixels, coefficients)
    gap = np.array([ray_gap(coefficients, pixels[:, i]) for i in range(300)])
    assert (result.residual >= gap * (1 - 1e-9)).all()
    assert np.median(result.residual / gap) < 1.05  # the DLT solution is close to the midpoint
    # 0.5 px noise at ~8700 px focal length and ~1.4 m: about 0.1 mm errors
    error = np.linalg.norm(result.xyz - points, axis=1)
    assert 0.01 < np.median(error) < 0.3
    assert 0.1 < np.median(result.rms_px) < 1.0


def ray_gap(coefficients, pixel_pair):
    """Distance between the two cameras' rays (closest approach of two lines), computed from P directly."""
    lines = []
    for camera, (u, v) in zip(coefficients, pixel_pair):
        P = projection_from_dlt(camera)
        M, p4 = P[:, :3], P[:, 3]
        centre = -np.linalg.solve(M, p4)
        direction = np.linalg.solve(M, [u, v, 1.0])
        lines.append((centre, direction / np.linalg.norm(direction)))
    (c1, d1), (c2, d2) = lines
    normal = np.cross(d1, d2)
    return abs((c2 - c1) @ normal) / np.linalg.norm(normal)


def test_points_seen_by_one_camera_are_nan_and_three_cameras_work():
    cams = np.array(
        [
            [100.0, 0, 0, 50, 0, 100, 0, 60, 0, 0, 0.001],
            [0.0, 0, 100, 40, 0, 100, 0, 60, 0.001, 0, 0],
            [70.0, 0, 70, 45, 0, 100, 0, 55, 0.0007, 0, 0.0007],
        ]
    )
    xyz = np.array([[0.1, 0.2, 0.3], [1.0, -2.0, 0.5]])
    pixels = np.stack([project(c, xyz) for c in cams])
    result = reconstruct_points(pixels, cams)
    np.testing.assert_allclose(result.xyz, xyz, atol=1e-9)
    assert result.n_cameras.tolist() == [3, 3]
    pixels[1:, 1] = np.nan
    partial = reconstruct_points(pixels, cams)
    assert (
        np.isnan(partial.xyz[1]).all()
        and np.isnan(partial.residual[1])
        and partial.n_cameras[1] == 1
    )
    np.testing.assert_allclose(partial.xyz[0], xyz[0], atol=1e-9)


def test_mayacam_projection_follows_the_definition():
    calibration = read_mayacam(DATA / "mayacam_synthetic.txt")
    point = np.array([12.0, -3.0, 40.0])
    camera = calibration.rotation @ point + calibration.translation
    canonical = (calibration.camera_matrix @ camera)[:2] / camera[2]
    P = projection_from_mayacam(
        calibration.camera_matrix,
        calibration.rotation,
        calibration.translation,
        convention=CANONICAL,
    )
    np.testing.assert_allclose(project(dlt_from_projection(P), point[None])[0], canonical)
    dlt_px = project(dlt_from_mayacam(calibration), point[None])[0]
    np.testing.assert_allclose(dlt_px, [canonical[0] + 1, 1024 - canonical[1]])


def test_lab_frame_scaling_rotation_and_refusal_of_a_reflection():
    rotation = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    out = to_lab_frame(
        [[1000.0, 0.0, 0.0]], unit_to_m=1e-3, rotation=rotation, origin_m=[0.0, 0.0, 1.0]
    )
    np.testing.assert_allclose(out, [[0.0, 1.0, 1.0]])
    with pytest.raises(DataError, match="proper rotation"):
        to_lab_frame([[1.0, 2.0, 3.0]], unit_to_m=1.0, rotation=np.diag([1.0, 1.0, -1.0]))
    np.testing.assert_array_equal(sagittal_plane(out), [[0.0, 1.0]])
