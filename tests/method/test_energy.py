"""Ep, Ek and their phase shift (paper section 2.1)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.method.energy import kinetic_energy, phase_shift_deg, potential_energy


def test_energies_of_a_known_state():
    com = np.array([[0.0, 0.1, 0.0]])
    velocity = np.array(
        [[3.0, 4.0, 12.0]]
    )  # lateral speed is not part of Ek (sagittal, as the paper)
    assert potential_energy(com, 2.0, gravity_m_s2=10.0)[0] == pytest.approx(2.0)
    assert kinetic_energy(velocity, 2.0)[0] == pytest.approx(25.0)


@pytest.mark.parametrize("lag_fraction", [0.0, 0.05, 0.125, 0.3, 0.5, 0.8])
def test_phase_shift_of_lagged_oscillations(lag_fraction):
    step = 0.2
    t = np.arange(0.0, 0.6, 0.0005)
    ep = -np.cos(2 * np.pi * (t - 0.05) / step)
    ek = -np.cos(2 * np.pi * (t - 0.05 - lag_fraction * step) / step)
    expected = 360.0 * min(lag_fraction, 1 - lag_fraction)
    assert phase_shift_deg(t, ep, ek, start_s=0.0, step_s=step) == pytest.approx(expected, abs=1.0)


def test_stride_period_halves_the_shift():
    t = np.arange(0.0, 0.4, 0.001)
    ep, ek = np.cos(2 * np.pi * t / 0.2), np.cos(2 * np.pi * (t - 0.02) / 0.2)
    by_step = phase_shift_deg(t, ep, ek, start_s=0.0, step_s=0.2)
    by_stride = phase_shift_deg(t, ep, ek, start_s=0.0, step_s=0.2, period="stride")
    assert by_step == pytest.approx(36.0, abs=0.5) and by_stride == pytest.approx(18.0, abs=0.5)


def test_vaulting_walk_is_out_of_phase():
    t = np.arange(0.0, 0.4, 0.001)
    ep = np.cos(2 * np.pi * t / 0.2)
    assert phase_shift_deg(t, ep, -ep, start_s=0.0, step_s=0.2) == pytest.approx(180.0, abs=1.0)
