"""The format dispatch tables of pipeline.io: each format to its reader, options passed by keyword."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io import FORCE_READERS, POINTS_2D_READERS, POINTS_3D_READERS, read_force_file
from pipeline.io.force_csv import read_force_csv
from pipeline.schemas import load_schema
from pipeline.workflow.kinematics import FORMATS


def test_every_force_format_of_the_trial_schema_has_a_reader():
    formats = load_schema("trial.schema.json")["$defs"]["force_format"]
    assert set(formats["enum"]) == set(FORCE_READERS)


def test_every_kinematics_format_has_a_points_reader():
    assert set(POINTS_2D_READERS) | set(POINTS_3D_READERS) == set(FORMATS)


def test_a_csv_force_file_is_read_with_its_own_options_and_ignores_the_others(tmp_path):
    path = tmp_path / "plates.csv"
    path.write_text("Fz,Fx\n1.0,0.5\n2.0,0.25\n3.0,0.125\n")
    # 'group' is a TDMS option: a CSV reader never sees it
    ts = read_force_file(path, "csv", sample_rate_hz=100.0, group="ignored", time_column=None)
    direct = read_force_csv(path, sample_rate_hz=100.0)
    np.testing.assert_array_equal(ts.time, direct.time)
    np.testing.assert_array_equal(ts["Fz"], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(np.diff(ts.time), 0.01)


def test_an_unknown_force_format_is_a_one_line_error_naming_the_file(tmp_path):
    with pytest.raises(DataError) as error:
        read_force_file(tmp_path / "plates.xls", "xls")
    assert "plates.xls" in str(error.value) and "'xls'" in str(error.value)
    assert "\n" not in str(error.value)
