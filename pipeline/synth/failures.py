"""The ``--fail KIND`` variants: trials that violate exactly one of the paper's four criteria.

Section 2.1 disregards a trial (1) with a CoP outside its force plate, (2) with more than 5 %
horizontal speed difference between the plates, (3) with an aerial phase, (4) with an Ep–Ek
phase shift above 45°. Each variant changes only what that criterion looks at:

- ``cop_off_plate``: the steady gait of a normal trial, with plate 2 placed laterally so that
  the second stance's CoP lies ``fail_cop_outside_m`` beyond its edge (the plate still
  carries the whole load, as when the toes grip its rim) — built in :mod:`pipeline.synth.trials`;
- ``speed_change``: the bird starts at its steady fixed point but brakes (or accelerates)
  on the plates: each plate leg adds a horizontal force ``fail_propulsion`` times its spring
  force (a hip torque), so the horizontal speed changes by more than 8 % between the two
  plates (a rest-length change during push-off was tried first: the fixed-aperture
  gait absorbs it, the speed changing by only 1–4 %);
- ``aerial``: a steady spring-mass *running* gait of the same bird (fixed angle of attack,
  flight between the stances; Seyfarth et al. 2002), its touch-down angle solved so that each
  stance is symmetric (hence periodic) with a flight of :data:`FLIGHT_TIME_S`;
- ``phase_shift``: a steady BSLIP *walking* gait (fixed angle of attack, vaulting over a
  stiffer leg, ψ < 1 at midstance; Geyer et al. 2006): Ep peaks when Ek is lowest, a phase
  shift near 180° on the step period. Its LTP height is solved so that each double support
  is symmetric about its midpoint (hence periodic).

:func:`margin_ok` requires the violated criterion to exceed its threshold clearly and the
others to pass clearly, so the expected rejection is robust to the measurement noise.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np

from pipeline.bslip.constants import GRAVITY_M_S2
from pipeline.synth.gait import GaitModel, simulate_gait

#: Flight duration of the aerial variant (s).
FLIGHT_TIME_S = 0.025
#: Walking variant: dimensionless stiffness, angle of attack (deg) and speed x̂' at the apex
#: (about 0.25 m/s for a quail-sized leg).
WALK_K_HAT = 12.0
WALK_ALPHA0_DEG = 62.0
WALK_SPEED_HAT = 1.0


def _midpoint_vertical_speed(sim, hind: int, lead: int) -> float:
    """ŷ' when the CoM passes midway between two feet in their double support (NaN if it does not)."""
    from scipy.optimize import brentq

    mid = 0.5 * (sim.feet_x_hat[hind] + sim.feet_x_hat[lead])
    t0, t1 = sim.touchdown_hat[lead], sim.takeoff_hat[hind]
    if not (np.isfinite(t0) and np.isfinite(t1)):
        return math.nan

    def offset(t):
        return float(sim.state(t)[0, 0]) - mid

    if offset(t0) * offset(t1) > 0:
        return math.nan
    t = brentq(offset, t0, t1, xtol=1e-13)
    return float(sim.state(t)[0, 3])


@functools.lru_cache(maxsize=8)
def walking_model(*, k_hat: float, alpha0_deg: float, speed_hat: float) -> GaitModel | None:
    """A symmetric periodic BSLIP walk: start at the single-support apex (x̂_rel = 0, ŷ' = 0).

    The apex height ŷ0 is the root of the double-support midpoint's ŷ' (scanned below l̂0,
    refined by Brent's method). None if no root. Dimensionless, so the same for every bird
    (cached).
    """
    from scipy.optimize import brentq

    def residual(y0):
        m = GaitModel(
            k_hat=k_hat,
            policy="attack",
            angle_deg=alpha0_deg,
            start_state=(0.0, y0, speed_hat, 0.0),
        )
        sim = simulate_gait(m, n_touchdowns=1, extra_time_hat=5.0)
        if len(sim.feet_x_hat) < 2 or not np.isfinite(sim.takeoff_hat[0]):
            return math.nan
        return _midpoint_vertical_speed(sim, 0, 1)

    heights = np.linspace(k_hat * 0.999, k_hat * 0.90, 24)
    values = [residual(y) for y in heights]
    for (ya, fa), (yb, fb) in zip(zip(heights, values), zip(heights[1:], values[1:])):
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0:
            y0 = brentq(residual, yb, ya, xtol=1e-13)
            return GaitModel(
                k_hat=k_hat,
                policy="attack",
                angle_deg=alpha0_deg,
                start_state=(0.0, y0, speed_hat, 0.0),
            )
    return None


def running_model(*, k_hat: float, gr: float, flight_hat: float) -> GaitModel | None:
    """A symmetric periodic spring-mass run with a flight of ``flight_hat`` (dimensionless time).

    Touch-down at ŷ = l̂0 sin α0 falling with ŷ' = −flight/2 (ballistic, x̂' = GR in flight); α0 is
    the root of ŷ' at the stance's midpoint (x̂_rel = 0). The model starts at the flight apex.
    """
    from scipy.optimize import brentq

    rise = 0.5 * (flight_hat / 2.0) ** 2  # apex height above the touch-down height

    def model(alpha0_deg):
        y_td = k_hat * math.sin(math.radians(alpha0_deg))
        # start at the apex, a horizontal flight distance before the touch-down point
        return GaitModel(
            k_hat=k_hat,
            policy="running",
            angle_deg=alpha0_deg,
            start_state=(0.0, y_td + rise, gr, 0.0),
            start_in_flight=True,
        )

    def residual(alpha0_deg):
        # the first flight and stance (to its take-off)
        sim = simulate_gait(
            model(alpha0_deg), n_touchdowns=1, extra_time_hat=0.0, max_phase_time_hat=20.0
        )
        if len(sim.phases) < 2:
            return math.nan
        stance = sim.phases[1]
        xf = sim.feet_x_hat[0]
        t0, t1 = stance.t0, stance.t1

        def offset(t):
            return float(sim.state(t)[0, 0]) - xf

        if offset(t0) * offset(t1) > 0:
            return math.nan
        t = brentq(offset, t0, t1, xtol=1e-13)
        return float(sim.state(t)[0, 3])

    angles = np.linspace(35.0, 85.0, 26)
    values = [residual(a) for a in angles]
    for (aa, fa), (ab, fb) in zip(zip(angles, values), zip(angles[1:], values[1:])):
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0:
            return model(brentq(residual, aa, ab, xtol=1e-12))
    return None


def variant_model(base: GaitModel, params, fail: str, *, settings):
    """The gait model (and the possibly changed bird scale) of a ``--fail`` variant.

    Returns
    -------
    (GaitModel, TemplateParameters) or None
        None when the variant has no solution for this bird (the caller redraws).
    """
    if fail == "speed_change":
        return replace(
            base, propulsion=float(settings["fail_propulsion"]), propulsion_feet=(2, 3)
        ), params
    if fail == "aerial":
        model = running_model(
            k_hat=params.k_hat, gr=params.gr, flight_hat=FLIGHT_TIME_S * params.omega0_rad_s
        )
        return None if model is None else (model, params)
    if fail == "phase_shift":
        # a stiffer walking leg of the same rest length: ω0 = √(k̂ g / l0)
        omega0 = math.sqrt(WALK_K_HAT * GRAVITY_M_S2 / params.rest_length_m)
        speed_hat = WALK_SPEED_HAT
        model = walking_model(k_hat=WALK_K_HAT, alpha0_deg=WALK_ALPHA0_DEG, speed_hat=speed_hat)
        if model is None:
            return None
        walk = replace(
            params,
            k_hat=WALK_K_HAT,
            gr=speed_hat,
            omega0_rad_s=omega0,
            stiffness_n_m=params.mass_kg * omega0**2,
            speed_m_s=WALK_SPEED_HAT * GRAVITY_M_S2 / omega0,
        )
        return model, walk
    raise ValueError(f"unknown --fail kind {fail!r}")


def margin_ok(criteria: dict, fail: str | None) -> bool:
    """Whether every criterion is clearly on its side of the threshold (robust to the noise).

    The violated one must exceed its threshold by a margin (CoP 3 mm, speed difference 8 %,
    flight 10 ms, phase shift 90°); the others must pass by one (CoP inside by construction,
    speed difference below 2 %, no flight, phase shift below 30°).
    """
    checks = {
        "cop_off_plate": criteria["cop_outside_plate_m"] >= 0.003,
        "speed_change": criteria["speed_difference"] >= 0.08,
        "aerial": criteria["aerial_s"] >= 0.010,
        "phase_shift": criteria["phase_shift_deg"] >= 90.0,
    }
    passes = {
        "cop_off_plate": criteria["cop_outside_plate_m"] <= 0.0,
        "speed_change": criteria["speed_difference"] <= 0.02,
        "aerial": criteria["aerial_s"] <= 0.0,
        "phase_shift": criteria["phase_shift_deg"] <= 30.0,
    }
    return all(checks[k] if k == fail else passes[k] for k in checks)
