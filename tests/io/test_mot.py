"""OpenSim .mot reader: the Rankin et al. (2016) ostrich walk and run, and bad inputs."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from pipeline.constants import GRAVITY_M_S2
from pipeline.errors import DataError
from pipeline.io.mot import read_mot
from pipeline.settings import load_settings
from pipeline.trial import load_trial
from pipeline.workflow.forces import load_trial_forces
from tests.conftest import external_file

OSTRICH = "rankin2016-ostrich/"
MODEL_MASS_KG = 78.6  # OpenSim model without head and neck


def _ostrich_trial(tmp_path, gait):
    """A trial folder around a copy (in tmp) of the ostrich GRF file, both feet as two 'plates'."""
    source = external_file(OSTRICH + f"Ostrich_{gait}_GRF_ground.mot")
    (tmp_path / "force").mkdir(parents=True)
    shutil.copy(source, tmp_path / "force" / source.name)
    plates = []
    for k, prefix in enumerate(("", "1_"), start=1):
        channels = {f"F{a}": f"{prefix}ground_force_v{a}" for a in "xyz"}
        channels.update({f"CoP{a}": f"{prefix}ground_force_p{a}" for a in "xyz"})
        channels.update({f"T{a}": f"{prefix}ground_torque_{a}" for a in "xyz"})
        plates.append({"id": k, "channels": channels, "leg": "right" if k == 1 else "left"})
    spec = {
        "schema_version": 1,
        "trial_id": f"ostrich_{gait.lower()}",
        "animal_id": "ostrich",
        "species": "Struthio camelus",
        "body_mass_kg": 73.0,
        "direction_of_travel": "+x",
        "kinematics": {"format": "trc", "points_3d": None, "frame_rate_hz": 200.0},
        "forces": {
            "format": "mot",
            "file": f"force/{source.name}",
            "sample_rate_hz": 200.0,
            "signal": "lab_grf",
        },
        "plates": plates,
        "sync": {"method": "offset", "force_offset_s": 0.0},
        "landmarks": {"hip_l": "hipL", "hip_r": "hipR", "toe_tip_l": "toeL", "toe_tip_r": "toeR"},
        "segment_table": "builtin:ostrich",
    }
    (tmp_path / "trial.json").write_text(json.dumps(spec))
    return load_trial(tmp_path)


def _mass_over_one_stride(plates) -> float:
    """Mean total vertical GRF over one stride / g.

    The left foot's force is the right's shifted by half a stride, so the sum of
    both over the half stride from right to left touch-down integrates the right
    foot over one full stride.
    """
    right, left = plates
    time = right.time

    def touchdown(fy):
        return time[np.flatnonzero((fy[:-1] <= 20.0) & (fy[1:] > 20.0))[0] + 1]

    t_right, t_left = touchdown(right["force"][:, 1]), touchdown(left["force"][:, 1])
    window = (time >= t_right - 1e-9) & (time < t_left - 1e-9)
    return float((right["force"][window, 1] + left["force"][window, 1]).mean() / GRAVITY_M_S2)


@pytest.mark.external
def test_ostrich_body_mass_agrees_between_walk_and_run(tmp_path):
    settings = load_settings()
    masses = {}
    for gait in ("Walk", "Run"):
        trial = _ostrich_trial(tmp_path / gait, gait)
        masses[gait] = _mass_over_one_stride(load_trial_forces(trial, settings))
    assert abs(masses["Walk"] / masses["Run"] - 1.0) < 0.02
    for mass in masses.values():
        assert 0.9 * MODEL_MASS_KG <= mass <= MODEL_MASS_KG


@pytest.mark.external
def test_ostrich_run_file_reads_with_units_and_cop_in_the_ground_frame(tmp_path):
    ts = read_mot(external_file(OSTRICH + "Ostrich_Run_GRF_ground.mot"))
    assert ts.n_samples == 153
    assert ts.time[0] == -0.035 and ts.time[-1] == pytest.approx(0.725)
    assert ts.unit("ground_force_vy") == "N" and ts.unit("1_ground_force_px") == "m"
    assert ts.unit("ground_torque_y") == "N·m"
    assert ts["1_ground_force_vy"][0] == 1705.4306
    assert 1890 < ts["ground_force_vy"].max() < 1900
    plates = load_trial_forces(_ostrich_trial(tmp_path, "Run"), load_settings())
    left = plates[1]
    assert left["cop"][0, 1] == 0.0  # ground plane y = 0 in the _ground files
    assert np.isnan(plates[0]["cop"][0]).all()  # right foot unloaded at the start


@pytest.mark.external
def test_ostrich_kinematics_file_reads_in_degrees():
    ts = read_mot(external_file(OSTRICH + "Ostrich_Walk.mot"))
    assert ts.unit("pelvis_tx") == "m"
    assert ts.sample_rate_hz == pytest.approx(200.0)


def _mot(tmp_path, body, header="name\nversion=1\nnRows=3\nnColumns=3\ninDegrees=no\nendheader\n"):
    path = tmp_path / "bad.mot"
    path.write_text(header + "time\tground_force_vx\tground_force_vy\n" + body)
    return path


def test_good_small_file(tmp_path):
    ts = read_mot(_mot(tmp_path, "0.0\t1\t2\n0.005\t1\t3\n0.010\t1\t4\n"))
    np.testing.assert_array_equal(ts["ground_force_vy"], [2, 3, 4])


def test_row_count_disagreeing_with_the_header_is_truncation(tmp_path):
    with pytest.raises(DataError, match=r"key 'nRows'.*truncated"):
        read_mot(_mot(tmp_path, "0.0\t1\t2\n0.005\t1\t3\n"))


def test_missing_endheader(tmp_path):
    path = tmp_path / "bad.mot"
    path.write_text("time\tFy\n0\t1\n")
    with pytest.raises(DataError, match="endheader"):
        read_mot(path)


def test_ragged_line_and_non_number_name_the_line(tmp_path):
    with pytest.raises(DataError, match="line 9"):
        read_mot(_mot(tmp_path, "0.0\t1\t2\n0.005\t1\n0.010\t1\t4\n"))
    with pytest.raises(DataError, match="line 10, column 'ground_force_vy'"):
        read_mot(_mot(tmp_path, "0.0\t1\t2\n0.005\t1\t3\n0.010\t1\tx\n"))


def test_duplicated_time_names_the_line(tmp_path):
    with pytest.raises(DataError, match=r"line 10.*duplicated time"):
        read_mot(_mot(tmp_path, "0.0\t1\t2\n0.005\t1\t3\n0.005\t1\t4\n"))
