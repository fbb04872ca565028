"""The per-trial force dispatcher on synthetic trials with known truth, and its bad-input cases."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.settings import load_settings
from pipeline.trial import load_trial
from pipeline.workflow.forces import force_problems, load_trial_forces
from tests.physics import plate_fixtures as fx

SETTINGS = load_settings()


def _load(folder):
    return load_trial_forces(load_trial(folder), SETTINGS)


def _problems(folder):
    return [str(p) for p in force_problems(load_trial(folder), SETTINGS)[1]]


def test_volts_through_calibration_recover_the_true_reaction(tmp_path):
    plates = _load(fx.write_trial(tmp_path))
    truth = fx.truth(plates[0].time)
    for plate, expected in zip(plates, truth):
        # 6-decimal volts in the file: about 1e-6 V of rounding, times the matrix.
        np.testing.assert_allclose(plate["force"], expected["force"], atol=2e-5)
        loaded = expected["force"][:, 1] > 0.3
        assert np.array_equal(np.isfinite(plate["cop"][:, 0]), loaded)
        np.testing.assert_allclose(plate["cop"][loaded], expected["cop"][loaded], atol=2e-5)
        np.testing.assert_allclose(
            plate["free_moment"][loaded], expected["free_moment"][loaded], atol=1e-6
        )
        assert plate.units == {
            "force": "N",
            "moment": "N·m",
            "cop": "m",
            "free_moment": "N·m",
            "trigger": "Volts",
        }
        assert plate.info["mirrored"] is False and plate.info["calibration"] == "trial.json"
        assert plate["trigger"].max() == 5.0


def test_a_minus_x_trial_is_rotated_about_y(tmp_path):
    spec = fx.trial_spec()
    spec["direction_of_travel"] = "-x"
    plus = _load(fx.write_trial(tmp_path / "plus"))
    minus = _load(fx.write_trial(tmp_path / "minus", spec=spec))
    for p, m in zip(plus, minus):
        np.testing.assert_allclose(m["force"], p["force"] * [-1, 1, -1])
        np.testing.assert_allclose(m["cop"], p["cop"] * [-1, 1, -1])
        np.testing.assert_allclose(m["moment"], p["moment"] * [-1, 1, -1])
        np.testing.assert_allclose(
            m["free_moment"], p["free_moment"]
        )  # about +y, unchanged by the rotation
        assert m.info["mirrored"] is True


def test_bias_and_drift_are_removed_when_asked(tmp_path):
    time, channels = fx.force_channels()
    drifting = dict(channels)
    for name in channels:
        if name != "Trigger":
            drifting[name] = channels[name] + 0.01 * time  # 10 mV/s on every gauge
    folder = fx.write_trial(tmp_path, channels=drifting, time=time)
    plain = _load(folder)
    truth = fx.truth(time)
    assert np.abs(plain[0]["force"] - truth[0]["force"]).max() > 0.05
    settings = SETTINGS.with_overrides({"forceplate": {"remove_drift": True}})
    corrected = load_trial_forces(load_trial(folder), settings)
    for plate, expected in zip(corrected, truth):
        np.testing.assert_allclose(plate["force"], expected["force"], atol=5e-5)
        assert len(plate.info["drift_per_s"]) == 6


def test_ati_cal_file_in_the_folder_gives_the_same_forces_as_the_inline_matrix(tmp_path):
    from pipeline.io.ati_calibration import read_ati_calibration
    from tests.physics.test_forceplate import DATA

    matrix, _ = read_ati_calibration(DATA / "ati_nano17.cal")
    inline = fx.trial_spec(matrices=[matrix, matrix])
    time, channels = fx.force_channels()
    by_file = copy.deepcopy(inline)
    for plate in by_file["plates"]:
        plate["calibration"] = {"file": "force/nano17.cal"}
    a = _load(fx.write_trial(tmp_path / "a", spec=inline, channels=channels, time=time))
    folder = fx.write_trial(tmp_path / "b", spec=by_file, channels=channels, time=time)
    (folder / "force" / "nano17.cal").write_text((DATA / "ati_nano17.cal").read_text())
    b = _load(folder)
    np.testing.assert_allclose(b[1]["force"], a[1]["force"], atol=1e-12)
    assert b[1].info["calibration"].endswith("nano17.cal")


def test_forces_in_millivolts_are_refused_by_range(tmp_path):
    time, channels = fx.force_channels()
    channels = {k: v * 1000.0 if k.endswith("1") else v for k, v in channels.items()}
    problems = _problems(fx.write_trial(tmp_path, channels=channels, time=time))
    assert any("column 'Fz1'" in p and "in mV, not V" in p for p in problems)
    assert not any("column 'Fz2'" in p for p in problems)


def test_calibrated_forces_in_millivolts_are_refused_by_body_weight(tmp_path):
    time = np.arange(2000) / 1000.0
    weight = fx.BODY_MASS_KG * 9.80665
    fz = np.where(
        (time > 0.5) & (time < 0.9), -1.5 * weight * np.sin(np.pi * (time - 0.5) / 0.4), 0.0
    )
    channels = {f"{c}1": np.zeros_like(time) for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")}
    channels["Fz1"] = fz * 1000.0  # a file written in mV by an amplifier set to 1 V/N
    channels["Trigger"] = np.where(time > 0.25, 5.0, 0.0)
    spec = fx.trial_spec()
    spec["forces"]["signal"] = "forces"
    spec["plates"] = spec["plates"][:1]
    spec["plates"][0]["calibration"] = {"torque_unit": "N·mm"}
    folder = fx.write_trial(tmp_path, spec=spec, channels=channels, time=time, unit="N")
    problems = _problems(folder)
    assert any("body weights" in p and "mV" in p for p in problems)


@pytest.mark.parametrize(
    "typed_mass, refused",
    [(fx.BODY_MASS_KG, False), (fx.BODY_MASS_KG * 500.0, True), (fx.BODY_MASS_KG * 10, True)],
)
def test_body_mass_too_large_for_the_forces_is_refused_naming_the_key(
    tmp_path, typed_mass, refused
):
    # A bird under 160 g whose mass is typed in grams (here 105 "kg") passes the
    # 160 kg bound of trial.json; its plates then peak at a tiny fraction of the
    # "body weight". A mass ten times too large is caught the same way.
    assert typed_mass < 160.0
    spec = fx.trial_spec()
    spec["body_mass_kg"] = typed_mass
    problems = _problems(fx.write_trial(tmp_path, spec=spec))
    flagged = [p for p in problems if "key 'body_mass_kg'" in p and "grams" in p]
    assert bool(flagged) == refused, problems
    if not refused:
        assert problems == []


def test_saturated_nan_only_and_missing_values_are_each_reported(tmp_path):
    time, channels = fx.force_channels()
    channels = dict(channels)
    channels["Fx1"] = np.where(time > 0.6, 9.99, channels["Fx1"])
    channels["My2"] = np.full_like(time, np.nan)
    channels["Mz2"] = channels["Mz2"].copy()
    channels["Mz2"][700] = np.nan
    problems = _problems(fx.write_trial(tmp_path, channels=channels, time=time))
    assert any("column 'Fx1'" in p and "saturated" in p for p in problems)
    assert any("column 'My2'" in p and "NaN-only" in p for p in problems)
    # line of sample 700: the LVM's data start at line 24 (one header + segment header + names).
    assert any("line 724, column 'Mz2'" in p and "missing value" in p for p in problems)
    assert len(problems) == len(set(problems)) == 3


def test_declared_rate_disagreeing_with_the_file_names_the_key(tmp_path):
    spec = fx.trial_spec()
    spec["forces"]["sample_rate_hz"] = 1200.0
    problems = _problems(fx.write_trial(tmp_path, spec=spec))
    assert any("key 'forces.sample_rate_hz'" in p and "1000 Hz" in p for p in problems)


def test_missing_plate_column_and_trigger_channel_name_the_keys(tmp_path):
    spec = fx.trial_spec()
    spec["plates"][1]["channels"]["Fz"] = "Fz_two"
    spec["sync"]["trigger_channel"] = "Sync"
    problems = _problems(fx.write_trial(tmp_path, spec=spec))
    assert any("key 'plates[1].channels.Fz'" in p and "'Fz_two'" in p for p in problems)
    assert any("key 'sync.trigger_channel'" in p for p in problems)


def test_bias_window_beyond_the_record_names_the_key(tmp_path):
    spec = fx.trial_spec()
    spec["plates"][0]["bias_window_s"] = [5.0, 5.1]
    problems = _problems(fx.write_trial(tmp_path, spec=spec))
    assert any("key 'plates[0].bias_window_s'" in p for p in problems)


def test_missing_force_file_names_the_key(tmp_path):
    folder = fx.write_trial(tmp_path)
    (folder / "force" / "plates.lvm").unlink()
    with pytest.raises(DataError, match=r"key 'forces\.file'.*not found"):
        _load(folder)


def test_csv_and_tdms_files_go_through_the_same_path(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    time, channels = fx.force_channels()
    reference = _load(fx.write_trial(tmp_path / "lvm", channels=channels, time=time, decimal="."))
    spec = fx.trial_spec("force/plates.csv")
    spec["forces"]["format"] = "csv"
    folder = fx.write_trial(tmp_path / "csv", spec=spec, channels=channels, time=time)
    columns = np.column_stack([time] + [np.round(v, 6) for v in channels.values()])
    header = "time," + ",".join(channels)
    (folder / "force" / "plates.csv").write_text(
        header + "\n" + "\n".join(",".join(f"{x:.6f}" for x in row) for row in columns) + "\n"
    )
    via_csv = _load(folder)
    spec = fx.trial_spec("force/plates.tdms")
    spec["forces"]["format"] = "tdms"
    folder = fx.write_trial(tmp_path / "tdms", spec=spec, channels=channels, time=time)
    with TdmsWriter(str(folder / "force" / "plates.tdms")) as writer:
        writer.write_segment(
            [
                ChannelObject(
                    "Forces",
                    name,
                    np.round(v, 6),
                    properties={"wf_increment": 0.001, "unit_string": "V"},
                )
                for name, v in channels.items()
            ]
        )
    via_tdms = _load(folder)
    for a, b, c in zip(reference, via_csv, via_tdms):
        np.testing.assert_allclose(b["force"], a["force"], atol=1e-9)
        np.testing.assert_allclose(c["force"], a["force"], atol=1e-9)


def test_non_uniform_sampling_names_the_line(tmp_path):
    time, channels = fx.force_channels()
    time = time.copy()
    time[1000:] += 0.0004  # a dropped-and-resumed acquisition: one step of 1.4 ms
    spec = fx.trial_spec()
    spec["forces"]["format"] = "lvm"
    folder = fx.write_trial(tmp_path, spec=spec, channels=channels, time=time)
    # format_lvm writes X_Columns No (time from Delta_X); rewrite with a time column.
    from pipeline.io.lvm import format_lvm

    (folder / "force" / "plates.lvm").write_text(format_lvm(time, channels, x_columns="One"))
    problems = _problems(folder)
    assert any("not uniformly sampled" in p and "line 1024" in p for p in problems), problems


def test_unit_labels_contradicting_the_signal_are_refused(tmp_path):
    from pipeline.io.lvm import format_lvm

    time, channels = fx.force_channels()
    folder = fx.write_trial(tmp_path / "mv", channels=channels, time=time)
    units = {name: "mV" if name == "Fy2" else "Volts" for name in channels}
    (folder / "force" / "plates.lvm").write_text(format_lvm(time, channels, units=units))
    assert any("column 'Fy2'" in p and "labels this channel mV" in p for p in _problems(folder))
    # calibrated forces (N, N·mm) declared as volts would go through the calibration matrix
    units = {name: ("N" if name.startswith("F") else "N·mm") for name in channels}
    units["Trigger"] = "Volts"
    (folder / "force" / "plates.lvm").write_text(format_lvm(time, channels, units=units))
    problems = _problems(folder)
    assert any("column 'Fz1'" in p and "signal is 'volts'" in p for p in problems), problems
    assert any("column 'Mx2'" in p and "'N·mm'" in p for p in problems), problems
    assert not any("'Trigger'" in p for p in problems)
    spec = fx.trial_spec()
    spec["forces"]["signal"] = "forces"
    for plate in spec["plates"]:
        plate["calibration"] = {"torque_unit": "N·mm"}
    folder = fx.write_trial(tmp_path / "forces", spec=spec, channels=channels, time=time)
    problems = _problems(folder)
    assert any("column 'Fx1'" in p and "signal is 'forces'" in p for p in problems)
