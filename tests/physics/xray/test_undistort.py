"""Grid detection, matching and XMALab's local weighted-mean undistortion on drawn grids of known distortion."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.grid_image import read_grid_image
from pipeline.physics.xray.grid_detect import detect_grid_dots, match_grid
from pipeline.physics.xray.grid_image import ideal_grid_points, radial_distort, render_grid_image
from pipeline.physics.xray.lwm import fit_local_weighted_mean
from pipeline.physics.xray.undistort import (
    RadialUndistortionModel,
    UndistortionModel,
    fit_undistortion,
    load_undistortion_model,
    save_undistortion_model,
)

SIZE = (640, 512)
IMAGE_CENTRE = ((SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2)
SPACING = 16.0
K1 = 1.0e-6  # about 12 px of pincushion at the edge of the 245 px field


def draw(*, distortion_centre=IMAGE_CENTRE, angle_deg=3.0, k1=K1, seed=0):
    ideal = ideal_grid_points(image_size_px=SIZE, spacing_px=SPACING, angle_deg=angle_deg)
    distorted = radial_distort(ideal, centre_px=distortion_centre, k1=k1)
    image = render_grid_image(distorted, image_size_px=SIZE, dot_radius_px=4.0, seed=seed)
    return image, distorted


def test_points_inside(n=3000, radius=200.0, seed=1):
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.uniform(0, 1, n))
    angle = rng.uniform(0, 2 * np.pi, n)
    return np.array(IMAGE_CENTRE) + np.stack([r * np.cos(angle), r * np.sin(angle)], axis=1)


test_points_inside.__test__ = False  # a helper, not a test


@pytest.fixture(scope="module")
def centred():
    image, distorted = draw()
    return fit_undistortion(image, spacing_px=SPACING), image, distorted


def similarity_aligned_error(estimate, truth):
    """Residual after the best similarity (which a DLT calibration absorbs)."""
    w = estimate[:, 0] + 1j * estimate[:, 1]
    z = truth[:, 0] + 1j * truth[:, 1]
    design = np.stack([np.ones_like(w), w], axis=1)
    (offset, factor), *_ = np.linalg.lstsq(design, z, rcond=None)
    return np.abs(offset + factor * w - z)


def test_detected_dots_sit_at_the_drawn_centres(centred):
    _, image, distorted = centred
    from scipy.spatial import cKDTree

    dots = detect_grid_dots(image)
    distance, _ = cKDTree(distorted).query(dots)
    assert len(dots) > 500
    assert np.sqrt(np.mean(distance**2)) < 0.1 and distance.max() < 0.5


def test_recovers_the_known_distortion_to_sub_pixel(centred):
    model, _, _ = centred
    truth = test_points_inside()
    distorted = radial_distort(truth, centre_px=IMAGE_CENTRE, k1=K1)
    assert np.hypot(*(distorted - truth).T).max() > 7.0  # a distortion worth correcting
    estimate = model.undistort(distorted)
    error = np.hypot(*(estimate - truth).T)
    assert np.isfinite(error).all()
    assert np.sqrt(np.mean(error**2)) < 0.05 and error.max() < 0.15
    assert model.info["fit_rms_px"] < 0.1 and model.info["n_dots_matched"] > 500


def test_distort_is_the_inverse_of_undistort(centred):
    model, _, _ = centred
    truth = test_points_inside(seed=2)
    forward = model.distort(truth)
    np.testing.assert_allclose(
        forward, radial_distort(truth, centre_px=IMAGE_CENTRE, k1=K1), atol=0.15
    )
    np.testing.assert_allclose(model.undistort(forward), truth, atol=0.05)


def test_lookup_table_agrees_with_the_exact_mapping(centred):
    model, _, _ = centred
    points = radial_distort(test_points_inside(seed=3), centre_px=IMAGE_CENTRE, k1=K1)
    np.testing.assert_allclose(
        model.undistort(points), model.undistort(points, exact=True), atol=0.01
    )


def test_off_centre_distortion_rotated_grid_unknown_spacing():
    centre = (300.0, 270.0)
    image, _ = draw(distortion_centre=centre, angle_deg=-7.0, seed=4)
    model = fit_undistortion(image)  # spacing estimated from the inner dots
    truth = test_points_inside(seed=4)
    estimate = model.undistort(radial_distort(truth, centre_px=centre, k1=K1))
    raw = np.hypot(*(estimate - truth).T)
    assert raw.max() < 1.0  # sub-pixel even before alignment
    aligned = similarity_aligned_error(estimate, truth)
    assert np.sqrt(np.mean(aligned**2)) < 0.05 and aligned.max() < 0.2
    assert model.info["angle_deg"] == pytest.approx(-7.0, abs=0.05)
    # The fitted spacing is that of the best similarity through the distorted inner dots (within 3.5
    # spacings of the origin), which the off-centre pincushion magnifies a little: compute it from the truth.
    ideal = ideal_grid_points(image_size_px=SIZE, spacing_px=SPACING, angle_deg=-7.0)
    inner = np.hypot(*(ideal - np.array(IMAGE_CENTRE)).T) <= 3.5 * SPACING
    w = ideal[inner, 0] + 1j * ideal[inner, 1]
    distorted = radial_distort(ideal[inner], centre_px=centre, k1=K1)
    (_, factor), *_ = np.linalg.lstsq(
        np.stack([np.ones_like(w), w], 1), distorted[:, 0] + 1j * distorted[:, 1], rcond=None
    )
    assert abs(factor) > 1.001  # the magnification is real...
    assert model.info["spacing_px"] == pytest.approx(
        SPACING * abs(factor), rel=5e-4
    )  # ...and recovered


def test_dark_beads_on_a_bright_background():
    image, _ = draw(seed=5)
    model = fit_undistortion(
        255 - image, spacing_px=SPACING, polarity="dark"
    )  # outside the field is now white
    truth = test_points_inside(seed=5)
    error = np.hypot(
        *(model.undistort(radial_distort(truth, centre_px=IMAGE_CENTRE, k1=K1)) - truth).T
    )
    assert np.sqrt(np.mean(error**2)) < 0.05


def test_points_outside_the_grid_are_nan_not_passed_through(centred):
    model, _, _ = centred
    far = np.array([[2.0, 2.0], [5000.0, 10.0], [np.nan, 3.0]])
    assert np.isnan(model.undistort(far)).all()
    assert np.isnan(model.undistort(far, exact=True)).all()


def test_local_weighted_mean_reproduces_a_global_quadratic_exactly():
    rng = np.random.default_rng(7)
    source = rng.uniform(0, 300, (400, 2))

    def quadratic(p):
        x, y = p[..., 0], p[..., 1]
        return np.stack(
            [3 + 1.01 * x - 0.02 * y + 1e-4 * x * y, -2 + 0.99 * y + 2e-4 * x**2 - 1e-4 * y**2],
            axis=-1,
        )

    mapping = fit_local_weighted_mean(source, quadratic(source), n_neighbours=12)
    query = rng.uniform(50, 250, (200, 2))
    np.testing.assert_allclose(mapping(query), quadratic(query), atol=1e-8)


def test_weights_follow_1_minus_3r2_plus_2r3():
    """Two control points with constant, different outputs: the blend is their weighted mean."""
    source = np.array(
        [[0.0, 0.0], [10.0, 0.0]] + [[100.0 + i, 100.0 + j] for i in range(4) for j in range(4)]
    )
    mapping = fit_local_weighted_mean(source, np.zeros_like(source), n_neighbours=6)
    mapping.coef_x[:] = 0.0
    mapping.coef_x[0, 0], mapping.coef_x[1, 0] = 1.0, 3.0
    mapping.radii[:2] = 20.0
    x = 4.0
    r0, r1 = x / 20.0, (10.0 - x) / 20.0
    w0, w1 = 1 - 3 * r0**2 + 2 * r0**3, 1 - 3 * r1**2 + 2 * r1**3
    assert mapping(np.array([[x, 0.0]]))[0, 0] == pytest.approx((w0 * 1.0 + w1 * 3.0) / (w0 + w1))


def test_save_and_load_round_trip(tmp_path, centred):
    model, _, _ = centred
    path = tmp_path / "out" / "undistortion_cam1.json"
    save_undistortion_model(model, path)
    again = load_undistortion_model(path)
    points = radial_distort(test_points_inside(n=300, seed=8), centre_px=IMAGE_CENTRE, k1=K1)
    np.testing.assert_allclose(again.undistort(points), model.undistort(points), atol=1e-12)
    assert again.info["n_dots_matched"] == model.info["n_dots_matched"]


@pytest.mark.parametrize(
    ("edit", "where"),
    [
        (lambda d: d.update(schema="other/1"), "key 'schema'"),
        (lambda d: d.update(image_size_px=[640]), "key 'image_size_px'"),
        (lambda d: d["undistort"].pop("radii"), "key 'undistort.radii'"),
        (lambda d: d["distort"].update(coef_x=[[1.0, 2.0]]), "key 'distort'"),
        (lambda d: d.update(refine_iterations=-1), "key 'refine_iterations'"),
        (lambda d: d.update(info=-1), "key 'info'"),
        (lambda d: d.update(info="x"), "key 'info'"),
    ],
)
def test_bad_model_file_names_the_key(tmp_path, centred, edit, where):
    model, _, _ = centred
    values = json.loads(json.dumps(model.to_dict()))
    edit(values)
    path = tmp_path / "model.json"
    path.write_text(json.dumps(values))
    with pytest.raises(DataError) as error:
        load_undistortion_model(path)
    assert error.value.where == where


def test_model_file_not_json(tmp_path):
    path = tmp_path / "model.json"
    path.write_text("{not json")
    with pytest.raises(DataError, match="not valid JSON"):
        load_undistortion_model(path)
    with pytest.raises(DataError, match="must be a JSON object"):
        UndistortionModel.from_dict([1, 2], source="m.json")


def test_blank_image_is_a_data_error():
    with pytest.raises(DataError, match="calibration grid not found"):
        fit_undistortion(np.zeros((100, 120), dtype=np.uint8), source="grid.png")


def test_match_grid_indices_follow_image_axes():
    ideal = ideal_grid_points(image_size_px=(200, 200), spacing_px=20.0, angle_deg=10.0)
    match = match_grid(ideal, image_size_px=(200, 200), spacing_px=20.0)
    assert len(match.distorted) == len(ideal)
    np.testing.assert_allclose(match.ideal, match.distorted, atol=1e-9)
    origin = match.distorted[(match.indices == 0).all(axis=1)][0]
    step_i = match.distorted[(match.indices == [1, 0]).all(axis=1)][0] - origin
    assert step_i[0] > 0 and np.degrees(np.arctan2(step_i[1], step_i[0])) == pytest.approx(10.0)


def test_radial_model_recovers_an_off_centre_radial_distortion_without_alignment(tmp_path):
    centre = (300.0, 270.0)
    image, _ = draw(distortion_centre=centre, angle_deg=-7.0, seed=6)
    model = fit_undistortion(image, model="radial")  # spacing free
    truth = test_points_inside(seed=6)
    distorted = radial_distort(truth, centre_px=centre, k1=K1)
    error = np.hypot(*(model.undistort(distorted) - truth).T)
    assert np.sqrt(np.mean(error**2)) < 0.1 and error.max() < 0.2
    assert model.info["spacing_px"] == pytest.approx(SPACING, rel=1e-3)
    assert np.hypot(*(model.centre_px - centre)) < 5.0  # traded a little against p1, p2
    np.testing.assert_allclose(model.distort(model.undistort(distorted)), distorted, atol=1e-6)
    path = tmp_path / "radial.json"
    save_undistortion_model(model, path)
    again = load_undistortion_model(path)
    np.testing.assert_allclose(again.undistort(distorted), model.undistort(distorted), atol=1e-12)
    assert np.isnan(model.undistort(np.array([[5000.0, 5000.0]]))).all()  # beyond the grid


def test_radial_model_file_with_a_bad_number_names_the_key(tmp_path):
    model = RadialUndistortionModel(
        (640, 512), np.array([320.0, 256.0]), 300.0, 0.01, 0.0, 0.0, 0.0, 250.0
    )
    values = model.to_dict()
    assert RadialUndistortionModel.from_dict(values).k1 == 0.01
    values["k1"] = "large"
    path = tmp_path / "radial.json"
    path.write_text(json.dumps(values))
    with pytest.raises(DataError) as error:
        load_undistortion_model(path)
    assert error.value.where == "key 'k1'"


def test_grid_images_are_read_read_only_in_8_and_16_bit(tmp_path):
    import cv2

    image, _ = draw(seed=9)
    cv2.imwrite(str(tmp_path / "grid8.png"), image)
    cv2.imwrite(str(tmp_path / "grid16.png"), image.astype(np.uint16) * 257)
    eight, sixteen = (
        read_grid_image(tmp_path / "grid8.png"),
        read_grid_image(tmp_path / "grid16.png"),
    )
    assert eight.dtype == np.uint8 and sixteen.dtype == np.uint16
    np.testing.assert_array_equal(sixteen // 257, eight)
    np.testing.assert_allclose(detect_grid_dots(sixteen), detect_grid_dots(eight), atol=1e-9)
    (tmp_path / "not.png").write_text("hello")
    with pytest.raises(DataError, match="not an image"):
        read_grid_image(tmp_path / "not.png")
    with pytest.raises(DataError, match="grid image not found"):
        read_grid_image(tmp_path / "absent.png")


@pytest.mark.parametrize(("angle_deg", "lattice_deg"), [(20.0, 60.0), (-25.0, 120.0)])
def test_hexagonal_grid_of_a_perforated_plate(angle_deg, lattice_deg):
    ideal = ideal_grid_points(
        image_size_px=SIZE, spacing_px=18.0, angle_deg=angle_deg, lattice="hexagonal"
    )
    image = render_grid_image(
        radial_distort(ideal, centre_px=IMAGE_CENTRE, k1=K1), image_size_px=SIZE, seed=7
    )
    model = fit_undistortion(image, spacing_px=18.0)
    assert model.info["lattice_deg"] == lattice_deg
    assert model.info["angle_deg"] == pytest.approx(angle_deg, abs=0.02)
    truth = test_points_inside(seed=7)
    error = np.hypot(
        *(model.undistort(radial_distort(truth, centre_px=IMAGE_CENTRE, k1=K1)) - truth).T
    )
    assert np.sqrt(np.mean(error**2)) < 0.05 and error.max() < 0.15


def test_a_grid_that_is_neither_square_nor_hexagonal_is_refused():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="neither a square nor a hexagonal"):
        match_grid(rng.uniform(0, 200, (60, 2)), image_size_px=(200, 200))


def test_a_saved_model_corrupted_anyhow_is_a_data_error_or_a_read(tmp_path, centred):
    # a model is read back from a results folder's provenance (kinematics.undistortion.model_file)
    import random

    model, _, _ = centred
    path = tmp_path / "model.json"
    save_undistortion_model(model, path)
    original = path.read_bytes()
    rng = random.Random(4)
    for case in range(200):
        data = bytearray(original)
        position = rng.randrange(len(data))
        if case % 3 == 0:
            del data[position:]
        elif case % 3 == 1:
            data[position] ^= 1 << rng.randrange(8)  # can make it non-UTF-8
        else:
            data[position : position + 1] = rng.choice([b"NaN", b'"x"', b"null", b"[]", b"-1e999"])
        path.write_bytes(bytes(data))
        try:
            load_undistortion_model(path)
        except DataError:
            pass
