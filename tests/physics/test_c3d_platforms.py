"""C3D force platforms to ground reactions: TYPE-2/TYPE-4 against ezc3d and against each other."""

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
