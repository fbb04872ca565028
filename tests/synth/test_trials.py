"""Synthetic trial folders: deterministic, valid, readable by the pipeline's readers, true to the model."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pipeline.io.segment_table import load_segment_table
from pipeline.method.com import kinematic_com
from pipeline.settings import load_settings
from pipeline.synth.trials import FAIL_CRITERION, SynthOptions, build_trial, trial_rngs
from pipeline.synth.writers import write_files

SETTINGS = load_settings()


def _build(seed=21, index=0, n=1, **options):
    rng = trial_rngs(seed, n)[index]
    return build_trial(
        rng,
        trial_id=f"T{index}",
        animal_id="SQ1",
        options=SynthOptions(**options),
        settings=SETTINGS,
    )


@pytest.fixture(scope="module")
def quiet_trial():
    return _build(noise="off")


@pytest.fixture(scope="module")
def noisy_trial():
    return _build()


@pytest.fixture(scope="module")
def quiet_folder(quiet_trial, tmp_path_factory):
    folder = tmp_path_factory.mktemp("synth") / "T0"
    write_files(folder, quiet_trial.files)
    return folder


def test_same_seed_gives_identical_files():
    a = _build(seed=5, index=1, n=2)
    b = _build(seed=5, index=1, n=3)  # trial i does not depend on the batch size
    assert a.files.keys() == b.files.keys()
    for name in a.files:
        assert a.files[name] == b.files[name], name


def test_different_trials_differ(noisy_trial):
    other = _build(seed=21, index=1, n=2)
    assert other.files["force/plates.lvm"] != noisy_trial.files["force/plates.lvm"]


def test_files_hold_no_timestamps_or_absolute_paths(noisy_trial):
    import re

    text = (
        noisy_trial.files["trial.json"]
        + noisy_trial.files["truth.json"]
        + noisy_trial.files["force/plates.lvm"][:2000]
    )
    assert "/tmp" not in text
    assert set(re.findall(r"\b(?:19|20)\d\d[-/]\d\d[-/]\d\d\b", text)) <= {
        "2012-05-03",
        "2012/05/03",
    }


def test_lvm_writer_matches_the_readers_formatter(noisy_trial):
    from pipeline.io.lvm import format_lvm, read_lvm  # noqa: F401
    from pipeline.synth.writers import lvm_text

    time = np.arange(5) / 1000.0
    channels = {
        "Fx1": np.array([0.1, -0.25, 1e-7, 3.0, -0.0000004]),
        "Trigger": np.array([0, 0, 2.5, 5, 5.0]),
    }
    expected = format_lvm(
        time,
        channels,
        decimal_separator=",",
        x_columns="One",
        date="2012/05/03",
        clock="10:00:00,000",
    )
    assert lvm_text(time, channels) == expected


def test_trial_folder_validates(quiet_folder):
    from pipeline.trial import trial_problems

    trial, problems = trial_problems(quiet_folder)
    assert problems == []
    assert trial.trial_id == "T0"


def test_truth_equals_the_models_parameters_for_a_steady_gait(quiet_trial):
    truth = quiet_trial.truth
    model = truth["model"]
    for stance in truth["stances"]:
        assert stance["k_hat"] == pytest.approx(model["k_hat"], rel=1e-8)
        assert stance["psi"] == pytest.approx(model["psi"], rel=1e-8)
        assert stance["gr"] == pytest.approx(model["gr"], rel=1e-8)
        assert stance["l_td_m"] == pytest.approx(stance["l_to_m"], rel=1e-9)
        assert stance["l0_m"] == pytest.approx(model["rest_length_m"], rel=1e-9)
        assert stance["k_n_per_m"] == pytest.approx(model["stiffness_n_m"], rel=1e-8)
    assert truth["trial"]["phi0_deg"] == pytest.approx(model["phi0_deg"], abs=1e-8)
    assert truth["trial"]["alpha0_deg"] == pytest.approx(model["td_angle_deg"], abs=1e-7)
    assert 1.05 < model["psi"] < 1.71
    assert model["gr"] <= math.sqrt(2 * model["energy_hat"])
    assert truth["expected"] == {"accepted": True, "reject_reasons": []}


def test_truth_parameters_lie_in_the_papers_ranges(noisy_trial):
    model = noisy_trial.truth["model"]
    assert 0.18 <= model["mass_kg"] <= 0.24
    assert 0.4 <= model["speed_m_s"] <= 0.8
    assert model["omega0_rad_s"] == pytest.approx(model["gr"] * 9.81 / model["speed_m_s"])
    assert model["rest_length_m"] == pytest.approx(
        model["k_hat"] * 9.81 / model["omega0_rad_s"] ** 2
    )


def test_segment_com_equals_the_gait_com(quiet_trial):
    skeleton, gait = quiet_trial.skeleton, quiet_trial.gait
    table = load_segment_table("builtin:synthetic_quail")
    com = kinematic_com(skeleton.landmarks, table)
    position, _, _ = gait.com(skeleton.time_s)
    assert np.max(np.abs(com[:, :2] - position)) < 1e-11
    assert np.max(np.abs(com[:, 2])) < 1e-12


def test_com_bias_drifts_the_kinematic_com_only():
    biased = _build(noise="off", com_bias_mm=3.0)
    skeleton, gait = biased.skeleton, biased.gait
    com = kinematic_com(skeleton.landmarks, load_segment_table("builtin:synthetic_quail"))
    position, _, _ = gait.com(skeleton.time_s)
    drift = com[:, 0] - position[:, 0]
    assert drift[0] == pytest.approx(0.0, abs=1e-12)
    assert drift[-1] == pytest.approx(0.003, abs=1e-12)
    assert np.all(np.diff(drift) > 0)
    # the forces (and so the truth) are those of the unbiased trial
    quiet = _build(noise="off")
    assert biased.files["force/plates.lvm"] == quiet.files["force/plates.lvm"]
    assert biased.truth["stances"] == quiet.truth["stances"]


def test_toe_tip_stands_on_the_foot_in_stance_and_the_aperture_is_held_before_touchdown(
    quiet_trial,
):
    gait, skeleton = quiet_trial.gait, quiet_trial.skeleton
    t = skeleton.time_s
    for foot in (2, 3):
        side = skeleton.leg_of_foot[foot]
        toe = skeleton.landmarks[f"toe_tip_{side}"]
        on = (t >= gait.touchdown_s[foot]) & (t < gait.takeoff_s[foot])
        assert np.allclose(toe[on, 0], gait.feet_x_m[foot], atol=1e-12)
        assert np.allclose(toe[on, 1], 0.0, atol=1e-12)
    # virtual aperture CoP1–CoM–toe2 constant (= phi0) over the hold, changing before it
    new, old = 3, 2
    side = skeleton.leg_of_foot[new]
    hold = skeleton.hold_s[new]
    td = gait.touchdown_s[new]
    com, _, _ = gait.com(t)
    toe = skeleton.landmarks[f"toe_tip_{side}"][:, :2]
    foot_old = np.array([gait.feet_x_m[old], 0.0])

    def aperture(i):
        a, b = foot_old - com[i], toe[i] - com[i]
        return math.degrees(math.acos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)))

    held = np.nonzero((t >= td - hold + 1e-9) & (t < td))[0]
    before = np.nonzero((t >= gait.takeoff_s[old - 1]) & (t < td - hold - 0.005))[0]
    assert 18e-3 <= hold <= 30e-3
    assert all(
        aperture(i) == pytest.approx(quiet_trial.truth["model"]["phi0_deg"], abs=1e-9) for i in held
    )
    assert max(abs(aperture(i) - aperture(held[0])) for i in before) > 5.0
    assert np.all(toe[:, 1] >= -1e-12)
    # fixed aperture: the swing leg retracts with the stance leg, so the toe lands nearly at ground
    # speed (the paper's "ground speed matching", section 4.1), much slower than the CoM moves
    i_td = int(np.searchsorted(t, td))
    toe_speed = np.hypot(*(toe[i_td - 1] - toe[i_td - 2])) * 1000.0
    assert toe_speed < np.hypot(*gait.com(np.array([td]))[1][0])


def test_forces_read_back_as_the_exact_ground_reaction_and_cop(quiet_trial, quiet_folder):
    from pipeline.trial import load_trial
    from pipeline.workflow.forces import load_trial_forces

    trial = load_trial(quiet_folder)
    plates = load_trial_forces(trial, SETTINGS)
    gait = quiet_trial.gait
    lead = quiet_trial.truth["generating"]["force_lead_samples"]
    for series, stance in zip(plates, quiet_trial.truth["stances"]):
        kin_time = series.time - lead / 1000.0
        exact = gait.leg_force_n(stance["foot"], kin_time)
        assert np.max(np.abs(series["force"][:, :2] - exact)) < 1e-5  # 6-decimal volts
        assert np.max(np.abs(series["force"][:, 2])) < 1e-5
        valid = np.all(np.isfinite(series["cop"]), axis=1)
        assert valid.sum() > 50
        assert np.max(np.abs(series["cop"][valid] - np.array(stance["cop_m"]))) < 2e-5


def test_trigger_recovers_the_stream_offset(quiet_trial, quiet_folder):
    from pipeline.physics.sync import force_offset_from_spec
    from pipeline.trial import load_trial
    from pipeline.workflow.forces import load_trial_forces

    trial = load_trial(quiet_folder)
    first = load_trial_forces(trial, SETTINGS)[0]
    offset, _ = force_offset_from_spec(
        trial.sync,
        force_time=first.time,
        trigger_values=first["trigger"],
        force_rate_hz=1000.0,
        frame_zero=1,
        frame_rate_hz=1000.0,
        trigger_fraction=0.5,
        source="test",
    )
    assert offset == pytest.approx(
        quiet_trial.truth["generating"]["force_lead_samples"] / 1000.0, abs=1e-12
    )


@pytest.mark.slow
def test_kinematics_reconstruct_the_exact_landmarks(quiet_trial, quiet_folder):
    from pipeline.workflow.kinematics import load_trial_kinematics

    spec = json.loads(quiet_trial.files["trial.json"])
    kin = load_trial_kinematics(
        quiet_folder, spec["kinematics"], spec["landmarks"], settings=SETTINGS
    )
    for role in ("hip_l", "hip_r", "toe_tip_l", "toe_tip_r", "knee_l", "beak_tip"):
        error = kin[role] - quiet_trial.skeleton.landmarks[role]
        assert np.nanmax(np.abs(error)) < 5e-5, role  # 50 µm: undistortion fit + 4-decimal pixels
    trunk = np.mean([kin[f"trunk_{i}"] for i in (1, 2, 3)], axis=0)
    exact = np.mean([quiet_trial.skeleton.landmarks[f"trunk_{i}"] for i in (1, 2, 3)], axis=0)
    assert np.nanmax(np.abs(trunk - exact)) < 5e-5


def test_noise_defaults_are_applied(noisy_trial):
    gen = noisy_trial.truth["generating"]
    assert (
        gen["digitizing_sd_px"] == 0.5
        and gen["force_noise_sd_n"] == 0.002
        and gen["force_drift_n"] == 0.005
    )
    short = [g for g in gen["gaps"] if g["marker"] != "tail"]
    long = [g for g in gen["gaps"] if g["marker"] == "tail"]
    assert len(short) == 3 and all(2 <= g["frames"] <= 5 for g in short)
    assert len(long) == 1 and long[0]["frames"] > SETTINGS["kinematics"]["max_gap_frames"]
    _header, *rows = noisy_trial.files["xray/points2d.csv"].splitlines()
    assert sum(row.count("NaN") for row in rows) == 4 * sum(g["frames"] for g in gen["gaps"])


@pytest.mark.parametrize("kind", sorted(FAIL_CRITERION))
def test_fail_variants_break_exactly_their_criterion(kind):
    trial = _build(seed=8, fail=kind)
    truth = trial.truth
    assert truth["expected"] == {"accepted": False, "reject_reasons": [FAIL_CRITERION[kind]]}
    c = truth["criteria"]
    limits = SETTINGS["criteria"]
    broken = {
        "cop_outside_plate": c["cop_outside_plate_m"] > limits["cop_margin_m"],
        "speed_difference": c["speed_difference"] > limits["max_speed_difference"],
        "aerial_phase": c["aerial_s"] > limits["max_aerial_s"],
        "phase_shift": c["phase_shift_deg"] > limits["max_phase_shift_deg"],
    }
    assert [k for k, v in broken.items() if v] == [FAIL_CRITERION[kind]]


@pytest.mark.parametrize(
    ("kinematics_format", "force_format"), [("dltdv", "csv"), ("xmalab", "tdms"), ("xmalab", "c3d")]
)
def test_other_formats_read_back(tmp_path, kinematics_format, force_format):
    from pipeline.trial import load_trial
    from pipeline.workflow.forces import load_trial_forces

    trial = _build(noise="off", kinematics_format=kinematics_format, force_format=force_format)
    write_files(tmp_path, trial.files)
    plates = load_trial_forces(load_trial(tmp_path), SETTINGS)
    reference = _build(noise="off")
    assert trial.truth["stances"] == reference.truth["stances"]
    for series, stance in zip(plates, trial.truth["stances"]):
        assert float(np.nanmax(series["force"][:, 1])) == pytest.approx(
            float(
                np.nanmax(
                    reference.gait.leg_force_n(stance["foot"], reference.skeleton.time_s)[:, 1]
                )
            ),
            rel=2e-3,
        )
    if kinematics_format == "dltdv":
        from pipeline.io.dltdv import read_dltdv_xypts

        points = read_dltdv_xypts(tmp_path / "xray/xypts.csv")
        assert points.xy.shape[2] == 2 and "tomtL" in points.markers
