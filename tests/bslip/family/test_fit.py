"""Fitting the family to one stance: recovery on synthetic stances with known truth."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.bslip.family.fit import fit_trial_models, preferred, synthetic_stances

K_HAT = 5.05  # the synthetic stances' truth (default of synthetic_stances)


@pytest.mark.parametrize("seed", [1, 2])
def test_conservative_stance_recovers_k_hat_and_prefers_the_conservative_model(seed):
    fits = fit_trial_models(synthetic_stances(epsilon=0.0, seed=seed))[0]
    by = {f.model: f for f in fits}
    assert preferred(fits) == "conservative"
    assert by["conservative"].k_hat == pytest.approx(K_HAT, rel=0.01)
    # noise of the synthetic stance: 0.01 BW on every GRF sample
    assert by["conservative"].rms_grf_bw < 0.011
    assert by["conservative"].intervals["k_n_m"] > 0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_lengthened_stance_recovers_epsilon_and_prefers_the_lengthening_model(seed):
    fits = fit_trial_models(synthetic_stances(epsilon=0.05, seed=seed))[0]
    by = {f.model: f for f in fits}
    assert preferred(fits) == "lengthening"
    assert by["lengthening"].rms_grf_bw < by["conservative"].rms_grf_bw
    assert by["lengthening"].params["epsilon"] == pytest.approx(0.05, abs=0.01)
    assert by["lengthening"].k_hat == pytest.approx(K_HAT, rel=0.01)


def test_noise_free_simulation_reproduces_its_own_data():
    from pipeline.bslip.family.fit import _simulate

    data = synthetic_stances(epsilon=0.0, grf_noise_bw=0.0, com_noise_m=0.0, seed=0)
    k = 0.2 * K_HAT * 9.81 / 0.1
    f, com = _simulate(data, {"k_n_m": k, "l0_m": 0.1})
    bw = 0.2 * 9.81
    assert np.max(np.abs(f - data.grf[:, 0, :])) / bw < 1e-3
    assert np.max(np.abs(com - data.com)) < 1e-5


def _off_plate_stance(epsilon, seed):
    """A stance whose previous leg stood off the plates: its force is not in the data (plate
    noise only) until its take-off, when the fit window of the workflow starts."""
    from pipeline.bslip.family.fit import StanceData

    data, events = synthetic_stances(epsilon=epsilon, seed=seed, with_events=True)
    off = data.t <= events["other_takeoff_s"]
    grf = data.grf.copy()
    noise = np.random.default_rng(seed + 100).normal(0.0, 0.01 * 0.2 * 9.81, (off.sum(), 2))
    grf[off, 1] = noise
    blind = StanceData(data.t, grf, data.com, data.com_velocity0, data.foot_x, data.mass_kg)
    start = int(np.argmax(~off))
    return blind, events["com_velocity"][start], float(data.t[start])


@pytest.mark.parametrize("epsilon", [0.0, 0.05])
def test_a_window_from_the_off_plate_legs_takeoff_is_unbiased_where_the_whole_stance_is_not(
    epsilon,
):
    from pipeline.bslip.family.fit import window

    blind, velocity, start = _off_plate_stance(epsilon, seed=1)
    truth = "conservative" if epsilon == 0 else "lengthening"
    whole = {f.model: f for f in fit_trial_models(blind)[0]}
    inside = fit_trial_models(window(blind, start, blind.t[-1], velocity))[0]
    fits = {f.model: f for f in inside}
    # the on-plate window recovers the truth ...
    assert preferred(inside) == truth
    assert fits[truth].k_hat == pytest.approx(K_HAT, rel=0.01)
    assert fits["lengthening"].params["epsilon"] == pytest.approx(epsilon, abs=0.01)
    assert abs(fits[truth].params["du0_m_s"]) < 0.01
    # ... the whole stance, with the off-plate leg's force missing, does not: the fitted leg
    # carries the body alone in the first double support, which the fit can only explain by
    # a TD velocity about 10 % off the measured one (0.06-0.08 m/s of 0.76) and a stiffer leg
    assert whole[truth].params["du0_m_s"] > 0.04
    assert abs(whole[truth].k_hat / K_HAT - 1) > abs(fits[truth].k_hat / K_HAT - 1)


def test_a_window_keeps_the_touchdown_state_for_the_angle_law():
    from pipeline.bslip.family.fit import window

    data = synthetic_stances(epsilon=0.0, seed=0)
    cut = window(data, data.t[20], data.t[-1], data.com_velocity0)
    assert cut.t[0] == data.t[20] and cut.t.size == data.t.size - 20
    np.testing.assert_array_equal(cut.touchdown_com, data.com[0])


def test_unfittable_windows_are_statuses_not_exceptions():
    from pipeline.bslip.family.fit import MIN_SAMPLES, StanceData, fit_stance

    data = synthetic_stances(epsilon=0.0, seed=0)
    short = StanceData(data.t[: MIN_SAMPLES - 1], data.grf[: MIN_SAMPLES - 1],
                       data.com[: MIN_SAMPLES - 1], data.com_velocity0, data.foot_x, data.mass_kg)  # fmt: skip
    assert fit_stance(short, "conservative").status == "too_few_samples"
    holed = StanceData(data.t, data.grf.copy(), data.com, data.com_velocity0, data.foot_x,
                       data.mass_kg)  # fmt: skip
    holed.grf[50, 1, 1] = np.nan
    fit = fit_stance(holed, "lengthening")
    assert fit.status == "non_finite_input" and np.isnan(fit.k_hat) and fit.fitted_grf is None


def test_filtered_noise_counts_fewer_independent_residuals_and_keeps_the_conservative_model():
    from scipy.signal import butter, filtfilt

    from pipeline.bslip.family.fit import StanceData, compare_models, fit_stance

    # the conservative truth with 0.01 BW of noise low-pass filtered at 60 Hz (1 kHz), as
    # measured plate forces are: neighbouring residuals are correlated
    data = synthetic_stances(epsilon=0.0, grf_noise_bw=0.0, seed=4)
    b, a = butter(2, 60.0 / 500.0)
    noise = np.random.default_rng(4).normal(0.0, 0.03 * 0.2 * 9.81, data.grf.shape)
    grf = data.grf + filtfilt(b, a, noise, axis=0)
    filtered = StanceData(data.t, grf, data.com, data.com_velocity0, data.foot_x, data.mass_kg)
    fits = [fit_stance(filtered, m) for m in ("conservative", "lengthening", "stiffness")]
    assert min(f.residual_lag1 for f in fits) > 0.5
    assert compare_models(fits) == "conservative"
    assert all(f.n_effective < 0.5 * f.n_residuals for f in fits)
    by = {f.model: f for f in fits}
    assert by["conservative"].k_hat == pytest.approx(K_HAT, rel=0.01)


def _filtered_stance(epsilon, seed, sos):
    """A stance whose GRF went through a zero-lag low-pass over the whole recording (zeros
    before its TD and after its TO), as plate forces are."""
    from scipy.signal import sosfiltfilt

    from pipeline.bslip.family.fit import StanceData

    data = synthetic_stances(epsilon=epsilon, seed=seed)
    pad = np.zeros((100, 2, 2))
    grf = sosfiltfilt(sos, np.concatenate([pad, data.grf, pad]), axis=0)[100:-100]
    return StanceData(data.t, grf, data.com, data.com_velocity0, data.foot_x, data.mass_kg)


def test_the_modelled_grf_through_the_measured_filter_recovers_a_damped_legs_lengthening():
    from dataclasses import replace

    from scipy.signal import butter

    sos = butter(4, 65.0, fs=1000.0, output="sos")
    data = _filtered_stance(0.05, 1, sos)
    matched = {f.model: f for f in fit_trial_models(replace(data, grf_filter_sos=sos))[0]}
    unmatched = {f.model: f for f in fit_trial_models(data)[0]}
    assert preferred(list(matched.values())) == "lengthening"
    assert matched["lengthening"].params["epsilon"] == pytest.approx(0.05, abs=0.01)
    assert matched["lengthening"].k_hat == pytest.approx(K_HAT, rel=0.01)
    # the damper's force step at TD, rounded by the filter, is what the unmatched fit misses
    assert unmatched["lengthening"].rms_grf_bw > matched["lengthening"].rms_grf_bw


@pytest.mark.parametrize("starts_at_touchdown", [True, False])
@pytest.mark.parametrize("leg_off_at_end", [True, False])
def test_the_precomputed_filter_matrix_is_the_padded_zero_lag_filter(
    starts_at_touchdown, leg_off_at_end
):
    from dataclasses import replace

    from scipy.signal import butter

    from pipeline.bslip.family.fit import _filtered, _pad_and_filter

    sos = butter(4, 60.0, fs=1000.0, output="sos")
    data = replace(synthetic_stances(epsilon=0.0, seed=0), grf_filter_sos=sos,
                   starts_at_touchdown=starts_at_touchdown)  # fmt: skip
    force = np.random.default_rng(1).normal(size=(data.t.size, 2))
    if leg_off_at_end:
        force[-1] = 0.0
    direct = _pad_and_filter(data, force, tail_zero=leg_off_at_end)
    np.testing.assert_allclose(_filtered(data, force), direct, atol=1e-12)
    # the filter keeps a constant (unit gain at 0 Hz) 60 ms away from a zero-padded end (its
    # step's ringing has decayed below 1e-4 there)
    constant = np.ones((data.t.size, 2))
    middle = slice(60, -60)
    np.testing.assert_allclose(_filtered(data, constant)[middle], 1.0, atol=1e-4)
