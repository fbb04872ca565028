"""Guinea fowl SLIP fits on the paper's scale, checked on the conservative solver."""

from __future__ import annotations

import math

import pytest

from pipeline.maps.running_birds import apex_return, bird_on_scale, read_slip_fits
from tests.conftest import external_file

FITS = "heim2020-guineafowl-slipfits/guineafowl_fit.csv"


@pytest.fixture(scope="module")
def birds():
    fits = read_slip_fits(external_file(FITS))
    return fits, [bird_on_scale(f) for f in fits]


def test_every_fit_gets_a_stiffness_that_makes_its_apex_periodic(birds):
    fits, converted = birds
    assert len(fits) == 5
    for fit, bird in zip(fits, converted):
        assert math.isfinite(bird.stiffness_n_m)
        length_unit = 9.81 * fit.mass_kg / bird.stiffness_n_m
        y_a = fit.apex_height_m / length_unit
        assert apex_return(
            y_a, bird.energy_hat, bird.k_hat, math.radians(bird.alpha0_deg)
        ) == pytest.approx(y_a, abs=1e-8)
        # vibly measures the angle from the vertical, the paper from the ground
        assert bird.alpha0_deg == pytest.approx(90.0 - math.degrees(fit.angle_of_attack_rad))
        assert bird.k_hat == pytest.approx(
            bird.stiffness_n_m * fit.virtual_leg_length_m / (fit.mass_kg * 9.81)
        )


def test_the_dimensional_solver_flies_back_to_the_fitted_apex(birds):
    _, converted = birds
    checked = [b for b in converted if b.status == "ok"]
    assert len(checked) >= 3
    for b in checked:
        assert b.solver_apex_height_m == pytest.approx(b.apex_height_m, abs=1e-6)
        assert b.solver_apex_speed_m_s == pytest.approx(b.velocity_m_per_s, abs=1e-6)
    for b in converted:
        assert b.status in ("ok", "solver_touchdown_at_liftoff")


def test_guinea_fowl_run_stiffer_and_faster_than_grounded_running_quails(birds):
    # order of magnitude: k of about a kN/m, k L0/(m g) ~ 10-20, far above the quails' k̂ 3-10
    _, converted = birds
    for b in converted:
        assert 500 < b.stiffness_n_m < 2000
        assert 10 < b.k_hat < 25
        assert b.gr > 5 and b.froude > 3


def test_a_quail_trials_table_cut_short_is_one_line_naming_it(tmp_path):
    import subprocess
    import sys

    from tests.conftest import external_file

    fits = external_file("heim2020-guineafowl-slipfits/guineafowl_fit.csv")
    trials = tmp_path / "trials.csv"
    trials.write_text("trial_id,animal_id,body_mass_kg\nT1,A1,0.2")  # cut in its first row
    command = [sys.executable, "-m", "pipeline.maps.running_birds", "--fits", str(fits)]
    result = subprocess.run(
        [*command, "--out", str(tmp_path / "out"), "--quail-trials", str(trials)],
        capture_output=True,
        text=True,
    )
    from pipeline.schemas import load_schema

    more = len(load_schema("trials.schema.json")["required"]) - 4  # three there, one named
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        f"running_birds: error: {trials}: line 1: has no column 'n_steps' (and {more} more), which "
        "groundrun writes; not a whole table written by groundrun (cut short, or edited)"
    ]
