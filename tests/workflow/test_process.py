"""End-to-end processing of a simulated two-step BSLIP grounded run with known truth.

The gait is built here (not read from the synthetic trials): a
bipedal spring-mass model (paper eqs. 1-2) started at a symmetric lower turning
point of leg A on plate 1; the swing leg B touches down on plate 2 at a fixed
aperture ``phi0`` (paper section 2.3.1); the motion before t = 0 is the
time-mirror of the motion after it. Toe tips follow the model's feet in stance
and an aperture-controlled swing with a known plateau before TD; the kinematic
CoM is the true CoM plus landmark noise. The stages must return the model's
k, k_hat, psi, GR, alpha0, phi0 and the plateau onset.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from pipeline.errors import DataError
from pipeline.io.segment_table import Segment, SegmentTable
from pipeline.schemas import schema_problems
from pipeline.settings import load_settings
from pipeline.timeseries import TimeSeries
from pipeline.workflow.batch import process_trials
from pipeline.workflow.outputs import FAILED_COLUMNS, STEP_COLUMNS, TRIAL_COLUMNS
from pipeline.workflow.process import PlateGeometry, TrialMeta, process_signals

G = 9.81
MIRROR = np.array([-1.0, 1.0, 1.0, -1.0])


def _orientation(com, foot):
    return math.atan2(com[1] - foot[1], foot[0] - com[0])


def _rhs(feet, k, l0, m):
    def rhs(t, s):
        ax, ay = 0.0, -G
        for f in feet:
            d = s[:2] - f
            length = math.hypot(*d)
            if length < l0:
                force = k * (l0 - length) / m
                ax += force * d[0] / length
                ay += force * d[1] / length
        return [s[2], s[3], ax, ay]

    return rhs


def bslip_two_steps(
    *,
    m=0.2,
    l0=0.1,
    k=118.0,
    phi0_deg=65.0,
    psi=1.5,
    gr=1.5,
    fs=1000.0,
    plateau_s=0.025,
    t_offset=0.3,
    x_offset=0.5,
    force_noise_n=0.002,
    landmark_noise_m=0.0003,
    seed=0,
):
    """Simulated trial: plate forces, CoPs, landmarks on one time base, and the truth."""
    phi0 = math.radians(phi0_deg)
    omega0 = math.sqrt(k / m)
    opts = {"rtol": 1e-11, "atol": 1e-13, "dense_output": True}

    def touchdown(stance_foot):
        def event(t, s):
            return s[1] - l0 * math.sin(_orientation(s, stance_foot) - phi0)

        event.terminal, event.direction = True, -1
        return event

    def takeoff(foot):
        def event(t, s):
            return math.hypot(*(s[:2] - foot)) - l0

        event.terminal, event.direction = True, 1
        return event

    def lowest(t, s):
        return s[3]

    lowest.direction = 1
    fa = np.array([0.0, 0.0])
    s0 = [0.0, l0 - psi * m * G / k, gr * G / omega0, 0.0]
    p1 = solve_ivp(_rhs([fa], k, l0, m), (0, 1), s0, events=touchdown(fa), **opts)
    t_bd, s_bd = p1.t[-1], p1.y[:, -1]
    a = _orientation(s_bd, fa) - phi0
    fb = np.array([s_bd[0] + l0 * math.cos(a), 0.0])
    p2 = solve_ivp(_rhs([fa, fb], k, l0, m), (t_bd, 1), s_bd, events=takeoff(fa), **opts)
    t_ao = p2.t[-1]
    p3 = solve_ivp(
        _rhs([fb], k, l0, m), (t_ao, 1), p2.y[:, -1], events=[touchdown(fb), lowest], **opts
    )
    t_a2d, s_a2d = p3.t[-1], p3.y[:, -1]
    ltp2 = p3.y_events[1][0]
    a = _orientation(s_a2d, fb) - phi0
    fa2 = np.array([s_a2d[0] + l0 * math.cos(a), 0.0])
    p4 = solve_ivp(_rhs([fb, fa2], k, l0, m), (t_a2d, 1), s_a2d, events=takeoff(fb), **opts)
    t_bo = p4.t[-1]
    assert all(p.status == 1 for p in (p1, p2, p3, p4)), "the model gait must complete both stances"
    t_end = t_bo + 0.03  # room for the filters' edge padding after the last take-off
    p5 = solve_ivp(_rhs([fa2], k, l0, m), (t_bo, t_end), p4.y[:, -1], **opts)
    pieces = [(0.0, p1), (t_bd, p2), (t_ao, p3), (t_a2d, p4), (t_bo, p5)]

    def forward_state(t):
        for start, piece in reversed(pieces):
            if t >= start:
                return piece.sol(min(t, piece.t[-1]))
        raise AssertionError

    rel = np.round(np.arange(-t_end, t_end, 1.0 / fs), 12)
    state = np.array([forward_state(t) if t >= 0 else MIRROR * forward_state(-t) for t in rel])
    com2 = state[:, :2]
    n = rel.size

    # stances: (foot, start, end) in model time
    stance = {
        "A": (fa, -t_ao, t_ao),
        "B": (fb, t_bd, t_bo),
        "B_prev": (np.array([-fb[0], 0.0]), -t_bo, -t_bd),
        "A_next": (fa2, t_a2d, np.inf),
        "A_prev": (np.array([-fa2[0], 0.0]), -np.inf, -t_a2d),
    }

    def spring_force(name):
        foot, start, end = stance[name]
        d = com2 - foot
        length = np.hypot(d[:, 0], d[:, 1])
        active = (rel >= start) & (rel <= end) & (length < l0)
        magnitude = np.where(active, k * (l0 - length), 0.0)
        return np.column_stack(
            [magnitude * d[:, 0] / length, magnitude * d[:, 1] / length, np.zeros(n)]
        )

    # toe tips: feet in stance, aperture-controlled swing with a plateau before TD
    def swing_toe(t, stance_foot, phi_start, t_start, t_td, height_start, clearance, ease_in):
        """Toe at aperture phi(t) from the stance leg; height blends to the plateau's, plus a bump.

        ``ease_in`` starts the swing from rest (a toe leaving the ground), else the
        aperture ramps linearly (mid-swing start, mirror-symmetric about t = 0).
        """
        t_plateau = t_td - plateau_s
        s = forward_state(t)
        u = min(max((t - t_start) / (t_plateau - t_start), 0.0), 1.0)
        if ease_in:
            u = u**1.5
        angle = _orientation(s, stance_foot) - (phi_start + (phi0 - phi_start) * u)
        if u >= 1.0:
            length = l0
        else:
            s_p = forward_state(t_plateau)
            height_plateau = s_p[1] - l0 * math.sin(_orientation(s_p, stance_foot) - phi0)
            height = (1 - u) * height_start + u * height_plateau + clearance * math.sin(math.pi * u)
            length = (s[1] - height) / math.sin(angle)
        return np.array([s[0] + length * math.cos(angle), s[1] - length * math.sin(angle)])

    s_ao = forward_state(t_ao)
    phi_a_start = _orientation(s_ao, fb) - _orientation(s_ao, fa)

    def toe_a(t):
        if t <= t_ao:
            return fa
        if t >= t_a2d:
            return fa2
        return swing_toe(t, fb, phi_a_start, t_ao, t_a2d, 0.0, 0.012, True)

    def toe_b(t):
        if t >= t_bd:
            return fb
        return swing_toe(t, fa, 0.0, 0.0, t_bd, 0.012, 0.0, False)

    def mirrored(toe, t):
        p = toe(t) if t >= 0 else toe(-t) * np.array([-1.0, 1.0])
        return np.array([p[0], p[1], 0.0])

    toe_left = np.array([mirrored(toe_a, t) for t in rel])
    toe_right = np.array([mirrored(toe_b, t) for t in rel])
    assert toe_left[:, 1].min() > -1e-9 and toe_right[:, 1].min() > -1e-9, (
        "toes must not enter the ground"
    )

    rng = np.random.default_rng(seed)
    com = np.column_stack([com2, np.zeros(n)])
    shift = np.array([x_offset, 0.0, 0.0])

    def landmark(values):
        return values + shift + rng.normal(0, landmark_noise_m, values.shape)

    kin = {
        "toe_tip_l": landmark(toe_left),
        "toe_tip_r": landmark(toe_right),
        "hip_l": landmark(com + np.array([-0.015, 0.01, -0.01])),
        "hip_r": landmark(com + np.array([-0.015, 0.01, 0.01])),
        "trunk_1": landmark(com + np.array([0.02, 0.005, 0.0])),
        "trunk_2": landmark(com + np.array([-0.02, -0.005, 0.0])),
    }
    time = rel + t_offset
    plates = []
    force_series = []
    for plate_id, name in ((1, "A"), (2, "B")):
        force = spring_force(name)
        foot = np.array([stance[name][0][0], 0.0, 0.0]) + shift
        cop = np.where((force[:, 1] > 0.3)[:, None], foot, np.nan)
        noisy = force + rng.normal(0, force_noise_n, force.shape)
        force_series.append(
            TimeSeries(
                time,
                {
                    "force": noisy,
                    "moment": np.zeros((n, 3)),
                    "cop": cop,
                    "free_moment": np.zeros(n),
                },
            )
        )
        plates.append(PlateGeometry(plate_id, "infer", foot.copy(), (0.09, 0.08)))
    table = SegmentTable((Segment("trunk", "trunk", None, 1.0, 0.0),), "test: trunk only")
    meta = TrialMeta("SIM_T01", "SIM", m, tuple(plates), table)
    weight = m * G
    s_ltp1 = forward_state(0.0)
    rate_deg_s = phi0_deg / (t_bd - plateau_s)
    truth = {
        "k": k,
        "l0": l0,
        "k_hat": k * l0 / weight,
        "psi": [psi, k * (l0 - math.hypot(ltp2[0] - fb[0], ltp2[1])) / weight],
        "gr": [s_ltp1[2] * omega0 / G, ltp2[2] * omega0 / G],
        "td": [-t_ao + t_offset, t_bd + t_offset],
        "to": [t_ao + t_offset, t_bo + t_offset],
        "alpha0_deg": math.degrees(_orientation(forward_state(t_bd), fa) - phi0),
        "phi0_deg": phi0_deg,
        "plateau_rate_deg_s": rate_deg_s,
        "plateau_s": plateau_s,
        "com": com + shift,
        "double_support_s": t_ao - t_bd,
        "previous_takeoff_s": -t_bd + t_offset,  # leg B's previous, off-plate stance ends
        "next_touchdown_s": t_a2d + t_offset,  # leg A's next, off-plate stance starts
    }
    return force_series, TimeSeries(time, kin), meta, truth


TEST_SETTINGS = load_settings()  # the packaged defaults
GAIT = bslip_two_steps()


@pytest.fixture(scope="module")
def processed():
    forces, kinematics, meta, truth = GAIT
    return process_signals(forces, kinematics, meta, settings=TEST_SETTINGS), truth


def test_simulated_gait_returns_its_spring_parameters(processed):
    result, truth = processed
    assert [s["plate"] for s in result.steps] == [1, 2]
    assert [s["leg"] for s in result.steps] == ["left", "right"]
    for i, step in enumerate(result.steps):
        assert step["status"] == "ok"
        # the 0.03 N threshold is reached ~0.25 mm into compression: ~1 % on k
        assert step["k_n_per_m"] == pytest.approx(truth["k"], rel=0.02)
        assert step["l0_m"] == pytest.approx(truth["l0"], rel=0.005)
        assert step["k_hat"] == pytest.approx(truth["k_hat"], rel=0.02)
        assert step["psi"] == pytest.approx(truth["psi"][i], rel=0.01)
        assert step["gr"] == pytest.approx(truth["gr"][i], rel=0.02)
        assert step["touchdown_s"] == pytest.approx(truth["td"][i], abs=0.002)
        assert step["takeoff_s"] == pytest.approx(truth["to"][i], abs=0.002)
    # plate 2's toe lands at speed: kinematic and force TD agree. Plate 1's toe
    # (the time-mirror of an eased lift-off) hovers within the contact band before
    # landing, so the cross-check warns, as it should for such a trajectory.
    assert result.steps[1]["touchdown_check_ok"]
    assert not result.steps[0]["touchdown_check_ok"]
    assert any(w.startswith("plate 1: kinematic toe touch-down differs") for w in result.warnings)


def test_simulated_gait_returns_its_touchdown_angles_and_plateau(processed):
    result, truth = processed
    trial = result.trial
    assert trial["phi0_deg"] == pytest.approx(truth["phi0_deg"], abs=0.5)
    assert trial["alpha0_deg"] == pytest.approx(truth["alpha0_deg"], abs=0.5)
    expected_onset = truth["plateau_s"] + 2.0 / truth["plateau_rate_deg_s"]  # tolerance 2 deg
    assert trial["aperture_plateau_onset_s"] == pytest.approx(expected_onset, abs=0.003)
    assert trial["k_hat_mean"] == pytest.approx(truth["k_hat"], rel=0.02)
    assert trial["double_support_s"] == pytest.approx(truth["double_support_s"], abs=0.004)


def test_grounded_run_is_accepted_with_every_criterion_reported(processed):
    result, _ = processed
    trial = result.trial
    assert trial["aerial_s"] == 0.0
    assert trial["cop_outside_m"] == 0.0
    assert trial["phase_shift_deg"] <= 45.0
    assert trial["accepted"], trial["reject_reasons"]
    assert {c.name for c in result.criteria} == {
        "cop_outside_plate",
        "speed_difference",
        "aerial_phase",
        "phase_shift",
    }


def test_integration_window_excludes_the_off_plate_contacts(processed):
    result, truth = processed
    # the toes' kinematic contacts bound the window from inside, within a few ms
    assert (
        truth["previous_takeoff_s"]
        <= result.trial["window_start_s"]
        < truth["previous_takeoff_s"] + 0.01
    )
    assert (
        truth["next_touchdown_s"] - 0.01 < result.trial["window_end_s"] <= truth["next_touchdown_s"]
    )


def test_fused_com_tracks_the_true_com(processed):
    result, truth = processed
    series = result.series
    fused = series[["com_fused_x_m", "com_fused_y_m", "com_fused_z_m"]].to_numpy()
    inside = series["in_com_window"].to_numpy()
    error = np.linalg.norm(fused - truth["com"], axis=1)
    assert np.max(error[inside]) < 1e-3
    assert result.trial["com_fused_kinematic_rms_m"] < 1e-3


def test_rows_have_the_documented_columns_and_pass_their_schemas(processed):
    result, _ = processed
    steps = pd.DataFrame(result.steps, columns=STEP_COLUMNS)
    trials = pd.DataFrame([result.trial], columns=TRIAL_COLUMNS)
    for frame, schema in ((steps, "steps.schema.json"), (trials, "trials.schema.json")):
        for row in _json_rows(frame):
            assert schema_problems(row, schema) == []


def test_a_cop_outside_its_plate_rejects_the_trial():
    forces, kinematics, meta, _ = GAIT
    small = TrialMeta(
        meta.trial_id,
        meta.animal_id,
        meta.body_mass_kg,
        tuple(
            PlateGeometry(p.id, p.leg, p.origin_m + np.array([0.05, 0, 0]), p.size_m)
            for p in meta.plates
        ),
        meta.segment_table,
    )
    result = process_signals(forces, kinematics, small, settings=TEST_SETTINGS)
    assert not result.trial["accepted"]
    assert result.trial["reject_reasons"].startswith("cop_outside_plate")
    # every CoP sits at the old plate centre, 50 mm from the new one: 5 mm beyond its 45 mm half-length
    assert result.trial["cop_outside_m"] == pytest.approx(0.005, abs=1e-9)


@pytest.mark.parametrize("offset_m", [np.array([46.0, 0, 0]), np.array([0, 0, 5.0])])
def test_a_cop_far_from_its_toe_is_a_plate_geometry_error_not_numbers(offset_m):
    # A plate origin (or sensor depth) typed in mm moves the CoP metres away from the
    # foot; before the check this trial was processed and accepted with NaN k and
    # near-zero apertures, since the CoP is still "inside" the equally wrong plate.
    forces, kinematics, meta, _ = GAIT
    moved = [forces[0], forces[1].with_data({"cop": forces[1]["cop"] + offset_m})]
    geometry = TrialMeta(
        meta.trial_id,
        meta.animal_id,
        meta.body_mass_kg,
        (
            meta.plates[0],
            PlateGeometry(
                meta.plates[1].id,
                meta.plates[1].leg,
                meta.plates[1].origin_m + offset_m,
                meta.plates[1].size_m,
            ),
        ),
        meta.segment_table,
    )
    with pytest.raises(DataError, match=r"plate 2: the CoP lies .* leg lengths from the"):
        process_signals(moved, kinematics, geometry, settings=TEST_SETTINGS)


def test_declared_legs_are_checked_against_the_toe_nearest_the_cop(processed):
    base, _ = processed
    forces, kinematics, meta, _ = GAIT
    inferred = {s["plate"]: s["leg"] for s in base.steps}

    def declared(legs):
        plates = tuple(PlateGeometry(p.id, legs[p.id], p.origin_m, p.size_m) for p in meta.plates)
        return TrialMeta(
            meta.trial_id, meta.animal_id, meta.body_mass_kg, plates, meta.segment_table
        )

    right = process_signals(forces, kinematics, declared(inferred), settings=TEST_SETTINGS)
    assert [s["k_hat"] for s in right.steps] == [s["k_hat"] for s in base.steps]
    swapped = {plate: {"left": "right", "right": "left"}[leg] for plate, leg in inferred.items()}
    # before the check, the swapped declaration took the other leg's toe as the foot at TD/TO
    with pytest.raises(DataError, match=r"plate \d, key 'leg': trial.json gives leg"):
        process_signals(forces, kinematics, declared(swapped), settings=TEST_SETTINGS)


def test_unloaded_plate_is_a_data_error_naming_the_plate():
    forces, kinematics, meta, _ = GAIT
    empty = [forces[0], forces[1].with_data({"force": np.zeros_like(forces[1]["force"])})]
    with pytest.raises(DataError, match="plate 2"):
        process_signals(empty, kinematics, meta, settings=TEST_SETTINGS)


@settings(
    max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(dx=st.floats(-2, 2), dy=st.floats(-0.2, 0.2), dz=st.floats(-1, 1), dt=st.floats(-20, 20))
def test_results_are_invariant_to_translating_the_lab_and_shifting_time(processed, dx, dy, dz, dt):
    base, _ = processed
    forces, kinematics, meta, _ = GAIT
    shift = np.array([dx, dy, dz])
    moved_forces = [TimeSeries(f.time + dt, {**f.data, "cop": f["cop"] + shift}) for f in forces]
    moved_kin = TimeSeries(kinematics.time + dt, {k: v + shift for k, v in kinematics.data.items()})
    moved_meta = TrialMeta(
        meta.trial_id,
        meta.animal_id,
        meta.body_mass_kg,
        tuple(PlateGeometry(p.id, p.leg, p.origin_m + shift, p.size_m) for p in meta.plates),
        meta.segment_table,
    )
    moved = process_signals(moved_forces, moved_kin, moved_meta, settings=TEST_SETTINGS)
    for name in ("k_hat", "psi", "gr", "k_n_per_m", "l0_m", "speed_m_s"):
        for a, b in zip(base.steps, moved.steps):
            assert b[name] == pytest.approx(a[name], rel=1e-6, abs=1e-9), name
    for a, b in zip(base.steps, moved.steps):
        assert b["touchdown_s"] - dt == pytest.approx(a["touchdown_s"], abs=1e-6)
    for name in (
        "alpha0_deg",
        "phi0_deg",
        "phi_leg0_deg",
        "alpha_leg0_deg",
        "phase_shift_deg",
        "aperture_plateau_onset_s",
    ):
        assert moved.trial[name] == pytest.approx(base.trial[name], rel=1e-6, abs=1e-6), name
    assert moved.trial["accepted"] == base.trial["accepted"]


def test_a_second_trial_with_the_same_id_fails_instead_of_overwriting_the_first(tmp_path):
    from pipeline.workflow.batch import collect
    from pipeline.workflow.process import TrialResult

    def result(value):
        series = pd.DataFrame({"time_s": [0.0], "marker": [value]})
        return "ok", TrialResult(
            [{"trial_id": "Q1_T03", "k_hat": value}], {"trial_id": "Q1_T03"}, series, []
        )

    dirs = [tmp_path / "a", tmp_path / "b"]
    batch = collect(dirs, [result(1.0), result(2.0)])
    assert batch.steps["k_hat"].tolist() == [1.0]
    assert batch.series["Q1_T03"]["marker"].tolist() == [1.0]  # the first trial's series is kept
    assert batch.failed["trial_dir"].tolist() == [str(dirs[1])]
    error = batch.failed["error"].iloc[0]
    assert "key 'trial_id'" in error and str(dirs[0]) in error and "\n" not in error


def test_provenance_records_the_sync_offset_and_a_reusable_undistortion_model(tmp_path):
    # Issue 7 "record the offset found" "the fitted model is saved in the
    # output's provenance (never beside the raw data) and can be reused".
    from types import SimpleNamespace

    from pipeline.physics.xray.lwm import fit_local_weighted_mean
    from pipeline.physics.xray.undistort import UndistortionModel, load_undistortion_model
    from pipeline.workflow.batch import collect
    from pipeline.workflow.outputs import ProcessResult, trial_provenance
    from pipeline.workflow.process import TrialResult

    grid = np.stack(np.meshgrid(np.arange(0, 101, 20.0), np.arange(0, 101, 20.0)), -1).reshape(
        -1, 2
    )
    distorted = grid + 1e-4 * (grid - 50.0) * np.hypot(*(grid - 50.0).T)[:, None]
    model = UndistortionModel(
        (101, 101),
        fit_local_weighted_mean(distorted, grid, n_neighbours=12),
        fit_local_weighted_mean(grid, distorted, n_neighbours=12),
        lookup_step_px=0.0,
    )
    kinematics = TimeSeries(
        np.arange(3) / 1000.0, info={"undistortion": {"camera 1": model.to_dict()}, "gaps": {}}
    )
    plate = TimeSeries(np.arange(3) / 1000.0, info={"plate": 1, "sync": {"force_offset_s": 0.0123}})
    synced = SimpleNamespace(
        kinematics=kinematics, forces=[plate], method="trigger", force_offset_s=0.0123,
        trigger_time_s=0.2623, resampling="shift", info={"frame_rate_hz": 1000.0},
    )  # fmt: skip
    trial = SimpleNamespace(trial_id="Q1_T03", trial_dir=tmp_path / "Q1_T03", mirrored=False)
    record = trial_provenance(trial, synced, load_settings())
    assert record["sync"]["force_offset_s"] == 0.0123 and record["sync"]["method"] == "trigger"
    result = TrialResult(
        [], {"trial_id": "Q1_T03"}, pd.DataFrame({"time_s": [0.0]}), [], provenance=record
    )
    batch = collect([trial.trial_dir], [("ok", result)])
    assert isinstance(batch, ProcessResult)
    out = tmp_path / "out"
    from pipeline.workflow.outputs import write_outputs

    write_outputs(batch, out)
    written = json.loads((out / "provenance" / "Q1_T03.json").read_text())
    assert written["sync"]["force_offset_s"] == 0.0123
    model_file = (
        out / "provenance" / written["kinematics"]["undistortion"]["camera 1"]["model_file"]
    )
    reused = load_undistortion_model(model_file)
    points = np.array([[30.0, 70.0], [55.0, 41.0]])
    np.testing.assert_allclose(reused.undistort(points), model.undistort(points), atol=1e-12)


def test_the_filter_design_cutoff_is_recorded_in_the_provenance(processed):
    # default_settings.toml [filter]: "the design cutoff, order and effective order
    # (2 x order) are written into every output" -- the tables hold only the cutoffs.
    from pipeline.physics.filter import design_lowpass

    base, _ = processed
    force = base.provenance["filter"]["force"][0]
    expected = design_lowpass(
        TEST_SETTINGS["filter"]["force_cutoff_hz"], 1000.0, order=TEST_SETTINGS["filter"]["order"]
    )
    assert force["design_cutoff_hz"] == pytest.approx(expected.design_cutoff_hz)
    assert force["design_cutoff_hz"] > TEST_SETTINGS["filter"]["force_cutoff_hz"]
    assert force["effective_order"] == 2 * TEST_SETTINGS["filter"]["order"]
    kinematics = base.provenance["filter"]["kinematics"]
    assert kinematics["cutoff_hz"] == TEST_SETTINGS["filter"]["kinematics_cutoff_hz"]


def test_a_reused_output_folder_keeps_no_series_of_trials_not_in_this_batch(tmp_path):
    from pipeline.workflow.batch import collect
    from pipeline.workflow.outputs import write_outputs
    from pipeline.workflow.process import TrialResult

    def ok(trial_id):
        series = pd.DataFrame({"time_s": [0.0]})
        record = {"trial_id": trial_id, "undistortion_models": {f"{trial_id}.json": {"m": 1}}}
        return "ok", TrialResult([], {"trial_id": trial_id}, series, [], provenance=record)

    out = tmp_path / "out"
    write_outputs(collect([tmp_path / "a", tmp_path / "b"], [ok("A"), ok("B")]), out)
    (out / "series" / "notes.txt").write_text("mine")  # not a pipeline output: kept
    write_outputs(collect([tmp_path / "a"], [ok("A")]), out)
    assert sorted(p.name for p in (out / "series").iterdir()) == ["A.parquet", "notes.txt"]
    assert sorted(p.name for p in (out / "provenance").glob("*.json")) == ["A.json"]
    assert sorted(p.name for p in (out / "provenance" / "undistortion").iterdir()) == ["A.json"]


def test_off_plate_contacts_of_a_noisy_toe_bound_the_integration_window(tmp_path):
    # S2013_T004 (seed 2013, default noise): the left toe's next (off-plate) touch-down
    # at 0.2503 s was lost (toe band set by a noise outlier), so the CoM integration
    # window ran to plate 2's take-off at 0.29 s through an unmeasured contact, plate 2's
    # midstance fell on its take-off and psi came out -98 %.
    from pipeline.synth.trials import SynthOptions, build_trial, trial_rngs
    from pipeline.synth.writers import write_files

    trial = build_trial(
        trial_rngs(2013, 18)[3], trial_id="S2013_T004", animal_id="SQ1",
        options=SynthOptions(), settings=TEST_SETTINGS,
    )  # fmt: skip
    write_files(tmp_path / "S2013_T004", trial.files)
    result = process_trials([tmp_path / "S2013_T004"], settings=TEST_SETTINGS, progress=False)
    assert result.failed.empty, result.failed.to_dict("records")
    row = result.trials.iloc[0]
    next_left_touchdown = trial.truth["generating"]["touchdown_s"][4]
    assert row["window_end_s"] == pytest.approx(next_left_touchdown, abs=0.002)
    assert "kinematic toe touch-down" not in str(row["warnings"])
    for step, stance in zip(result.steps.itertuples(), trial.truth["stances"]):
        assert step.status == "ok"
        assert step.psi == pytest.approx(stance["psi"], rel=0.01)


def test_the_progress_bar_advances_as_each_trial_finishes(tmp_path, monkeypatch):
    # With the serial backend every trial ran inside submit(), before the bar existed:
    # it jumped from 0 to n at the end (a technician saw nothing move for minutes).
    import pipeline.workflow.batch as batch_module

    calls, updates = [], []

    class Bar:
        def __init__(self, *args, **kwargs):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def update(self, n=1):
            updates.append(len(calls))

    def fake_process_one(trial_dir, settings):
        calls.append(trial_dir)
        return "failed", "x"

    monkeypatch.setattr(batch_module, "tqdm", Bar)
    monkeypatch.setattr(batch_module, "process_one", fake_process_one)
    process_trials([tmp_path / "a", tmp_path / "b", tmp_path / "c"], settings=TEST_SETTINGS)
    assert updates == [1, 2, 3]


def test_batch_goes_on_past_a_bad_trial_and_lists_it_in_failed(tmp_path):
    bad = tmp_path / "broken"
    bad.mkdir()
    (bad / "trial.json").write_text("{ not json")
    missing = tmp_path / "missing"
    result = process_trials(
        [bad, missing], settings=TEST_SETTINGS, out_dir=tmp_path / "out", progress=False
    )
    assert list(result.failed.columns) == FAILED_COLUMNS
    assert len(result.failed) == 2 and result.trials.empty and not result.ok
    for error in result.failed["error"]:
        assert "\n" not in error
    assert (
        "trial.json" in result.failed["error"].iloc[0]
        and "line 1" in result.failed["error"].iloc[0]
    )
    written = pd.read_csv(tmp_path / "out" / "failed.csv")
    assert len(written) == 2
    assert list(pd.read_csv(tmp_path / "out" / "steps.csv").columns) == STEP_COLUMNS
    assert list(pd.read_csv(tmp_path / "out" / "trials.csv").columns) == TRIAL_COLUMNS
    for row in _json_rows(result.failed):
        assert schema_problems(row, "failed.schema.json") == []


def _json_rows(frame: pd.DataFrame) -> list[dict]:
    rows = []
    for record in frame.to_dict(orient="records"):
        clean = {}
        for key, value in record.items():
            if isinstance(value, (np.bool_,)):
                value = bool(value)
            elif isinstance(value, (np.integer,)):
                value = int(value)
            elif isinstance(value, (float, np.floating)):
                value = None if math.isnan(value) else float(value)
            clean[key] = value
        rows.append(clean)
    return rows


# ---------------------------------------------------------------- through the real readers


def write_trial_folder(folder, gait, *, trial_id="SIM_T01", travel="+x"):
    """Write the simulated gait as a trial folder: OpenSim .mot ground reactions + a TRC file.

    With ``travel="-x"`` every vector is written rotated by 180 degrees about y, as a
    run towards -x would be recorded; the pipeline must rotate it back.
    """
    import json

    forces, kinematics, meta, _ = gait
    flip = np.diag([-1.0, 1.0, -1.0]) if travel == "-x" else np.eye(3)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "force").mkdir(exist_ok=True)
    (folder / "xray").mkdir(exist_ok=True)
    n = kinematics.n_samples
    fs = 1000.0
    time = np.arange(n) / fs
    columns = {"time": time}
    for plate, series in zip(meta.plates, forces):
        p = f"p{plate.id}_"
        cop = np.nan_to_num(series["cop"], nan=0.0) @ flip
        force = series["force"] @ flip
        for axis, c in enumerate("xyz"):
            columns[f"{p}ground_force_v{c}"] = force[:, axis]
        for axis, c in enumerate("xyz"):
            columns[f"{p}ground_force_p{c}"] = cop[:, axis]
    names = list(columns)
    lines = [
        "sim_grf",
        "version=1",
        f"nRows={n}",
        f"nColumns={len(names)}",
        "inDegrees=yes",
        "endheader",
        "\t".join(names),
    ]
    lines += ["\t".join(f"{columns[c][i]:.9g}" for c in names) for i in range(n)]
    (folder / "force" / "grf.mot").write_text("\n".join(lines) + "\n")
    markers = {
        "toe_tip_l": "tomtL",
        "toe_tip_r": "tomtR",
        "hip_l": "hipL",
        "hip_r": "hipR",
        "trunk_1": "tr1",
        "trunk_2": "tr2",
    }
    header = [
        "PathFileType\t4\t(X/Y/Z)\tsim.trc",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{fs:.2f}\t{fs:.2f}\t{n}\t{len(markers)}\tm\t{fs:.2f}\t1\t{n}",
        "Frame#\tTime\t" + "\t\t\t".join(markers.values()) + "\t\t",
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(markers) + 1)),
        "",
    ]
    rows = []
    for i in range(n):
        cells = [str(i + 1), f"{time[i]:.6f}"]
        for role in markers:
            cells += [f"{v:.9g}" for v in kinematics[role][i] @ flip]
        rows.append("\t".join(cells))
    (folder / "xray" / "points.trc").write_text("\n".join(header + rows) + "\n")
    (folder / "segments.csv").write_text(
        "segment,proximal_role,distal_role,mass_fraction,com_fraction\ntrunk,trunk,,1.0,0\n"
    )
    spec = {
        "schema_version": 1,
        "trial_id": trial_id,
        "animal_id": meta.animal_id,
        "species": "model bird",
        "body_mass_kg": meta.body_mass_kg,
        "direction_of_travel": travel,
        "kinematics": {
            "format": "trc",
            "points_3d": "xray/points.trc",
            "frame_rate_hz": fs,
            "first_frame": 1,
            "length_unit": "m",
        },
        "forces": {
            "format": "mot",
            "file": "force/grf.mot",
            "sample_rate_hz": fs,
            "signal": "lab_grf",
        },
        "plates": [
            {
                "id": plate.id,
                "channels": {
                    "Fx": f"p{plate.id}_ground_force_vx",
                    "Fy": f"p{plate.id}_ground_force_vy",
                    "Fz": f"p{plate.id}_ground_force_vz",
                    "CoPx": f"p{plate.id}_ground_force_px",
                    "CoPy": f"p{plate.id}_ground_force_py",
                    "CoPz": f"p{plate.id}_ground_force_pz",
                },
                "size_m": list(plate.size_m),
                "origin_m": [float(v) for v in plate.origin_m @ flip],
                "leg": "infer",
            }
            for plate in meta.plates
        ],
        "sync": {"method": "offset", "force_offset_s": 0.0},
        "landmarks": {
            "hip_l": "hipL",
            "hip_r": "hipR",
            "toe_tip_l": "tomtL",
            "toe_tip_r": "tomtR",
            "trunk": ["tr1", "tr2"],
        },
        "segment_table": "segments.csv",
    }
    (folder / "trial.json").write_text(json.dumps(spec, indent=2))
    return folder


def _readers_available():
    import importlib.util

    return all(
        importlib.util.find_spec(m) is not None
        for m in (
            "pipeline.trial",
            "pipeline.workflow.forces",
            "pipeline.physics.sync",
            "pipeline.io.trc",
        )
    ) and hasattr(
        __import__("pipeline.workflow.kinematics", fromlist=["load_trial_kinematics"]),
        "load_trial_kinematics",
    )


@pytest.mark.skipif(not _readers_available(), reason="trial/force/kinematics readers not present")
def test_trial_folder_through_the_real_readers_matches_the_signal_path(tmp_path):
    folder = write_trial_folder(tmp_path / "trials" / "SIM_T01", GAIT)
    broken = tmp_path / "trials" / "BROKEN"
    broken.mkdir()
    (broken / "trial.json").write_text('{"schema_version": 1}')
    out = tmp_path / "out"
    result = process_trials([folder, broken], settings=TEST_SETTINGS, out_dir=out, progress=False)
    assert list(result.failed["trial_dir"]) == [str(broken)]
    assert len(result.trials) == 1 and len(result.steps) == 2
    provenance = json.loads((out / "provenance" / "SIM_T01.json").read_text())
    assert provenance["sync"]["force_offset_s"] == 0.0 and provenance["sync"]["method"] == "offset"
    assert "gaps" in provenance["kinematics"]
    _, truth = GAIT[0], GAIT[3]
    direct = process_signals(*GAIT[:3], settings=TEST_SETTINGS)
    for read, computed in zip(result.steps.to_dict(orient="records"), direct.steps):
        assert read["k_n_per_m"] == pytest.approx(computed["k_n_per_m"], rel=1e-3)
        assert read["k_n_per_m"] == pytest.approx(truth["k"], rel=0.02)
    trial = result.trials.iloc[0]
    assert trial["phi0_deg"] == pytest.approx(truth["phi0_deg"], abs=0.5)
    assert bool(trial["accepted"]), trial["reject_reasons"]
    series = pd.read_parquet(out / "series" / "SIM_T01.parquet")
    assert {"com_fused_x_m", "force_p1_y_n", "cop_p2_x_m", "leg_length_p1_m", "phi_deg"} <= set(
        series.columns
    )
    # the series are described in data_schemas/ like the tables
    for row in (series.iloc[0].to_dict(), series.iloc[len(series) // 2].to_dict()):
        row = {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}
        assert schema_problems(row, "series.schema.json") == []
    undocumented = {**row, "k_hat": 1.0}  # the schema is closed: new columns get documented
    assert schema_problems(undocumented, "series.schema.json")
    steps_csv = pd.read_csv(out / "steps.csv")
    assert list(steps_csv.columns) == STEP_COLUMNS and len(steps_csv) == 2
    for row in _json_rows(steps_csv):
        assert schema_problems(row, "steps.schema.json") == []
    for row in _json_rows(
        pd.read_csv(out / "trials.csv", keep_default_na=True).astype(
            {"reject_reasons": object, "warnings": object}
        )
    ):
        row = {
            k: ("" if v is None and k in ("reject_reasons", "warnings", "settings_digest") else v)
            for k, v in row.items()
        }
        assert schema_problems(row, "trials.schema.json") == []


@pytest.mark.skipif(not _readers_available(), reason="trial/force/kinematics readers not present")
def test_trial_run_towards_minus_x_gives_the_same_parameters_as_towards_plus_x(tmp_path):
    forward = write_trial_folder(tmp_path / "trials" / "FWD", GAIT, trial_id="FWD")
    backward = write_trial_folder(tmp_path / "trials" / "BWD", GAIT, trial_id="BWD", travel="-x")
    spec = json.loads((backward / "trial.json").read_text())
    spec["direction_of_travel"] = "-x"
    (backward / "trial.json").write_text(json.dumps(spec))
    result = process_trials([forward, backward], settings=TEST_SETTINGS, progress=False)
    assert result.failed.empty, result.failed.to_dict()
    fwd, bwd = (result.steps[result.steps.trial_id == t] for t in ("FWD", "BWD"))
    for column in ("k_n_per_m", "k_hat", "psi", "gr", "l0_m"):
        np.testing.assert_allclose(
            bwd[column].to_numpy(), fwd[column].to_numpy(), rtol=1e-9, err_msg=column
        )
    trials = result.trials.set_index("trial_id")
    for column in ("alpha0_deg", "phi0_deg", "phi_leg0_deg"):
        assert trials.loc["BWD", column] == pytest.approx(trials.loc["FWD", column], abs=1e-7), (
            column
        )
    assert bool(trials.loc["BWD", "mirrored"]) and not bool(trials.loc["FWD", "mirrored"])


@pytest.mark.skipif(not _readers_available(), reason="trial/force/kinematics readers not present")
def test_a_plus_x_run_labelled_minus_x_fails_naming_the_key_instead_of_mirrored_angles(tmp_path):
    # Before the check this trial was processed and accepted with alpha0 ~ 130 deg and
    # negative apertures (the mirror of a run that needed none).
    folder = write_trial_folder(tmp_path / "trials" / "MISLABEL", GAIT, trial_id="MISLABEL")
    spec = json.loads((folder / "trial.json").read_text())
    spec["direction_of_travel"] = "-x"
    (folder / "trial.json").write_text(json.dumps(spec))
    result = process_trials([folder], settings=TEST_SETTINGS, progress=False)
    assert result.trials.empty
    assert len(result.failed) == 1
    assert "key 'direction_of_travel'" in result.failed.iloc[0]["error"]


# ---------------------------------------------------------------- real data: the ostrich (Rankin et al. 2016)
#
# ../shared/data/external/rankin2016-ostrich/SOURCE.md: one idealised stride of a walk and a run, 200 Hz.
# The *_GRF_ground.mot files hold the CoP in the ground frame (the original *_GRF.mot hold it in the foot's
# body frame, unusable here). No toe landmark: at TD/TO the foot point is the nearest valid CoP. The pelvis
# translation is the kinematic CoM proxy. Body mass: the mean vertical GRF over the record / g (the
# accompanying OpenSim model's 78.6 kg lacks head and neck and is not the animal's mass).

OSTRICH = "rankin2016-ostrich"
# Documented distances between the fused CoM and the pelvis proxy (docs/method.md).
OSTRICH_MAX_RMS_M = 0.035
OSTRICH_MAX_DISTANCE_M = 0.07


def ostrich(gait):
    from pipeline.io.mot import read_mot
    from tests.conftest import external_file

    grf = read_mot(external_file(f"{OSTRICH}/Ostrich_{gait}_GRF_ground.mot"))
    kin = read_mot(external_file(f"{OSTRICH}/Ostrich_{gait}.mot"))
    assert np.allclose(grf.time, kin.time)
    forces, cops = {}, {}
    for leg, prefix in (("right", ""), ("left", "1_")):
        forces[leg] = np.column_stack([grf[f"{prefix}ground_force_v{c}"] for c in "xyz"])
        cops[leg] = np.column_stack([grf[f"{prefix}ground_force_p{c}"] for c in "xyz"])
    pelvis = np.column_stack([kin[f"pelvis_t{c}"] for c in "xyz"])
    return grf.time, forces, cops, pelvis


def ostrich_stages(gait):
    from pipeline.method import com, events, params

    time, forces, cops, pelvis = ostrich(gait)
    total = forces["right"] + forces["left"]
    mass = float(np.mean(total[:, 1]) / G)
    weight = mass * G
    contacts = []
    for plate, leg in ((1, "right"), (2, "left")):
        contacts += events.plate_contacts(
            time,
            forces[leg][:, 1],
            force_threshold_n=0.02 * weight,
            hysteresis_n=0.01 * weight,
            plate=plate,
        )
    phases = events.support_phases(contacts, start_s=time[0], end_s=time[-1])
    # both feet are instrumented over the whole record: every contact is on a "plate"
    fusion = com.fuse_com(
        time, total, pelvis, mass_kg=mass, window=(0, time.size - 1), gravity_m_s2=G
    )
    count = events.contact_count(time, contacts)
    stances = []
    for contact in (c for c in contacts if c.complete):
        leg = "right" if contact.plate == 1 else "left"
        valid = forces[leg][:, 1] > 0.02 * weight
        cop = np.where(valid[:, None], cops[leg], np.nan)
        index = np.flatnonzero(valid)
        foot = cop[index[np.argmin(np.abs(index[None, :] - np.arange(time.size)[:, None]), axis=1)]]
        stance = params.stance_parameters(
            time,
            plate=contact.plate,
            leg=leg,
            touchdown_s=contact.touchdown_s,
            takeoff_s=contact.takeoff_s,
            com=fusion.fused,
            com_velocity=fusion.velocity,
            foot=foot,
            grf=forces[leg],
            single_support=(count == 1) & contact.covers(time),
            mass_kg=mass,
            gravity_m_s2=G,
        )
        length = np.linalg.norm((fusion.fused - foot)[:, :2], axis=1)[contact.covers(time)]
        stances.append((stance, length))
    return fusion, pelvis, phases, stances, mass


@pytest.mark.external
@pytest.mark.parametrize("gait", ["Walk", "Run"])
def test_ostrich_fused_com_stays_near_the_pelvis_proxy(external_data, gait):
    fusion, pelvis, _, _, mass = ostrich_stages(gait)
    distance = np.linalg.norm(fusion.fused - pelvis, axis=1)
    assert fusion.rms_distance_m < OSTRICH_MAX_RMS_M
    assert distance.max() < OSTRICH_MAX_DISTANCE_M
    assert 70.0 < mass < 80.0  # SOURCE.md: 72-74 kg from one step's mean GRF, model 78.6 kg


@pytest.mark.external
def test_ostrich_walk_has_double_support_and_no_aerial_phase(external_data):
    from pipeline.method.criteria import aerial_duration

    _, _, phases, _, _ = ostrich_stages("Walk")
    assert any(p.kind == "double" and p.duration_s > 0.1 for p in phases)
    assert aerial_duration(phases) == 0.0


@pytest.mark.external
def test_ostrich_run_has_aerial_phases_and_fails_that_criterion(external_data):
    from pipeline.method.criteria import aerial_duration, evaluate_criteria, reject_reasons

    _, _, phases, _, _ = ostrich_stages("Run")
    assert not any(p.kind == "double" for p in phases)
    aerial = aerial_duration(phases)
    assert aerial > 0.1  # two flights of ~75 ms
    reasons = reject_reasons(
        evaluate_criteria(
            cop_outside_m=0.0,
            speed_difference_value=0.0,
            aerial_s=aerial,
            phase_shift_value_deg=0.0,
            **{
                k: TEST_SETTINGS["criteria"][k]
                for k in (
                    "cop_margin_m",
                    "max_speed_difference",
                    "max_aerial_s",
                    "max_phase_shift_deg",
                )
            },
        )
    )
    assert len(reasons) == 1 and reasons[0].startswith("aerial_phase")


@pytest.mark.external
@pytest.mark.parametrize("gait", ["Walk", "Run"])
def test_ostrich_virtual_leg_shortens_and_relengthens_so_k_is_positive(external_data, gait):
    _, _, _, stances, _ = ostrich_stages(gait)
    assert stances, "one complete stance (the right foot) in each record"
    for stance, length in stances:
        assert length.min() < stance.l_td_m and length.min() < stance.l_to_m
        assert stance.delta_l_m > 0
        assert stance.k_n_per_m > 0
        assert stance.psi > 1.0 if gait == "Run" else stance.psi > 0.5
    if gait == "Run":
        assert stances[0][0].status == "ok"  # the run's LTP is inside single support


# ---------------------------------------------------------------- synthetic quail trials


def _synth_available():
    import importlib.util

    return _readers_available() and importlib.util.find_spec("pipeline.synth.trials") is not None


@pytest.mark.slow  # the generator's first gait compiles its solver (~30 s on 2 busy cores)
@pytest.mark.skipif(not _synth_available(), reason="synthetic trial generator not present")
# (the generator's "speed_change" variant found no valid draw for seed 3 in 500 attempts at the
# time of writing)
@pytest.mark.parametrize("fail", [None, "aerial", "cop_off_plate", "phase_shift"])
def test_synthetic_quail_trials_return_their_truth(tmp_path, fail):
    import json

    from pipeline.synth.trials import FAIL_CRITERION, SynthOptions, generate_trials

    folders = generate_trials(
        1, 1, tmp_path / "trials", options=SynthOptions(fail=fail), settings=TEST_SETTINGS
    )
    result = process_trials(folders, settings=TEST_SETTINGS, progress=False)
    assert result.ok, result.failed["error"].tolist()
    truth = json.loads((folders[0] / "truth.json").read_text())
    trial = result.trials.iloc[0]
    if fail is None:
        for step, expected in zip(result.steps.itertuples(), truth["stances"]):
            assert step.leg == expected["leg"] and step.plate == expected["plate"]
            assert step.touchdown_s == pytest.approx(expected["touchdown_s"], abs=0.002)
            assert step.k_hat == pytest.approx(expected["k_hat"], rel=0.03)
            assert step.k_n_per_m == pytest.approx(expected["k_n_per_m"], rel=0.03)
            assert step.psi == pytest.approx(expected["psi"], rel=0.01)
            assert step.gr == pytest.approx(expected["gr"], rel=0.02)
            assert step.l0_m == pytest.approx(expected["l0_m"], rel=0.01)
        for name in ("alpha0_deg", "phi0_deg", "phi_leg0_deg", "alpha_leg0_deg"):
            assert trial[name] == pytest.approx(truth["trial"][name], abs=1.0), name
        assert bool(trial["accepted"]) == truth["expected"]["accepted"]
    else:
        assert not bool(trial["accepted"])
        assert FAIL_CRITERION[fail] in trial["reject_reasons"]


@pytest.mark.parametrize(
    "overrides",
    [
        {"com": {"fit_initial_position": True}},
        {"legs": {"plane": "3d"}},
        {"params": {"phase_period": "stride"}},
    ],
)
def test_alternative_settings_give_the_same_spring_parameters(processed, overrides):
    base, truth = processed
    forces, kinematics, meta, _ = GAIT
    other = process_signals(
        forces, kinematics, meta, settings=TEST_SETTINGS.with_overrides(overrides)
    )
    for a, b in zip(base.steps, other.steps):
        # the gait is planar (z = 0) and s0 is well determined: the options change nothing much
        assert b["k_n_per_m"] == pytest.approx(truth["k"], rel=0.02)
        assert b["k_hat"] == pytest.approx(a["k_hat"], rel=0.01)
    if "params" in overrides:
        assert other.trial["phase_shift_deg"] == pytest.approx(
            base.trial["phase_shift_deg"] / 2, abs=1e-9
        )
