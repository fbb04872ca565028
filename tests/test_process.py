"""End-to-end processing of a simulated two-step BSLIP grounded run with known truth.

The gait is built here (not read from the synthetic trials of issue 10): a
bipedal spring-mass model (paper eqs. 1-2) started at a symmetric lower turning
point of leg A on plate 1; the swing leg B touches down on plate 2 at a fixed
aperture ``phi0`` (paper section 2.3.1); the motion before t = 0 is the
time-mirror of the motion after it. Toe tips follow the model's feet in stance
and an aperture-controlled swing with a known plateau before TD; the kinematic
CoM is the true CoM plus landmark noise. The stages must return the model's
k, k_hat, psi, GR, alpha0, phi0 and the plateau onset.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from pipeline.com import Segment, SegmentTable
from pipeline.errors import DataError
from pipeline.process import (
    FAILED_COLUMNS,
    STEP_COLUMNS,
    TRIAL_COLUMNS,
    PlateGeometry,
    TrialMeta,
    process_signals,
    process_trials,
)
from pipeline.schemas import schema_problems
from pipeline.settings import load_settings
from pipeline.timeseries import TimeSeries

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
    *, m=0.2, l0=0.1, k=118.0, phi0_deg=65.0, psi=1.5, gr=1.5, fs=1000.0, plateau_s=0.025, t_offset=0.3, x_offset=0.5,
    force_noise_n=0.002, landmark_noise_m=0.0003, seed=0,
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
    p3 = solve_ivp(_rhs([fb], k, l0, m), (t_ao, 1), p2.y[:, -1], events=[touchdown(fb), lowest], **opts)
    t_a2d, s_a2d = p3.t[-1], p3.y[:, -1]
    ltp2 = p3.y_events[1][0]
    a = _orientation(s_a2d, fb) - phi0
    fa2 = np.array([s_a2d[0] + l0 * math.cos(a), 0.0])
    p4 = solve_ivp(_rhs([fb, fa2], k, l0, m), (t_a2d, 1), s_a2d, events=takeoff(fb), **opts)
    t_bo = p4.t[-1]
    assert all(p.status == 1 for p in (p1, p2, p3, p4)), "the model gait must complete both stances"
    pieces = [(0.0, p1), (t_bd, p2), (t_ao, p3), (t_a2d, p4)]

    def forward_state(t):
        for start, piece in reversed(pieces):
            if t >= start:
                return piece.sol(min(t, piece.t[-1]))
        raise AssertionError

    t_end = t_bo + 0.004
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
        return np.column_stack([magnitude * d[:, 0] / length, magnitude * d[:, 1] / length, np.zeros(n)])

    # toe tips: feet in stance, aperture-controlled swing with a plateau before TD
    def swing_toe(t, stance_foot, phi_start, t_start, t_td, length_start_fraction, bump):
        t_plateau = t_td - plateau_s
        s = forward_state(t)
        u = min(max((t - t_start) / (t_plateau - t_start), 0.0), 1.0)
        phi = phi_start + (phi0 - phi_start) * u
        length = l0 * (1 - (1 - length_start_fraction) * (1 - u) - bump * math.sin(math.pi * u))
        angle = _orientation(s, stance_foot) - phi
        return np.array([s[0] + length * math.cos(angle), s[1] - length * math.sin(angle)])

    s_ao = forward_state(t_ao)
    phi_a_start = _orientation(s_ao, fb) - _orientation(s_ao, fa)

    def toe_a(t):
        if t <= t_ao:
            return fa
        if t >= t_a2d:
            return fa2
        return swing_toe(t, fb, phi_a_start, t_ao, t_a2d, 1.0, 0.5)

    def toe_b(t):
        if t >= t_bd:
            return fb
        return swing_toe(t, fa, 0.0, 0.0, t_bd, 0.5, 0.0)

    def mirrored(toe, t):
        p = toe(t) if t >= 0 else toe(-t) * np.array([-1.0, 1.0])
        return np.array([p[0], p[1], 0.0])

    toe_left = np.array([mirrored(toe_a, t) for t in rel])
    toe_right = np.array([mirrored(toe_b, t) for t in rel])
    assert toe_left[:, 1].min() > -1e-9 and toe_right[:, 1].min() > -1e-9, "toes must not enter the ground"

    rng = np.random.default_rng(seed)
    com = np.column_stack([com2, np.zeros(n)])
    shift = np.array([x_offset, 0.0, 0.0])

    def landmark(values):
        return values + shift + rng.normal(0, landmark_noise_m, values.shape)

    kin = {
        "toe_tip_l": landmark(toe_left),
        "toe_tip_r": landmark(toe_right),
        "hip_l": landmark(com + [-0.015, 0.01, -0.01]),
        "hip_r": landmark(com + [-0.015, 0.01, 0.01]),
        "trunk_1": landmark(com + [0.02, 0.005, 0.0]),
        "trunk_2": landmark(com + [-0.02, -0.005, 0.0]),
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
            TimeSeries(time, {"force": noisy, "moment": np.zeros((n, 3)), "cop": cop, "free_moment": np.zeros(n)})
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
        "double_support_s": 2 * (t_ao - t_bd),
    }
    return force_series, TimeSeries(time, kin), meta, truth


TEST_SETTINGS = load_settings().with_overrides(
    {"events": {"force_threshold_n": 0.02, "hysteresis_n": 0.01}}, source="test_process"
)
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
        # the 0.02 N threshold is reached ~0.2 mm into compression: ~1 % on k
        assert step["k_n_per_m"] == pytest.approx(truth["k"], rel=0.02)
        assert step["l0_m"] == pytest.approx(truth["l0"], rel=0.005)
        assert step["k_hat"] == pytest.approx(truth["k_hat"], rel=0.02)
        assert step["psi"] == pytest.approx(truth["psi"][i], rel=0.01)
        assert step["gr"] == pytest.approx(truth["gr"][i], rel=0.02)
        assert step["touchdown_s"] == pytest.approx(truth["td"][i], abs=0.002)
        assert step["takeoff_s"] == pytest.approx(truth["to"][i], abs=0.002)
        assert step["touchdown_check_ok"]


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
    assert {c.name for c in result.criteria} == {"cop_outside_plate", "speed_difference", "aerial_phase", "phase_shift"}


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
        meta.trial_id, meta.animal_id, meta.body_mass_kg,
        tuple(PlateGeometry(p.id, p.leg, p.origin_m + [0.044, 0, 0], p.size_m) for p in meta.plates),
        meta.segment_table,
    )
    result = process_signals(forces, kinematics, small, settings=TEST_SETTINGS)
    assert not result.trial["accepted"]
    assert result.trial["reject_reasons"].startswith("cop_outside_plate")
    assert result.trial["cop_outside_m"] == pytest.approx(0.044 - 0.045 + 0.045, abs=1e-9) or result.trial["cop_outside_m"] > 0


def test_unloaded_plate_is_a_data_error_naming_the_plate():
    forces, kinematics, meta, _ = GAIT
    empty = [forces[0], forces[1].with_data({"force": np.zeros_like(forces[1]["force"])})]
    with pytest.raises(DataError, match="plate 2"):
        process_signals(empty, kinematics, meta, settings=TEST_SETTINGS)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(dx=st.floats(-2, 2), dy=st.floats(-0.2, 0.2), dz=st.floats(-1, 1), dt=st.floats(-20, 20))
def test_results_are_invariant_to_translating_the_lab_and_shifting_time(processed, dx, dy, dz, dt):
    base, _ = processed
    forces, kinematics, meta, _ = GAIT
    shift = np.array([dx, dy, dz])
    moved_forces = [
        TimeSeries(f.time + dt, {**f.data, "cop": f["cop"] + shift}) for f in forces
    ]
    moved_kin = TimeSeries(kinematics.time + dt, {k: v + shift for k, v in kinematics.data.items()})
    moved_meta = TrialMeta(
        meta.trial_id, meta.animal_id, meta.body_mass_kg,
        tuple(PlateGeometry(p.id, p.leg, p.origin_m + shift, p.size_m) for p in meta.plates),
        meta.segment_table,
    )
    moved = process_signals(moved_forces, moved_kin, moved_meta, settings=TEST_SETTINGS)
    for name in ("k_hat", "psi", "gr", "k_n_per_m", "l0_m", "speed_m_s"):
        for a, b in zip(base.steps, moved.steps):
            assert b[name] == pytest.approx(a[name], rel=1e-6, abs=1e-9), name
    for a, b in zip(base.steps, moved.steps):
        assert b["touchdown_s"] - dt == pytest.approx(a["touchdown_s"], abs=1e-6)
    for name in ("alpha0_deg", "phi0_deg", "phi_leg0_deg", "alpha_leg0_deg", "phase_shift_deg", "aperture_plateau_onset_s"):
        assert moved.trial[name] == pytest.approx(base.trial[name], rel=1e-6, abs=1e-6), name
    assert moved.trial["accepted"] == base.trial["accepted"]


def test_batch_goes_on_past_a_bad_trial_and_lists_it_in_failed(tmp_path):
    bad = tmp_path / "broken"
    bad.mkdir()
    (bad / "trial.json").write_text("{ not json")
    missing = tmp_path / "missing"
    result = process_trials([bad, missing], settings=TEST_SETTINGS, out_dir=tmp_path / "out", progress=False)
    assert list(result.failed.columns) == FAILED_COLUMNS
    assert len(result.failed) == 2 and result.trials.empty and not result.ok
    for error in result.failed["error"]:
        assert "\n" not in error
    assert "trial.json" in result.failed["error"].iloc[0] and "line 1" in result.failed["error"].iloc[0]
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
