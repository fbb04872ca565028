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
