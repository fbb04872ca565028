"""C3D reader: analog scaling, TYPE-2/TYPE-4 platforms against ezc3d and against each other."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.c3d import read_c3d
from pipeline.physics.forceplate import c3d_platform_forces
from tests.conftest import external_file

BTK = "btkdata-forceplates/"
CASES = [
    BTK + "others_Gait.c3d",
    BTK + "sample10_TYPE-2.C3D",
    BTK + "sample10_TYPE-4.C3D",
    BTK + "sample10_type-4a.c3d",
    BTK + "sample01_Eb015pi.c3d",
    BTK + "sample02_pc_real.c3d",  # ORIGIN stored positive (Vicon)
    "ezc3d-testfiles/BTS.c3d",  # vertical is y
    "ezc3d-testfiles/Qualisys.c3d",  # first frame 705, SCALE -1
]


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


@pytest.mark.parametrize("name", CASES)
@pytest.mark.external
def test_platform_forces_match_ezc3d(name):
    import ezc3d

    path = external_file(name)
    analogs, platforms = read_c3d(path)
    reference = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]
    assert len(platforms) == len(reference)
    for platform, ref in zip(platforms, reference):
        ours = c3d_platform_forces(analogs, platform, min_fz_n=20.0)
        np.testing.assert_allclose(ours["force"], ref["force"].T, atol=1e-6)
        loaded = ours["cop_valid"]
        np.testing.assert_allclose(
            ours["cop"][loaded], ref["center_of_pressure"].T[loaded] / 1000.0, atol=1e-9
        )
        up = -platform.rotation[:, 2]  # C3D plate z points into the plate
        np.testing.assert_allclose(
            ours["free_moment"][loaded, None] * up, ref["Tz"].T[loaded] / 1000.0, atol=1e-9
        )


@pytest.mark.external
def test_sample10_type2_and_type4_give_the_same_forces():
    a2, (p2,) = read_c3d(external_file(BTK + "sample10_TYPE-2.C3D"))
    a4, (p4,) = read_c3d(external_file(BTK + "sample10_TYPE-4.C3D"))
    assert (p2.type, p4.type) == (2, 4)
    # The same ADC counts, described twice: per-channel SCALE ratios are constant.
    raw2 = np.column_stack([a2[c] for c in p2.channels])
    raw4 = np.column_stack([a4[c] for c in p4.channels])
    moving = np.abs(raw4) > 1.0
    ratio = raw2[moving.all(axis=1)] / raw4[moving.all(axis=1)]
    np.testing.assert_allclose(ratio, np.broadcast_to(ratio[0], ratio.shape), rtol=1e-5)
    f2 = c3d_platform_forces(a2, p2, min_fz_n=20.0)
    f4 = c3d_platform_forces(a4, p4, min_fz_n=20.0)
    peak = np.abs(f4["force"]).max()
    assert 380.0 < peak < 400.0
    # TYPE-2 keeps only the sensitivity matrix's diagonal: the plates' cross-talk
    # (< 2 % here) is the whole difference.
    assert np.abs(f2["force"] - f4["force"]).max() < 0.025 * peak
    loaded = f2["cop_valid"] & f4["cop_valid"] & (f4["force"][:, 2] > 100.0)
    assert loaded.sum() > 500
    assert (
        np.abs(f2["cop"][loaded] - f4["cop"][loaded]).max() < 0.025
    )  # m, on a 0.46 x 0.51 m plate


@pytest.mark.external
def test_vicon_positive_origin_is_flipped():
    _, platforms = read_c3d(external_file(BTK + "sample10_TYPE-4.C3D"))
    assert platforms[0].origin_m[2] == pytest.approx(-0.0375)


@pytest.mark.external
def test_plates_in_volts_are_not_taken_for_forces():
    analogs, platforms = read_c3d(external_file("ezc3d-testfiles/Qualisys.c3d"))
    assert analogs.unit(platforms[0].channels[3]) == "Nmm"
    analogs.units[platforms[0].channels[3]] = "V"  # as a file whose plate channels hold volts
    with pytest.raises(DataError, match="moment unit 'v'"):
        c3d_platform_forces(analogs, platforms[0], min_fz_n=20.0)


@pytest.mark.external
@pytest.mark.parametrize(
    ("name", "plate_type"),
    [("ezc3d-testfiles/Kistler.c3d", 3), ("ezc3d-testfiles/FP_Type1.c3d", 1)],
)
def test_other_plate_types_are_listed_but_refused(name, plate_type):
    analogs, platforms = read_c3d(external_file(name))
    assert platforms[0].type == plate_type
    assert analogs.sample_rate_hz > 0
    with pytest.raises(DataError, match=f"TYPE-{plate_type}"):
        c3d_platform_forces(analogs, platforms[0], min_fz_n=20.0)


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


def test_our_plates_written_as_type4_read_back_to_the_same_reaction(tmp_path):
    import ezc3d

    from pipeline.io.c3d import write_type4_c3d
    from pipeline.physics.forceplate import bias_signal
    from pipeline.settings import load_settings
    from pipeline.trial import load_trial
    from pipeline.workflow.forces import load_trial_forces, read_force_file
    from tests.physics.plate_fixtures import write_trial

    trial = load_trial(write_trial(tmp_path / "t"))
    ours = load_trial_forces(trial, load_settings())
    raw = read_force_file(trial)
    plates = []
    for plate in trial.plates:
        volts = np.column_stack(
            [raw[plate.channels[c]] for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
        )
        bias, _ = bias_signal(volts, raw.time, bias_window_s=plate.bias_window_s)
        plates.append((plate, volts - bias))
    out = tmp_path / "plates.c3d"
    write_type4_c3d(out, raw.time, plates)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "plates.c3d",
        "t",
    ]  # no temporary left behind
    reference = ezc3d.c3d(str(out), extract_forceplat_data=True)["data"]["platform"]
    analogs, platforms = read_c3d(out)
    assert [p.type for p in platforms] == [4, 4]
    np.testing.assert_allclose(platforms[0].origin_m, [0.0, 0.0, -0.005])
    for mine, ref, platform in zip(ours, reference, platforms):
        loaded = np.isfinite(mine["cop"][:, 0])
        # float32 storage of volts and CAL_MATRIX: ~1e-7 relative.
        np.testing.assert_allclose(ref["force"].T, mine["force"], atol=1e-6)
        np.testing.assert_allclose(
            ref["center_of_pressure"].T[loaded] / 1000.0, mine["cop"][loaded], atol=1e-7
        )
        np.testing.assert_allclose(
            ref["Tz"].T[loaded, 1] / 1000.0, mine["free_moment"][loaded], atol=1e-8
        )
        back = c3d_platform_forces(analogs, platform, min_fz_n=0.3)
        np.testing.assert_allclose(back["force"], mine["force"], atol=1e-6)
        np.testing.assert_allclose(back["cop"][loaded], mine["cop"][loaded], atol=1e-7)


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
