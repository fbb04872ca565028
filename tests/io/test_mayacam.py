"""XMALab MayaCam 2.0 calibration reader/writer, on a hand-made file and the six real Autoscoper files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.mayacam import MayaCamCalibration, format_mayacam, read_mayacam, write_mayacam
from tests.conftest import external_file

DATA = Path(__file__).parent / "data" / "xray"
REAL = [
    f"autoscoper-biplanar-calibration/xr_calib_{setup}_cam0{camera}.txt"
    for setup in ("left_knee", "right_ankle", "wrist")
    for camera in (1, 2)
]


def test_hand_made_file():
    calibration = read_mayacam(DATA / "mayacam_synthetic.txt")
    assert calibration.image_size_px == (1280, 1024)
    np.testing.assert_array_equal(
        calibration.camera_matrix, [[5000, 0, 640.5], [0, 5000.25, 512.75], [0, 0, 1]]
    )
    np.testing.assert_array_equal(calibration.translation, [10.5, -20.25, 1000.0])
    # Camera centre -R^T t: R maps world x to camera -z... check against the definition directly.
    np.testing.assert_allclose(
        calibration.rotation @ calibration.camera_centre + calibration.translation, 0, atol=1e-12
    )


@pytest.mark.external
@pytest.mark.parametrize("relative", REAL)
def test_real_calibrations_read_and_are_plausible_x_ray_set_ups(relative):
    calibration = read_mayacam(external_file(relative))
    assert calibration.image_size_px in ((1760, 1760), (2048, 2048))
    assert 6000 < calibration.camera_matrix[0, 0] < 9500
    # x-ray source 0.8-1.5 m from the object-space origin (SOURCE.md)
    assert 800 < np.linalg.norm(calibration.translation) < 1500


def test_write_then_read_round_trip(tmp_path):
    original = read_mayacam(DATA / "mayacam_synthetic.txt")
    write_mayacam(tmp_path / "out" / "cam.txt", original)
    again = read_mayacam(tmp_path / "out" / "cam.txt")
    assert again.image_size_px == original.image_size_px
    for name in ("camera_matrix", "rotation", "translation"):
        np.testing.assert_allclose(getattr(again, name), getattr(original, name), rtol=1e-12)
    assert format_mayacam(again) == format_mayacam(original)


def variant(tmp_path: Path, old: str, new: str) -> Path:
    text = (DATA / "mayacam_synthetic.txt").read_text()
    assert old in text
    path = tmp_path / "cam.txt"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("old", "new", "message", "where"),
    [
        ("translation\n10.5\n-20.25\n1000\n", "", "missing block 'translation'", None),
        ("rotation\n", "rotations\n", "unknown block 'rotations'", "line 9"),
        ("0,1,0\n", "0,1\n", "block 'rotation' must be 3 x 3", "line 10"),
        ("0,0,-1\n", "0,0,-1.5\n", "not a proper rotation", "line 10"),
        ("0,0,-1\n0,1,0\n1,0,0", "0,0,1\n0,1,0\n1,0,0", "not a proper rotation", "line 10"),
        ("5000,0,640.5", "5000,0,6x0.5", "not a number: '6x0.5'", "line 5, column 3"),
        ("0,0,1\n\nrotation", "0,0,2\n\nrotation", "camera matrix must be", "line 5"),
        ("1280,1024", "1280.5,1024", "two positive integers", "line 2"),
        ("-20.25\n1000\n", "-20.25\n", "block 'translation' must be 3 x 1", "line 15"),
    ],
)
def test_bad_input(tmp_path, old, new, message, where):
    with pytest.raises(DataError) as error:
        read_mayacam(variant(tmp_path, old, new))
    assert message in error.value.problem and error.value.where == where


def test_translation_on_one_line_is_accepted(tmp_path):
    calibration = read_mayacam(variant(tmp_path, "10.5\n-20.25\n1000\n", "10.5,-20.25,1000\n"))
    np.testing.assert_array_equal(calibration.translation, [10.5, -20.25, 1000.0])


def test_calibration_is_a_plain_dataclass():
    calibration = MayaCamCalibration((10, 10), np.eye(3), np.eye(3), np.array([0.0, 0.0, 5.0]))
    np.testing.assert_array_equal(calibration.camera_centre, [0, 0, -5])
