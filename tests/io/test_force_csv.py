"""Plain CSV force files."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.force_csv import read_force_csv


def _csv(tmp_path, text, name="f.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_time_column_units_in_brackets_and_comments(tmp_path):
    path = _csv(
        tmp_path,
        "# exported by the lab\ntime,Fz1 [N],Mx1 (N·mm)\n0.000,0.5,1\n0.001,,2\n0.002,1.5,3\n",
    )
    ts = read_force_csv(path)
    np.testing.assert_array_equal(ts.time, [0.0, 0.001, 0.002])
    assert ts.unit("Fz1 [N]") == "N" and ts.unit("Mx1 (N·mm)") == "N·mm"
    assert np.isnan(ts["Fz1 [N]"][1])
    assert ts.info["first_data_line"] == 3


def test_semicolon_delimiter_and_rate_without_time_column(tmp_path):
    ts = read_force_csv(_csv(tmp_path, "Fz1;Fz2\n1;2\n3;4\n"), sample_rate_hz=500.0)
    np.testing.assert_array_equal(ts.time, [0.0, 0.002])
    np.testing.assert_array_equal(ts["Fz2"], [2, 4])


def test_headerless_file_is_refused(tmp_path):
    with pytest.raises(DataError, match=r"line 1.*header row is required"):
        read_force_csv(
            _csv(tmp_path, "0.000,-0.491,-0.521\n0.005,-0.368,0.651\n"), sample_rate_hz=200.0
        )


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("time,Fz\n0,1\n0.001\n0.002,3\n", r"line 3: line has 1 fields"),
        ("time,Fz\n0,1\n0.001,2\n0.002,3,4\n", r"line 4: truncated file: last line has 3 fields"),
        ("time,Fz\n0,1\n0.001,abc\n", r"line 3, column 'Fz': not a number: 'abc'"),
        ("time,Fz,Fz\n0,1,1\n", r"line 1, column 'Fz': duplicated column name"),
        ("time,Fz\n0,1\n0,2\n", r"line 3: duplicated time"),
        ("time,Fz\n0.002,1\n0.001,2\n", r"line 3: time goes backwards"),
        ("", r"empty file"),
    ],
)
def test_bad_files_name_line_and_column(tmp_path, text, match):
    with pytest.raises(DataError, match=match):
        read_force_csv(_csv(tmp_path, text))


def test_named_time_column_must_exist(tmp_path):
    with pytest.raises(DataError, match="no time column 'seconds'"):
        read_force_csv(_csv(tmp_path, "time,Fz\n0,1\n"), time_column="seconds")
