"""DLTdv8/7 flat CSV readers (xypts, xyzpts, xyzres, offsets) and their failure cases."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.errors import DataError
from pipeline.io.dltdv import (
    read_dlt_coefficients,
    read_dltdv_offsets,
    read_dltdv_xypts,
    read_dltdv_xyzpts,
    read_dltdv_xyzres,
)
from tests.conftest import external_file

DATA = Path(__file__).parent / "data" / "xray"
REAL = "lapsansky2022-dltdv8/LapsanskyArmstrong2022_data_"


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_old_style_u_v_columns_and_offsets():
    points = read_dltdv_xypts(DATA / "dltdv_xypts_uv.csv", offsets=DATA / "dltdv_offsets.csv")
    assert points.markers == ["pt1", "pt2"]
    assert points.xy.shape == (3, 2, 2, 2)
    np.testing.assert_array_equal(points.xy[0, 0], [[101.5, 200.25], [310.0, 411.75]])
    assert np.isnan(points.xy[0, 1]).all() and np.isnan(points.xy[2, 0]).all()
    assert points.offsets.tolist() == [[0, 2]] * 3


@pytest.mark.external
def test_real_dltdv8_export_one_camera_eight_tracks():
    xypts = external_file(REAL + "xypts.csv")
    points = read_dltdv_xypts(xypts, offsets=external_file(REAL + "offsets.csv"))
    assert points.xy.shape == (1481, 8, 1, 2)
    assert points.n_cameras == 1
    assert (points.offsets == 0).all()
    frame = pd.read_csv(xypts)
    np.testing.assert_array_equal(points.xy[:, 3, 0, 1], frame["pt4_cam1_Y"].to_numpy())
    digitized = np.isfinite(points.xy).all(axis=-1).any(axis=(1, 2))
    assert digitized.sum() == 83  # SOURCE.md: 83 frames digitised


@pytest.mark.external
def test_real_dltdv8_xyz_and_residuals_are_all_nan_for_one_camera():
    points = read_dltdv_xyzpts(
        external_file(REAL + "xyzpts.csv"), residuals=external_file(REAL + "xyzres.csv")
    )
    assert points.xyz.shape == (1481, 8, 3)
    assert points.markers == [f"pt{i}" for i in range(1, 9)]
    assert np.isnan(points.xyz).all() and np.isnan(points.residuals).all()


def test_xyzpts_with_residuals():
    points = read_dltdv_xyzpts(DATA / "dltdv_xyzpts.csv", residuals=DATA / "dltdv_xyzres.csv")
    np.testing.assert_array_equal(points.xyz[1], [[1.6, 2.6, 3.6], [10, 20, 30]])
    np.testing.assert_array_equal(points.residuals[:, 0], [0.41, 0.39, np.nan])


def test_xyzres_alone():
    markers, residuals = read_dltdv_xyzres(DATA / "dltdv_xyzres.csv")
    assert markers == ["pt1", "pt2"] and residuals.shape == (3, 2)


def test_dltdv_dlt_files_use_the_same_reader_and_refuse_2d_dlts():
    assert read_dlt_coefficients(DATA / "xmalab_dlt.csv").shape == (2, 11)
    with pytest.raises(DataError, match="2-D"):
        read_dlt_coefficients(DATA / "dlt_planar_8rows.csv")


@pytest.mark.parametrize(
    ("text", "message", "where"),
    [
        ("pt1_cam1_X,pt1_cam1_V\n1,2\n", "coordinate suffixes", "line 1"),
        ("pt1_cam1_X,pt1_cam1_Y,pt1_cam1_X\n1,2,3\n", "duplicate column", "line 1, column 3"),
        (
            "pt1_cam1_X,pt1_cam1_Y\n1,2\n3,\u00e9\n",
            "not a number",
            "line 3, column 2 ('pt1_cam1_Y')",
        ),
        ("pt1_cam1_X,pt1_cam1_Y\n1,2\n3\n", "truncated row", "line 3"),
        ("1,2\n3,4\n", "no header row", "line 1"),
        ("pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X\n1,2,3\n", "missing column pt1_cam2_Y", "line 1"),
        ("pt1_cam1_X,pt1_cam1_Y,frame\n1,2,3\n", "unexpected column 'frame'", "line 1, column 3"),
        ("pt1_cam1_X,pt1_cam1_Y\n1,2,3\n", "extra cells", "line 2"),
    ],
)
def test_xypts_bad_input(tmp_path, text, message, where):
    with pytest.raises(DataError) as error:
        read_dltdv_xypts(write(tmp_path, "xypts.csv", text))
    assert message in error.value.problem and error.value.where == where


def test_offsets_must_match_cameras_and_rows(tmp_path):
    xypts = DATA / "dltdv_xypts_uv.csv"
    with pytest.raises(DataError, match="1 camera column"):
        read_dltdv_xypts(xypts, offsets=write(tmp_path, "o1.csv", "cam1_offset\n0\n0\n0\n"))
    with pytest.raises(DataError, match="has 2 rows"):
        read_dltdv_xypts(
            xypts, offsets=write(tmp_path, "o2.csv", "cam1_offset,cam2_offset\n0,0\n0,0\n")
        )


@pytest.mark.parametrize(
    ("text", "message", "where"),
    [
        ("cam1_offset,cam3_offset\n0,0\n", "expected cam2_offset", "line 1, column 2"),
        ("cam1_offset\n0.5\n", "whole number of frames", "line 2, column 1"),
    ],
)
def test_offsets_bad_input(tmp_path, text, message, where):
    with pytest.raises(DataError) as error:
        read_dltdv_offsets(write(tmp_path, "offsets.csv", text))
    assert message in error.value.problem and error.value.where == where


def test_xyzres_must_match_xyzpts(tmp_path):
    with pytest.raises(DataError, match="differ"):
        read_dltdv_xyzpts(
            DATA / "dltdv_xyzpts.csv",
            residuals=write(tmp_path, "r.csv", "pt1_dltres,pt9_dltres\n1,2\n1,2\n1,2\n"),
        )
    with pytest.raises(DataError, match="unexpected column 'pt1_res'"):
        read_dltdv_xyzres(write(tmp_path, "r2.csv", "pt1_res\n1\n"))


@pytest.mark.parametrize(
    ("text", "message", "where"),
    [
        ("pt1_X,pt1_Y\n1,2\n", "missing column pt1_Z", "line 1"),
        ("pt1_X,pt1_Y,pt1_Z,pt1_W\n1,2,3,4\n", "unexpected column 'pt1_W'", "line 1, column 4"),
        ("pt1_X,pt1_Y,pt1_Z\n1,2,3\n1,2\n", "truncated row", "line 3"),
        (
            "pt1_X,pt1_Y,pt1_Z\n1,2,3\n1,2,3;4\n",
            "not a number: '3;4'",
            "line 3, column 3 ('pt1_Z')",
        ),
    ],
)
def test_xyzpts_bad_input(tmp_path, text, message, where):
    with pytest.raises(DataError) as error:
        read_dltdv_xyzpts(write(tmp_path, "xyzpts.csv", text))
    assert message in error.value.problem and error.value.where == where
