"""LabVIEW .lvm reader: real files from lvm_read's test data and hand-made bad inputs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.lvm import format_lvm, read_lvm
from tests.conftest import external_file

DATA = Path(__file__).parent / "data"
LVM = "lvm_read-testdata/"


def _data_lines(path: Path) -> list[list[str]]:
    """Data rows of a one-segment file, split on tabs (an independent path: plain text)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    end = [i for i, line in enumerate(lines) if line.startswith("***End_of_Header***")][-1]
    return [line.split("\t") for line in lines[end + 2 :] if line.strip("\t ")]


@pytest.mark.external
def test_short_lvm_decimal_commas_and_multi_headings():
    path = external_file(LVM + "short.lvm")
    ts = read_lvm(path)
    assert ts.channels == ["Excitation (Trigger)", "Response (Trigger)"]
    assert ts.units == {"Excitation (Trigger)": "Newtons", "Response (Trigger)": "m/s^2"}
    rows = _data_lines(path)
    expected = np.array([[float(f.replace(",", ".")) for f in row[1:3]] for row in rows])
    np.testing.assert_array_equal(ts["Excitation (Trigger)"], expected[:, 0])
    np.testing.assert_array_equal(ts["Response (Trigger)"], expected[:, 1])
    assert ts["Excitation (Trigger)"][0] == 0.914018
    # X_Columns No: t = X0 + i * Delta_X, Delta_X = 3,906250E-5 (decimal comma in the header too).
    np.testing.assert_allclose(ts.time, np.arange(10) * 3.90625e-5, rtol=0, atol=1e-15)
    assert ts.info["header"]["Decimal_Separator"] == ","


@pytest.mark.external
def test_trailing_newline_variant_reads_the_same():
    a = read_lvm(external_file(LVM + "short.lvm"))
    b = read_lvm(external_file(LVM + "short_new_line_end.lvm"))
    np.testing.assert_array_equal(a["Response (Trigger)"], b["Response (Trigger)"])


@pytest.mark.external
def test_multi_time_column_reads_one_time_base():
    ts = read_lvm(external_file(LVM + "multi_time_column.lvm"))
    assert ts.channels == ["Voltage", "Acceleration"]
    np.testing.assert_array_equal(ts.time, [0.0, 1.953125e-5, 3.90625e-5])
    np.testing.assert_array_equal(ts["Acceleration"], [0.532608, 0.502991, 0.467541])
    assert ts.units["Voltage"] == "Volts"


@pytest.mark.external
def test_no_decimal_separator_tag_defaults_to_point_and_multi_x():
    path = external_file(LVM + "no_decimal_separator.lvm")
    ts = read_lvm(path)
    rows = _data_lines(path)
    assert ts.channels == ["ax", "ay", "az"]
    np.testing.assert_array_equal(ts["az"], [float(r[5]) for r in rows])
    np.testing.assert_array_equal(ts.time, [0.0, 0.00025, 0.0005, 0.00075])


@pytest.mark.external
def test_comment_column_is_kept_as_text():
    ts = read_lvm(external_file(LVM + "with_comments.lvm"))
    assert ts.info["comments"][:2] == ["LOST COMMUNICATION", "OK"]
    assert ts["Volume (ml)"][1] == 89.8214
    assert ts.time[-1] == 9.723275


@pytest.mark.external
def test_empty_fields_become_nan_and_notes_are_read():
    ts = read_lvm(external_file(LVM + "with_empty_fields.lvm"))
    assert ts.info["notes"] == ["X values guaranteed valid only for Dev0/Ai0"]
    assert np.isnan(ts["Untitled"]).all()
    np.testing.assert_array_equal(ts["Dev0/Ai0"], ts["Dev0/Ai0 1"])
    assert ts["Dev0/Ai2"][0] == 7.254639
    assert ts.info["delta_x_s"]["Untitled"] == 1.0
    assert ts.info["delta_x_s"]["Dev0/Ai0"] == 0.001


@pytest.mark.external
def test_long_single_header_file_holds_more_rows_than_samples_declared():
    path = external_file(LVM + "long_single_header_multi_ch.lvm")
    ts = read_lvm(path)
    assert ts.n_samples == len(_data_lines(path)) == 16384
    assert ts.info["samples_declared"]["F"] == 8192
    assert ts.units["F"] == "g"
    np.testing.assert_allclose(np.diff(ts.time), 0.000977)


@pytest.mark.external
def test_reading_writes_nothing_beside_the_data(external_data):
    folder = external_data / "lvm_read-testdata"
    before = sorted(os.listdir(folder))
    for name in before:
        if name.endswith(".lvm"):
            read_lvm(folder / name)
    assert sorted(os.listdir(folder)) == before


def test_hand_made_file_with_comma_decimals_one_x_column_and_empty_field():
    ts = read_lvm(DATA / "plate_comma_one.lvm")
    np.testing.assert_array_equal(ts.time, [0.0, 0.001, 0.002, 0.003])
    assert ts["Fz1"][1] == -0.25
    assert np.isnan(ts["Fz1"][2])
    assert ts.info["comments"] == ["", "sync", "", ""]
    assert ts.info["first_data_line"] == 23
    assert ts.info["notes"] == ["plate 1 only"]


def test_written_file_round_trips_with_decimal_commas(tmp_path):
    time = np.arange(5) / 1000.0
    channels = {"Fz1": np.array([0.0, -1.25, 2.5, 3.000001, -4.0]), "Mx1": np.linspace(0, 1, 5)}
    path = tmp_path / "out.lvm"
    path.write_text(format_lvm(time, channels, decimal_separator=","))
    assert "-1,250000" in path.read_text()
    ts = read_lvm(path)
    np.testing.assert_array_equal(ts["Fz1"], channels["Fz1"])
    np.testing.assert_allclose(ts.time, time, atol=1e-15)


def _base(
    tmp_path: Path,
    *,
    body: str | None = None,
    names: str = "X_Value\tFz1\tFz2\tComment",
    x: str = "One",
) -> Path:
    header = (
        "LabVIEW Measurement\t\nWriter_Version\t2\nSeparator\tTab\nDecimal_Separator\t.\n"
        f"X_Columns\t{x}\n***End_of_Header***\t\n\t\nChannels\t2\t\t\nY_Unit_Label\tVolts\tVolts\t\n"
        "X0\t0\t0\t\nDelta_X\t0.001\t0.001\t\n***End_of_Header***\t\t\t\n"
    )
    body = body if body is not None else "0.000\t1.0\t2.0\n0.001\t1.5\t2.5\n0.002\t1.7\t2.7\n"
    path = tmp_path / "bad.lvm"
    path.write_text(header + names + "\n" + body)
    return path


def _error(path: Path) -> str:
    with pytest.raises(DataError) as info:
        read_lvm(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path))
    return message


def test_good_base_file_reads(tmp_path):
    ts = read_lvm(_base(tmp_path))
    np.testing.assert_array_equal(ts["Fz2"], [2.0, 2.5, 2.7])


def test_not_an_lvm_file_is_refused(tmp_path):
    path = tmp_path / "x.lvm"
    path.write_text("time,Fz\n0,1\n")
    assert "line 1" in _error(path)


def test_truncated_header_is_refused(tmp_path):
    path = tmp_path / "t.lvm"
    path.write_text("LabVIEW Measurement\t\nSeparator\tTab\nX_Columns\tNo\n")
    assert "truncated" in _error(path)


def test_truncated_last_line_names_the_line(tmp_path):
    message = _error(_base(tmp_path, body="0.000\t1.0\t2.0\n0.001\t1.5\n"))
    assert "line 15" in message and "truncated" in message


def test_missing_field_in_the_middle_names_the_line(tmp_path):
    message = _error(_base(tmp_path, body="0.000\t1.0\t2.0\n0.001\t1.5\n0.002\t1.7\t2.7\n"))
    assert "line 15" in message and "truncated" not in message


def test_extra_column_is_refused(tmp_path):
    assert "extra column" in _error(_base(tmp_path, body="0.000\t1.0\t2.0\tok\t9\n"))


def test_field_that_is_not_a_number_names_line_and_column(tmp_path):
    message = _error(_base(tmp_path, body="0.000\t1.0\t2.0\n0.001\t1,5\t2.5\n"))
    assert "line 15, column 'Fz1'" in message and "'1,5'" in message


def test_duplicated_column_names_are_refused(tmp_path):
    assert "column 'Fz1'" in _error(_base(tmp_path, names="X_Value\tFz1\tFz1\tComment"))


def test_missing_column_name_is_refused(tmp_path):
    assert "column names" in _error(_base(tmp_path, names="X_Value\tFz1\tComment"))


def test_time_going_backwards_names_the_line(tmp_path):
    message = _error(_base(tmp_path, body="0.000\t1.0\t2.0\n0.002\t1.5\t2.5\n0.001\t1.7\t2.7\n"))
    assert "line 16" in message and "backwards" in message


def test_duplicated_time_names_the_line(tmp_path):
    message = _error(_base(tmp_path, body="0.000\t1.0\t2.0\n0.001\t1.5\t2.5\n0.001\t1.7\t2.7\n"))
    assert "line 16" in message and "duplicated time" in message


def test_inconsistent_delta_x_without_x_column_is_refused(tmp_path):
    path = _base(tmp_path, body="\t1.0\t2.0\n\t1.5\t2.5\n", x="No")
    path.write_text(path.read_text().replace("Delta_X\t0.001\t0.001", "Delta_X\t0.001\t0.002"))
    assert "different Delta_X" in _error(path)


def test_separator_tag_must_match_its_own_line(tmp_path):
    path = _base(tmp_path)
    path.write_text(path.read_text().replace("Separator\tTab", "Separator\tComma"))
    assert "Separator" in _error(path)


def _two_segments(first: dict, second: dict) -> str:
    a = format_lvm(np.arange(3) / 1000.0, first).splitlines()
    b = format_lvm(np.arange(3, 6) / 1000.0, second).splitlines()
    header_end = a.index("***End_of_Header***\t") + 1
    return "\n".join(a) + "\n\n" + "\n".join(b[header_end:]) + "\n"


def test_two_segments_are_concatenated(tmp_path):
    path = tmp_path / "two.lvm"
    path.write_text(
        _two_segments({"Fz1": np.array([1.0, 2.0, 3.0])}, {"Fz1": np.array([4.0, 5.0, 6.0])})
    )
    ts = read_lvm(path)
    assert ts.info["segments"] == 2
    np.testing.assert_array_equal(ts["Fz1"], [1, 2, 3, 4, 5, 6])
    np.testing.assert_allclose(ts.time, np.arange(6) / 1000.0, atol=1e-15)


def test_segments_with_different_columns_are_refused(tmp_path):
    path = tmp_path / "two.lvm"
    path.write_text(_two_segments({"Fz1": np.zeros(3)}, {"Fz2": np.zeros(3)}))
    with pytest.raises(DataError, match="segment columns"):
        read_lvm(path)


def _lvm_files() -> list[Path]:
    from tests.conftest import EXTERNAL_DATA

    files = [DATA / "plate_comma_one.lvm"]
    external = EXTERNAL_DATA / "lvm_read-testdata"
    if external.is_dir():
        files += sorted(external.glob("*.lvm"))
    return files


@pytest.mark.parametrize("path", _lvm_files(), ids=lambda p: p.name)
def test_fast_and_line_by_line_parsers_agree(path, monkeypatch):
    import pipeline.io.lvm as lvm

    fast = read_lvm(path)
    monkeypatch.setattr(lvm, "_fast_block", lambda *args, **kwargs: None)
    slow = read_lvm(path)
    assert fast.channels == slow.channels
    np.testing.assert_array_equal(fast.time, slow.time)
    for name in fast.channels:
        np.testing.assert_array_equal(fast[name], slow[name])
    assert fast.info["comments"] == slow.info["comments"]


def test_the_fast_parser_is_used_on_a_clean_file(tmp_path, monkeypatch):
    import pipeline.io.lvm as lvm

    used = []
    original = lvm._fast_block
    monkeypatch.setattr(
        lvm,
        "_fast_block",
        lambda *a, **k: used.append(original(*a, **k) is not None) or original(*a, **k),
    )
    read_lvm(DATA / "plate_comma_one.lvm")
    assert used == [True]
