"""ATI ``.cal`` calibration files: the user-axis matrix, and one-line problems."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.ati_calibration import read_ati_calibration

DATA = Path(__file__).parent / "data"


def test_ati_calibration_file_user_axis_rows():
    matrix, torque_unit = read_ati_calibration(DATA / "ati_nano17.cal")
    assert torque_unit == "N·mm"
    assert matrix.shape == (6, 6)
    np.testing.assert_array_equal(
        matrix[0], [0.00312, 0.01953, 0.05021, -1.57042, 0.01286, 1.55113]
    )
    np.testing.assert_array_equal(matrix[5, :2], [0.26602, 7.62105])


def test_ati_calibration_problems_are_one_line(tmp_path):
    bad = tmp_path / "bad.cal"
    bad.write_text(
        (DATA / "ati_nano17.cal").read_text().replace('<UserAxis Name="Tz"', '<Other Name="Tz"')
    )
    with pytest.raises(DataError, match="no UserAxis row 'Tz'"):
        read_ati_calibration(bad)
    bad.write_text(
        (DATA / "ati_nano17.cal").read_text().replace('ForceUnits="N"', 'ForceUnits="lbf"')
    )
    with pytest.raises(DataError, match="ForceUnits must be N"):
        read_ati_calibration(bad)
    bad.write_text("<FTSensor><Calibration>")
    with pytest.raises(DataError, match="line 1"):
        read_ati_calibration(bad)
