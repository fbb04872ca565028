"""TDMS reader: npTDMS test files (DAQmx raw scaling, big-endian, several groups) and bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.tdms import read_tdms
from tests.conftest import external_file

TDMS = "nptdms-testdata/"


@pytest.mark.external
def test_daqmx_raw_int16_is_scaled_to_volts():
    ts = read_tdms(external_file(TDMS + "raw1.tdms"))
    assert ts.info["group"] == "Layer Data"
    assert len(ts.channels) == 7
    # npTDMS's own test expects these first scaled values (10 V / 32767 per count).
    np.testing.assert_allclose(ts["First  Channel"][:2], [-0.18402661, 0.14801477], rtol=1e-7)
    assert ts.unit("First  Channel") == "Volts"
    assert ts.sample_rate_hz == pytest.approx(50_000.0)
    assert ts.n_samples == 2000


@pytest.mark.external
def test_big_endian_file_at_1khz():
    ts = read_tdms(external_file(TDMS + "big_endian.tdms"))
    assert ts.channels == ["Amplitude sweep", "Phase sweep"]
    assert ts.n_samples == 3500
    np.testing.assert_allclose(np.diff(ts.time), 0.001)


@pytest.mark.external
def test_several_groups_need_a_group_name():
    path = external_file(TDMS + "Digital_Input.tdms")
    with pytest.raises(DataError, match=r"forces\.tdms_group"):
        read_tdms(path)
    ts = read_tdms(path, group="07/09/2012 06:58:23 PM - Digital Input - All Data")
    assert ts.n_samples == 20000
    assert ts.sample_rate_hz == pytest.approx(2000.0)
    with pytest.raises(DataError, match="no group 'Forces'"):
        read_tdms(path, group="Forces")


def _write(path, channels):
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(str(path)) as writer:
        writer.write_segment(
            [
                ChannelObject("Forces", name, data, properties=props)
                for name, data, props in channels
            ]
        )


def test_written_force_channels_round_trip(tmp_path):
    path = tmp_path / "plates.tdms"
    values = np.linspace(-1, 1, 500)
    props = {"wf_increment": 0.001, "wf_start_offset": 0.0, "unit_string": "V"}
    _write(path, [("Fz1", values, props), ("Trigger", values * 0 + 5, props)])
    ts = read_tdms(path)
    np.testing.assert_array_equal(ts["Fz1"], values)
    assert ts.sample_rate_hz == pytest.approx(1000.0)
    assert ts.unit("Fz1") == "V"


def test_channels_of_different_lengths_are_refused(tmp_path):
    path = tmp_path / "bad.tdms"
    props = {"wf_increment": 0.001}
    _write(path, [("Fz1", np.zeros(500), props), ("Fz2", np.zeros(499), props)])
    with pytest.raises(DataError, match=r"channel 'Fz2'.*mismatched stream lengths"):
        read_tdms(path)


def test_channels_at_different_rates_are_refused(tmp_path):
    path = tmp_path / "bad.tdms"
    _write(
        path,
        [
            ("Fz1", np.zeros(500), {"wf_increment": 0.001}),
            ("Fz2", np.zeros(500), {"wf_increment": 0.0005}),
        ],
    )
    with pytest.raises(DataError, match="inconsistent rates"):
        read_tdms(path)


def test_missing_increment_is_refused(tmp_path):
    path = tmp_path / "bad.tdms"
    _write(path, [("Fz1", np.zeros(5), {})])
    with pytest.raises(DataError, match="sample rate is unknown"):
        read_tdms(path)


def test_garbage_is_one_line(tmp_path):
    path = tmp_path / "bad.tdms"
    path.write_bytes(b"TDSm" + b"\x00" * 20)
    with pytest.raises(DataError) as info:
        read_tdms(path)
    assert "\n" not in str(info.value)


def test_a_truncated_file_is_refused_in_one_line_without_nptdms_log_output(tmp_path, capfd):
    # npTDMS reads a cut-off file "to the end" and logs warnings on stderr through its
    # own console handler; the technician must see one line naming the file instead.
    path = tmp_path / "plates.tdms"
    props = {"wf_increment": 0.001, "unit_string": "V"}
    _write(path, [(f"Fz{i}", np.linspace(0, 1, 2000), props) for i in (1, 2)])
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 3000])
    with pytest.raises(DataError, match="truncated file") as info:
        read_tdms(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    assert capfd.readouterr().err == ""
    np.testing.assert_array_equal(read_tdms(_complete(tmp_path))["Fz1"], np.linspace(0, 1, 10))


def _complete(tmp_path):
    path = tmp_path / "ok.tdms"
    _write(path, [("Fz1", np.linspace(0, 1, 10), {"wf_increment": 0.001})])
    return path
