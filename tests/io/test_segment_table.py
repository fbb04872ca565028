"""Segment-parameter tables: the built-in one, and one-line problems naming line and column."""

from __future__ import annotations

import pytest

from pipeline.errors import DataError
from pipeline.io.segment_table import load_segment_table


def test_builtin_table_is_complete_labelled_and_sums_to_one():
    table = load_segment_table("builtin:synthetic_quail")
    assert sum(s.mass_fraction for s in table.segments) == pytest.approx(1.0)
    assert {"trunk", "hip_l", "toe_tip_r", "beak_tip"} <= table.roles
    text = open(table.source, encoding="utf-8").read()
    assert "illustrative" in text and "NOT cadaveric" in text


def test_table_whose_fractions_do_not_sum_to_one_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "seg.csv"
    path.write_text(
        "segment,proximal_role,distal_role,mass_fraction,com_fraction\na,hip_l,knee_l,0.5,0.4\n"
    )
    with pytest.raises(DataError, match=r"sum to 0\.5") as info:
        load_segment_table(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("row", "named"),
    [
        ("a,hip_l,knee_l,half,0.4", "line 3, column 'mass_fraction'"),
        ("a,hip_l,knee_l,1.0,1.5", "line 3, column 'com_fraction'"),
    ],
)
def test_bad_row_names_its_line_and_column(tmp_path, row, named):
    path = tmp_path / "seg.csv"
    path.write_text(
        "# comment\nsegment,proximal_role,distal_role,mass_fraction,com_fraction\n" + row + "\n"
    )
    with pytest.raises(DataError, match=named):
        load_segment_table(path)


def test_relative_table_path_resolves_in_the_trial_folder(tmp_path):
    (tmp_path / "seg.csv").write_text(
        "segment,proximal_role,distal_role,mass_fraction,com_fraction\nbody,trunk,,1.0,0\n"
    )
    assert load_segment_table("seg.csv", base_dir=tmp_path).segments[0].distal_role is None
