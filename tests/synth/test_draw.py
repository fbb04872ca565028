"""Drawing synthetic quails as the paper's (Table 2): ranges, scaling and the fixed point."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.bslip.fixed_point import fixed_point_at_gr
from pipeline.settings import load_settings
from pipeline.synth.draw import draw_template_parameters, foot_spacing_hat
from pipeline.synth.gait import GaitModel, simulate_gait
from pipeline.synth.trials import trial_rngs

SYNTH = load_settings()["synth"]


@pytest.fixture(scope="module")
def birds():
    return [draw_template_parameters(rng, settings=SYNTH) for rng in trial_rngs(77, 12)]


def test_drawn_birds_lie_in_the_papers_ranges(birds):
    for b in birds:
        assert 0.18 <= b.mass_kg <= 0.24 and 0.4 <= b.speed_m_s <= 0.8
        assert SYNTH["gr_range"][0] <= b.gr <= SYNTH["gr_range"][1]
        assert SYNTH["rest_length_range_m"][0] <= b.rest_length_m <= SYNTH["rest_length_range_m"][1]
        assert b.step_length_m >= SYNTH["min_step_length_m"]
        assert 1.05 < b.psi < 1.71


def test_si_scale_follows_from_speed_and_gr(birds):
    for b in birds:
        assert b.omega0_rad_s == pytest.approx(b.gr * 9.81 / b.speed_m_s, rel=1e-12)
        assert b.stiffness_n_m == pytest.approx(b.mass_kg * b.omega0_rad_s**2, rel=1e-12)
        assert b.rest_length_m == pytest.approx(b.k_hat * 9.81 / b.omega0_rad_s**2, rel=1e-12)


def test_drawn_fixed_point_has_the_drawn_gr(birds):
    for b in birds[:4]:
        fp = fixed_point_at_gr(b.k_hat, gr=b.gr, phi0_deg=b.phi0_deg)
        assert fp.ok and fp.energy_hat == pytest.approx(b.energy_hat, rel=1e-9)
        assert b.gr <= np.sqrt(2 * b.energy_hat)


def test_residuals_scatter_about_table_2s_regressions(birds):
    k_res = [b.k_hat - (1.21 * b.gr + 3.24) for b in birds]
    phi_res = [b.phi0_deg - (10.12 * b.gr + 49.2) for b in birds]
    # 12 draws: the residual means lie within 3 standard errors of 0 (sd 0.57 and 2.77°, before rejection)
    assert abs(np.mean(k_res)) < 3 * 0.57 / np.sqrt(12) and abs(
        np.mean(phi_res)
    ) < 3 * 2.77 / np.sqrt(12)
    assert 0.1 < np.std(k_res) < 1.2 and 0.5 < np.std(phi_res) < 6.0


def test_foot_spacing_formula_matches_the_integrated_orbit(birds):
    for b in birds[:4]:
        model = GaitModel(
            k_hat=b.k_hat,
            policy="aperture",
            angle_deg=b.phi0_deg,
            start_state=(b.x_rel_hat, b.y_hat, b.gr, 0.0),
        )
        sim = simulate_gait(model, n_touchdowns=2)
        spacing = sim.feet_x_hat[2] - sim.feet_x_hat[1]
        assert foot_spacing_hat(b.k_hat, b.td_angle_deg, b.phi0_deg) == pytest.approx(
            spacing, rel=1e-7
        )
