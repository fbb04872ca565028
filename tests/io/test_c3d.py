"""C3D reader: analog scaling, platform parameters, truncated and foreign files, the TYPE-4 writer."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.c3d import read_c3d
from tests.conftest import external_file

BTK = "btkdata-forceplates/"


@pytest.mark.external
def test_analog_channels_are_the_raw_counts_times_scale():
    analogs, _ = read_c3d(external_file(BTK + "others_Gait.c3d"))
    lines = external_file(BTK + "others_Gait.anc").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Range")) + 1
    counts = np.array(
        [[float(v) for v in line.split("\t")[1:13]] for line in lines[start:] if line.strip()]
    )
    # OFFSET 0, GEN_SCALE 1, SCALE = -(25 * 20 / 4095) for the plate channels.
    scale = -25.0 * 20.0 / 4095.0
    n = analogs.n_samples
    for j, label in enumerate(
        ["F1X", "F1Y", "F1Z", "M1X", "M1Y", "M1Z", "F2X", "F2Y", "F2Z", "M2X", "M2Y", "M2Z"]
    ):
        np.testing.assert_allclose(analogs[label], counts[:n, j] * scale, rtol=1e-6, atol=1e-6)
    assert analogs.info["sample_rate_hz"] == 1000.0
    assert analogs.unit("M1X") == "Nmm"


@pytest.mark.external
def test_vicon_positive_origin_is_flipped():
    _, platforms = read_c3d(external_file(BTK + "sample10_TYPE-4.C3D"))
    assert platforms[0].origin_m[2] == pytest.approx(-0.0375)


@pytest.mark.external
def test_kistler_file_without_markers_takes_the_analog_rate_parameter():
    analogs, _ = read_c3d(external_file("ezc3d-testfiles/Kistler.c3d"))
    assert analogs.sample_rate_hz == pytest.approx(600.0)
    assert analogs.n_samples == 39690


def test_not_a_c3d_file_is_one_line(tmp_path):
    path = tmp_path / "x.c3d"
    path.write_bytes(b"not a c3d file at all")
    with pytest.raises(DataError) as info:
        read_c3d(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_a_truncated_file_is_refused_naming_the_frames(tmp_path):
    # ezc3d reads a cut-off file up to its end and reports fewer frames; the reader
    # must call it truncated, not hand on a shorter record.
    from pipeline.io.c3d import write_type4_c3d
    from pipeline.trial import load_trial
    from tests.physics.plate_fixtures import write_trial

    trial = load_trial(write_trial(tmp_path / "t"))
    time = np.arange(400) / 1000.0
    plates = [(plate, np.zeros((time.size, 6))) for plate in trial.plates]
    whole = tmp_path / "whole.c3d"
    write_type4_c3d(whole, time, plates)
    assert read_c3d(whole)[0].n_samples == 400
    cut = tmp_path / "cut.c3d"
    data = whole.read_bytes()
    cut.write_bytes(data[: len(data) - 10_000])
    with pytest.raises(DataError, match=r"truncated file: the header declares 400 frames") as info:
        read_c3d(cut)
    assert str(info.value).startswith(str(cut)) and "\n" not in str(info.value)


def test_a_c3d_trial_goes_through_the_dispatcher_like_the_lvm(tmp_path):
    from pipeline.io.c3d import write_type4_c3d
    from pipeline.settings import load_settings
    from pipeline.trial import load_trial
    from pipeline.workflow.forces import load_trial_forces, read_force_file
    from tests.physics.plate_fixtures import force_channels, trial_spec, write_trial

    settings = load_settings()
    time, channels = force_channels()
    lvm_trial = load_trial(write_trial(tmp_path / "lvm", channels=channels, time=time))
    reference = load_trial_forces(lvm_trial, settings)
    raw = read_force_file(lvm_trial)
    spec = trial_spec("force/plates.c3d")
    spec["forces"]["format"] = "c3d"
    spec["sync"] = {"method": "offset", "force_offset_s": 0.0}
    folder = write_trial(tmp_path / "c3d", spec=spec, channels=channels, time=time)
    plates = [
        (p, np.column_stack([raw[p.channels[c]] for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]))
        for p in lvm_trial.plates
    ]
    write_type4_c3d(folder / "force" / "plates.c3d", raw.time, plates)
    via_c3d = load_trial_forces(load_trial(folder), settings)
    for a, b in zip(reference, via_c3d):
        np.testing.assert_allclose(b["force"], a["force"], atol=1e-5)  # float32 volts in the C3D
        np.testing.assert_allclose(b.time, a.time, atol=1e-12)


class _Ezc3dCalled(BaseException):
    """Raised by the patched ezc3d (a BaseException: the reader's ``except Exception`` cannot hide it)."""


def _refuse_ezc3d(monkeypatch):
    # A file whose structure is broken must be refused before ezc3d parses it:
    # ezc3d can spend minutes allocating what a corrupt record declares.
    import ezc3d

    def parse(*args, **kwargs):
        raise _Ezc3dCalled("ezc3d was handed a structurally broken file")

    monkeypatch.setattr(ezc3d, "c3d", parse)


@pytest.mark.external
def test_a_byte_inserted_in_the_parameter_section_is_refused_before_ezc3d(tmp_path, monkeypatch):
    # The reader fuzzing's case: "33" turned into "abc" inside FORCE_PLATFORM:CORNERS
    # shifts every later parameter record by one byte; ezc3d hung on it for ~50 s.
    data = external_file("ezc3d-testfiles/FP_Type3.c3d").read_bytes()
    assert data[6274:6276] == b"33"
    path = tmp_path / "FP_Type3.c3d"
    path.write_bytes(data[:6274] + b"abc" + data[6276:])
    _refuse_ezc3d(monkeypatch)
    with pytest.raises(DataError) as info:
        read_c3d(path)
    message = str(info.value)
    assert message.startswith(f"{path}: parameter section, byte 6210: ")
    assert "'FORCE_PLATFORM:CORNERS'" in message and "inside itself" in message
    assert "\n" not in message


@pytest.mark.external
def test_every_real_c3d_file_passes_the_structure_check(monkeypatch):
    from pipeline.io.c3d import _structure_problem
    from tests.conftest import EXTERNAL_DATA

    files = sorted(p for p in EXTERNAL_DATA.rglob("*") if p.suffix.lower() == ".c3d")
    if not files:
        pytest.skip("no external C3D files on this machine")
    assert {p.name: _structure_problem(p) for p in files} == {p.name: None for p in files}


def _type4_file(tmp_path):
    from pipeline.io.c3d import write_type4_c3d
    from pipeline.trial import load_trial
    from tests.physics.plate_fixtures import write_trial

    trial = load_trial(write_trial(tmp_path / "t"))
    time = np.arange(50) / 1000.0
    path = tmp_path / "plates.c3d"
    write_type4_c3d(path, time, [(plate, np.zeros((time.size, 6))) for plate in trial.plates])
    return path


def _name_length(data, i: int) -> int:
    # A record's first byte: the name's length, negative when the record is locked.
    return data[i] if data[i] < 128 else 256 - data[i]


def _first_parameter_record(data: bytes) -> int:
    # The first record with a positive group number (a parameter, not a group).
    i = (data[0] - 1) * 512 + 4
    while data[i + 1] >= 128:  # a negative (signed) group number: a group record
        n = _name_length(data, i)
        i += 2 + n + int.from_bytes(data[i + 2 + n : i + 4 + n], "little")
    return i


@pytest.mark.parametrize(
    ("corrupt", "expected"),
    [
        (
            lambda d, p: d.__setitem__(0, 200),
            r"header byte 1: the parameter section is said to start at block 200",
        ),
        (
            lambda d, p: d.__setitem__(515, 7),
            r"processor type 7 is not 84 \(Intel\), 85 \(DEC\) or 86 \(MIPS\)",
        ),
        (
            lambda d, p: d.__setitem__(p + 4 + _name_length(d, p), 3),
            r"has data type 3, not -1, 1, 2 or 4",
        ),
        (
            lambda d, p: d.__setitem__(p + 5 + _name_length(d, p), 9),
            r"has 9 dimensions \(at most 7\)",
        ),
        (lambda d, p: d.__setitem__(p + 1, 0), r"group number 0"),
    ],
    ids=["parameter-block-past-the-end", "processor-type", "data-type", "dimensions", "group-zero"],
)
def test_a_broken_header_or_parameter_record_is_one_line_naming_the_problem(
    tmp_path, monkeypatch, corrupt, expected
):
    path = _type4_file(tmp_path)
    data = bytearray(path.read_bytes())
    corrupt(data, _first_parameter_record(bytes(data)))
    path.write_bytes(bytes(data))
    _refuse_ezc3d(monkeypatch)
    with pytest.raises(DataError, match=expected) as info:
        read_c3d(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_a_parameter_declaring_more_data_than_the_section_holds_is_refused(tmp_path, monkeypatch):
    path = _type4_file(tmp_path)
    data = bytearray(path.read_bytes())
    p = _first_parameter_record(bytes(data))
    n_dimensions_at = p + 5 + _name_length(data, p)
    data[n_dimensions_at] = 3  # a 255 x 255 x 255 array of the record's type
    data[n_dimensions_at + 1 : n_dimensions_at + 4] = b"\xff\xff\xff"
    path.write_bytes(bytes(data))
    _refuse_ezc3d(monkeypatch)
    with pytest.raises(DataError, match=r"runs past the end of the parameter section"):
        read_c3d(path)


@pytest.mark.external
@pytest.mark.parametrize("renamed", ["SCALE", "OFFSET"])
def test_analog_channels_without_their_scaling_are_refused_before_ezc3d(
    tmp_path, monkeypatch, renamed
):
    # The reader fuzzing's case: one flipped bit turned ANALOG:SCALE into SCANE, and
    # ezc3d died of a segmentation fault on the file.
    data = bytearray(external_file("ezc3d-testfiles/FP_Type3.c3d").read_bytes())
    # the record: name length, group number 2 (ANALOG in this file), name
    at = data.index(bytes([len(renamed), 2]) + renamed.encode()) + 2
    data[at + 3] ^= 0x02  # "SCALE" -> "SCANE", "OFFSET" -> "OFFQET"
    path = tmp_path / "FP_Type3.c3d"
    path.write_bytes(bytes(data))
    _refuse_ezc3d(monkeypatch)
    with pytest.raises(DataError) as info:
        read_c3d(path)
    assert str(info.value) == (
        f"{path}: parameter 'ANALOG:{renamed}': ANALOG:USED is 16 but there is no ANALOG:{renamed}"
    )
