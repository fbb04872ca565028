"""XMALab 2-D points, 3-D points and DLT coefficient readers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.xmalab import read_dlt_coefficients, read_xmalab_2d, read_xmalab_3d
from tests.conftest import external_file

DATA = Path(__file__).parent / "data" / "xray"


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_2d_offset_header_without_commas_is_split_off():
    points = read_xmalab_2d(DATA / "xmalab_points2d_offsets.csv")
    assert points.markers == ["hipL", "kneeL", "tmpL"]
    assert points.xy.shape == (5, 3, 2, 2)
    assert points.offsets.shape == (5, 2)
    assert (points.offsets == 0).all()
    # First data row of the file: 0,0, then hipL cam1 X, Y, cam2 X, Y.
    np.testing.assert_allclose(points.xy[0, 0, 0], [779.539261434, 813.892430732])
    np.testing.assert_allclose(points.xy[0, 0, 1], [872.525990874, 833.14773142])
    assert np.isnan(points.xy[2, 1]).all()  # kneeL not digitized in frame 3
    assert np.isnan(points.xy[4, 2, 1]).all() and np.isfinite(points.xy[4, 2, 0]).all()


def test_2d_without_offsets_and_comma_separated_offsets_read_alike(tmp_path):
    text = (DATA / "xmalab_points2d_offsets.csv").read_text().splitlines()
    plain = [text[0].replace("cam0_offsetcam1_offset", "")] + [
        row.split(",", 2)[2] for row in text[1:]
    ]
    spaced = [text[0].replace("cam0_offsetcam1_offset", "cam0_offset,cam1_offset,"), *text[1:]]
    reference = read_xmalab_2d(DATA / "xmalab_points2d_offsets.csv")
    for name, lines in (("plain.csv", plain), ("spaced.csv", spaced)):
        points = read_xmalab_2d(write(tmp_path, name, "\n".join(lines) + "\n"))
        np.testing.assert_array_equal(points.xy, reference.xy)
    assert read_xmalab_2d(tmp_path / "plain.csv").offsets is None


@pytest.mark.external
def test_real_deepxromm_export_matches_an_independent_pandas_parse():
    import pandas as pd

    path = external_file("deepxromm-xmalab-2dpoints/sample_frame_input.csv")
    points = read_xmalab_2d(path)
    assert points.xy.shape == (1, 24, 2, 2)
    assert points.markers[:3] == ["F1", "F2", "LJla"]
    frame = pd.read_csv(path)
    for m, marker in enumerate(points.markers):
        for c in range(2):
            for a, axis in enumerate("XY"):
                expected = frame[f"{marker}_cam{c + 1}_{axis}"].to_numpy()
                np.testing.assert_array_equal(points.xy[:, m, c, a], expected)


@pytest.mark.parametrize(
    ("header", "rows", "message", "where"),
    [
        ("a_cam1_X,a_cam1_Y,a_cam2_X", ["1,2,3"], "missing column a_cam2_Y", "line 1"),
        (
            "a_cam1_X,a_cam1_Y,b_cam1_X,b_cam1_Y,b_cam2_X,b_cam2_Y",
            ["1,2,3,4,5,6"],
            "marker 'b' has cameras",
            "line 1",
        ),
        ("a_cam1_X,a_cam1_Y,extra", ["1,2,3"], "unexpected column 'extra'", "line 1, column 3"),
        ("a_cam2_X,a_cam2_Y", ["1,2"], "expected cam1..cam1", "line 1"),
        ("a_cam1_X,a_cam1_Y", ["1,2", "1,x"], "not a number: 'x'", "line 3, column 2 ('a_cam1_Y')"),
        ("a_cam1_X,a_cam1_Y", ["1,2", "1"], "truncated row", "line 3"),
        ("a_cam1_X,a_cam1_Y", ["1,2,3"], "extra cells", "line 2"),
        ("1.0,2.0", ["1,2"], "no header row", "line 1"),
        (
            "cam0_offsetcam1_offsetcam2_offseta_cam1_X,a_cam1_Y,a_cam2_X,a_cam2_Y",
            ["0,0,0,1,2,3,4"],
            "3 offset columns for 2 cameras",
            "line 1, offset header",
        ),
    ],
)
def test_2d_bad_input_names_line_and_column(tmp_path, header, rows, message, where):
    path = write(tmp_path, "bad.csv", "\n".join([header, *rows]) + "\n")
    with pytest.raises(DataError) as error:
        read_xmalab_2d(path)
    assert message in error.value.problem
    assert error.value.where == where
    assert str(path) in str(error.value) and "\n" not in str(error.value)


def test_empty_and_missing_files_are_data_errors(tmp_path):
    with pytest.raises(DataError, match="file is empty"):
        read_xmalab_2d(write(tmp_path, "empty.csv", "\n\n"))
    with pytest.raises(DataError, match="file not found"):
        read_xmalab_2d(tmp_path / "absent.csv")


def test_3d_frame_column_and_filter_suffix():
    points = read_xmalab_3d(DATA / "xmalab_points3d.csv")
    assert points.markers == ["hipL", "kneeL", "tmpL"]
    assert points.frames.tolist() == [1, 2, 3, 4, 5]
    assert points.info["filter_hz"] == 30.0
    assert points.xyz.shape == (5, 3, 3)
    np.testing.assert_allclose(points.xyz[0, 0], [85.7443004714, 100.247940718, 69.9866588813])
    assert np.isnan(points.xyz[2, 1]).all()


def test_3d_without_frame_column_or_suffix(tmp_path):
    path = write(tmp_path, "p.csv", "tob_X,tob_Y,tob_Z\n1,2,3\nNaN,NaN,NaN\n")
    points = read_xmalab_3d(path)
    assert points.frames is None and points.info == {}
    assert points.markers == ["tob"]


@pytest.mark.parametrize(
    ("text", "message", "where"),
    [
        ("Frame,a_X,a_Y\n1,2,3\n", "missing column a_Z", "line 1"),
        (
            "Frame,a_X,a_Y,a_Z\n1,2,3,4\n1,2,3,4\n",
            "frame numbers must increase",
            "line 3, column 1",
        ),
        ("Frame,a_X,a_Y,a_Z\n1.5,2,3,4\n", "frame number must be an integer", "line 2, column 1"),
        (
            "a_30Hz_X,a_30Hz_Y,a_30Hz_Z,b_10Hz_X,b_10Hz_Y,b_10Hz_Z\n1,2,3,4,5,6\n",
            "different frequencies",
            "line 1",
        ),
        ("a_X,a_Y,a_Z\n1,2,abc\n", "not a number: 'abc'", "line 2, column 3 ('a_Z')"),
    ],
)
def test_3d_bad_input(tmp_path, text, message, where):
    with pytest.raises(DataError) as error:
        read_xmalab_3d(write(tmp_path, "bad.csv", text))
    assert message in error.value.problem and error.value.where == where


def test_dlt_coefficients_are_cameras_by_11():
    coefficients = read_dlt_coefficients(DATA / "xmalab_dlt.csv", n_cameras=2)
    assert coefficients.shape == (2, 11)
    assert coefficients[0, 0] == pytest.approx(0.463274865243)
    assert coefficients[1, 0] == pytest.approx(-0.435791593436)


def test_planar_dlt_of_8_rows_is_refused():
    with pytest.raises(DataError, match="8 rows: a 2-D"):
        read_dlt_coefficients(DATA / "dlt_planar_8rows.csv")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,2\n" * 10, "has 10 rows"),
        ("1,2\n" * 10 + "1\n", "truncated row"),
        ("1,2\n" * 10 + "1,x\n", "not a number"),
        ("1,2\n" * 10 + "1,nan\n", "must be finite"),
    ],
)
def test_dlt_bad_input(tmp_path, text, message):
    with pytest.raises(DataError, match=message):
        read_dlt_coefficients(write(tmp_path, "dlt.csv", text))


def test_dlt_camera_count_must_match_the_landmark_file():
    with pytest.raises(DataError, match="2 camera"):
        read_dlt_coefficients(DATA / "xmalab_dlt.csv", n_cameras=3)


def test_dlt_whitespace_separated_is_accepted(tmp_path):
    rows = (DATA / "xmalab_dlt.csv").read_text().replace(",", "  ")
    np.testing.assert_array_equal(
        read_dlt_coefficients(write(tmp_path, "dlt.txt", rows)),
        read_dlt_coefficients(DATA / "xmalab_dlt.csv"),
    )


def test_raw_files_are_opened_read_only(tmp_path):
    path = write(tmp_path, "p.csv", (DATA / "xmalab_points2d_offsets.csv").read_text())
    path.chmod(0o444)
    before = path.stat().st_mtime_ns
    read_xmalab_2d(path)
    assert path.stat().st_mtime_ns == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.csv"]
