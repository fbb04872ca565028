"""OpenSim .trc reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.trc import read_trc

DATA = Path(__file__).parent / "data" / "xray"


def test_header_units_rate_frames_and_missing_cells():
    points = read_trc(DATA / "markers.trc")
    assert points.markers == ["tob", "hipL"]
    assert points.unit == "mm" and points.frame_rate_hz == 1000.0
    assert points.frames.tolist() == [1, 2, 3, 4]
    np.testing.assert_array_equal(points.xyz[0], [[100.0, 80.0, 2.0], [12.5, 30.25, -1.5]])
    assert np.isnan(points.xyz[1, 1]).all()
    np.testing.assert_allclose(points.info["time_s"], [0.0, 0.001, 0.002, 0.003])


def variant(tmp_path: Path, edit) -> Path:
    lines = (DATA / "markers.trc").read_text().splitlines()
    edit(lines)
    path = tmp_path / "bad.trc"
    path.write_text("\n".join(lines) + "\n")
    return path


def set_line(index, text):
    def edit(lines):
        lines[index] = text

    return edit


@pytest.mark.parametrize(
    ("edit", "message", "where"),
    [
        (set_line(0, "Something\t4"), "not a TRC file", "line 1"),
        (
            set_line(2, "1000.00\t1000.00\t4\t2\tinch\t1000.00\t1\t4"),
            "Units must be one of",
            "line 3, column 5",
        ),
        (
            set_line(2, "1000.00\t1000.00\t4\t3\tmm\t1000.00\t1\t4"),
            "2 marker names, NumMarkers says 3",
            "line 4",
        ),
        (
            set_line(2, "fast\t1000.00\t4\t2\tmm\t1000.00\t1\t4"),
            "DataRate must be a number",
            "line 3, column 1",
        ),
        (set_line(4, "\t\tX1\tY1\tZ1\tX2\tY2"), "coordinate labels", "line 5"),
        (set_line(3, "Frame\tTime\ttob\t\t\thipL"), "must start with 'Frame#'", "line 4"),
        (set_line(7, "2\t0.001\t101.0\t81.0"), "truncated row", "line 8"),
        (set_line(7, "2\t0.001\t101.0\t81.0\t1\t2\t3\t4\t5\t6"), "extra cells", "line 8"),
        (
            set_line(7, "2\t0.001\t101.0\t81.0\tx\t1\t2\t3"),
            "not a number: 'x'",
            "line 8, column 5 ('tob_Z')",
        ),
        (lambda lines: lines.pop(), "has 3 data rows, NumFrames says 4", None),
    ],
)
def test_bad_input(tmp_path, edit, message, where):
    with pytest.raises(DataError) as error:
        read_trc(variant(tmp_path, edit))
    assert message in error.value.problem and error.value.where == where
