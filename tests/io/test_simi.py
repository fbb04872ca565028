"""The configurable wide-table (SimiMotion-style) reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.simi import read_simi_table

DATA = Path(__file__).parent / "data" / "xray"
COLUMNS = {"hipL": ["hipL X", "hipL Y", "hipL Z"], "tob": [7, 8, 9]}


def read(path=DATA / "simi_table.txt", columns=COLUMNS, **kwargs):
    options = {"decimal": ",", "skip_lines": 2, "frame_column": "Frame"} | kwargs
    return read_simi_table(path, columns, **options)


def test_names_and_column_numbers_decimal_comma_and_empty_cells():
    points = read()
    assert points.markers == ["hipL", "tob"]
    assert points.frames.tolist() == [1, 2, 3]
    np.testing.assert_array_equal(points.xyz[0], [[12.5, 30.25, -1.5], [100.0, 80.5, 2.0]])
    assert np.isnan(points.xyz[1, 0, 2])  # empty cell
    np.testing.assert_array_equal(points.xyz[2, 1], [102.0, 81.5, 2.5])


def test_unmapped_text_columns_are_ignored():
    # Column 3 ("Note") holds text and column 2 ("Time") a comma number: neither is mapped.
    assert read(frame_column=None).frames is None


def test_point_decimal_table(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("a x\ta y\ta z\n1.5\t2.5\t3.5\n")
    points = read_simi_table(path, {"a": ["a x", "a y", "a z"]})
    np.testing.assert_array_equal(points.xyz[0, 0], [1.5, 2.5, 3.5])


@pytest.mark.parametrize(
    ("columns", "message", "where"),
    [
        ({"hipL": ["hipL X", "hipL Y"]}, "must be three columns", "key 'kinematics.columns.hipL'"),
        ({"hipL": "hipL X"}, "must be three columns", "key 'kinematics.columns.hipL'"),
        ({"hipL": [4, 5, 99]}, "outside the table's 9 columns", "key 'kinematics.columns.hipL'"),
        ({}, "must map each landmark", "key 'kinematics.columns'"),
    ],
)
def test_bad_column_map_names_the_trial_json_key(columns, message, where):
    with pytest.raises(DataError) as error:
        read(columns=columns)
    assert (
        error.value.source == "trial.json"
        and message in error.value.problem
        and error.value.where == where
    )


def test_column_missing_from_the_header_names_the_file_line():
    with pytest.raises(DataError) as error:
        read(columns={"hipL": ["hipL X", "hipL Y", "hip Z"]})
    assert error.value.source.endswith("simi_table.txt")
    assert "no column 'hip Z'" in error.value.problem and error.value.where == "line 3"


@pytest.mark.parametrize(
    ("body", "message", "where"),
    [
        ("1\t0\tx\t1,5\t2\n", "truncated row", "line 4"),
        ("1\t0\tx\t1,5\t2\t3\t4\t5\t6\t7\n", "extra cells", "line 4"),
        ("1\t0\tx\t1,5\tabc\t3\t4\t5\t6\n", "not a number: 'abc'", "line 4, column 5 ('hipL Y')"),
        ("1.5\t0\tx\t1\t2\t3\t4\t5\t6\n", "frame number must be an integer", "line 4, column 1"),
    ],
)
def test_bad_rows(tmp_path, body, message, where):
    lines = (DATA / "simi_table.txt").read_text().splitlines()[:3]
    path = tmp_path / "bad.txt"
    path.write_text("\n".join(lines) + "\n" + body)
    with pytest.raises(DataError) as error:
        read(path=path)
    assert message in error.value.problem and error.value.where == where


def test_bad_table_options():
    with pytest.raises(DataError, match=r"must be '\.' or ','"):
        read(decimal=";")
    with pytest.raises(DataError, match="header row is expected"):
        read(skip_lines=50)
