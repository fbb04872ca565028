"""Drawing a synthetic quail's template parameters as the paper's quails (Table 2).

Procedure (docs/synthetic_trials.md): body mass m ~ U(mass range), speed v ~ U(speed
range) (section 2.1.1, 3.1: 0.18–0.24 kg, 0.4–0.8 m/s); GR ~ U(gr range); then k̂ and φ0
from Table 2's regressions on GR,

    k̂ = 1.21 GR + 3.24 + ε_k,      φ0 = 10.12 GR + 49.2° + ε_φ,

with normal residuals whose standard deviations follow from the regressions' r²:
sd(residual) = sd(y)·√(1 − r²) with sd(y) = slope·sd(GR)/r. Table 1's r for φ0–GR
(0.832) and the reported sd of φ0 (5°, section 3.1) give sd(GR) = 0.832·5/10.12 = 0.41,
hence sd(ε_φ) = 5°·√(1 − 0.692) = 2.77° and, with r = 0.657 for k̂–GR,
sd(ε_k) = (1.21·0.41/0.657)·√(1 − 0.432) = 0.57. The residuals are drawn independently.
Ê follows from the solver's fixed point at that GR (:func:`pipeline.bslip.fixed_point.fixed_point_at_gr`);
with v and GR, ω0 = GR·g/v, k = m ω0², l0 = k̂ g/ω0². A draw is redrawn when no
grounded-running fixed point exists, or when the bird it implies is implausible for a
quail or cannot cross the two in-line 9 cm plates with one foot each: l0 outside the
rest-length range, or a step shorter than ``min_step_length_m``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from pipeline.bslip.constants import GRAVITY_M_S2

#: Table 2 regressions on GR (slope, intercept) and their residual standard deviations.
K_HAT_SLOPE, K_HAT_INTERCEPT = 1.21, 3.24
PHI0_SLOPE_DEG, PHI0_INTERCEPT_DEG = 10.12, 49.2
PSI_SLOPE, PSI_INTERCEPT = 0.27, 0.883  # for comparison only: ψ is the model's output


@dataclass(frozen=True)
class TemplateParameters:
    """One synthetic bird's drawn parameters and the fixed point they imply.

    Attributes
    ----------
    mass_kg, speed_m_s : float
        Body mass (kg) and the speed v (m/s) used to scale GR (the CoM's horizontal speed at
        the lower turning point, section 2.1.4).
    gr, k_hat, phi0_deg : float
        Dimensionless speed, stiffness (= rest length l̂0) and aperture angle (deg).
    energy_hat, y_hat, x_rel_hat, psi : float
        The fixed point: energy Ê, LTP state (ŷ*, x̂_rel*) and leg compression ψ at the LTP.
    period_hat, double_support_hat, td_angle_deg : float
        Step period and double-support time (dimensionless), touch-down angle α0 (deg).
    omega0_rad_s, stiffness_n_m, rest_length_m : float
        ω0 = GR g / v, k = m ω0², l0 = k̂ g / ω0².
    step_length_m : float
        Distance between consecutive feet (m).
    draws : int
        How many draws it took (1 = the first was accepted).
    """

    mass_kg: float
    speed_m_s: float
    gr: float
    k_hat: float
    phi0_deg: float
    energy_hat: float
    y_hat: float
    x_rel_hat: float
    psi: float
    period_hat: float
    double_support_hat: float
    td_angle_deg: float
    omega0_rad_s: float
    stiffness_n_m: float
    rest_length_m: float
    step_length_m: float
    draws: int

    def to_dict(self) -> dict:
        return asdict(self)


_FIXED_POINT_FIELDS = (
    "y_hat",
    "x_rel_hat",
    "gr",
    "energy_hat",
    "psi",
    "period",
    "double_support_time",
    "td_angle_deg",
)


def _q(value: float) -> float:
    """``value`` rounded to 12 significant digits, and to 1e-10 absolute below 0.1 (x̂_rel* ≈ 0)."""
    value = float(value)
    return round(value, 10) + 0.0 if abs(value) < 0.1 else float(f"{value:.12g}")


def foot_spacing_hat(k_hat: float, alpha0_deg: float, phi0_deg: float) -> float:
    """Distance between consecutive feet of a fixed-aperture orbit (dimensionless).

    At touch-down the new leg has its rest length l̂0 at α0 to the ground, so the CoM is at
    ŷ = l̂0 sin α0, the new foot l̂0 cos α0 ahead of it, and the old foot, whose leg is at
    α0 + φ0 from the forward ground, −ŷ cot(α0 + φ0) behind it.

    Examples
    --------
    >>> round(foot_spacing_hat(5.0, 45.0, 90.0), 12)  # legs at ±45°: 2 l0 cos 45°
    7.071067811865
    """
    a0, phi = math.radians(alpha0_deg), math.radians(phi0_deg)
    return k_hat * math.cos(a0) - k_hat * math.sin(a0) / math.tan(a0 + phi)


def draw_template_parameters(rng: np.random.Generator, *, settings) -> TemplateParameters:
    """Draw one bird as the paper's quails (Table 2), redrawing until a fixed point exists.

    Parameters
    ----------
    rng : numpy.random.Generator
        The trial's generator (consumed in a fixed order, so the draw is reproducible).
    settings : Mapping
        The ``[synth]`` settings section (ranges and residual standard deviations).

    Returns
    -------
    TemplateParameters

    Raises
    ------
    RuntimeError
        If ``max_draws`` draws in a row were rejected (the settings exclude every quail).
    """
    # numba: the compiled solver loads only when parameters are drawn, not when synth is imported
    from pipeline.bslip.fixed_point import fixed_point_at_gr

    lo_l0, hi_l0 = settings["rest_length_range_m"]
    for draw in range(1, int(settings["max_draws"]) + 1):
        mass = round(float(rng.uniform(*settings["mass_range_kg"])), 4)  # a lab scale: 0.1 g
        speed = float(rng.uniform(*settings["speed_range_m_s"]))
        gr = float(rng.uniform(*settings["gr_range"]))
        k_hat = (
            K_HAT_SLOPE * gr
            + K_HAT_INTERCEPT
            + float(rng.normal(0.0, settings["k_hat_residual_sd"]))
        )
        phi0 = (
            PHI0_SLOPE_DEG * gr
            + PHI0_INTERCEPT_DEG
            + float(rng.normal(0.0, settings["phi0_residual_sd_deg"]))
        )
        omega0 = gr * GRAVITY_M_S2 / speed
        length_unit = GRAVITY_M_S2 / omega0**2
        rest_length = k_hat * length_unit
        if not lo_l0 <= rest_length <= hi_l0:
            continue
        fp = fixed_point_at_gr(k_hat, gr=gr, phi0_deg=phi0)
        if not fp.ok:
            continue
        # Quantize the solver's answer to 12 significant digits (it is converged to ~1e-10):
        # the gait starts from these numbers, so refactors of the solver that move its last
        # bits do not change the synthetic files.
        fp = replace(fp, **{k: _q(getattr(fp, k)) for k in _FIXED_POINT_FIELDS})
        # scale with the solved orbit's GR (equal to the drawn one to the solver's tolerance)
        omega0 = fp.gr * GRAVITY_M_S2 / speed
        length_unit = GRAVITY_M_S2 / omega0**2
        rest_length = k_hat * length_unit
        step = foot_spacing_hat(k_hat, fp.td_angle_deg, phi0) * length_unit
        if step < settings["min_step_length_m"]:
            continue
        return TemplateParameters(
            mass_kg=mass,
            speed_m_s=speed,
            gr=float(fp.gr),
            k_hat=float(k_hat),
            phi0_deg=float(phi0),
            energy_hat=float(fp.energy_hat),
            y_hat=float(fp.y_hat),
            x_rel_hat=float(fp.x_rel_hat),
            psi=float(fp.psi),
            period_hat=float(fp.period),
            double_support_hat=float(fp.double_support_time),
            td_angle_deg=float(fp.td_angle_deg),
            omega0_rad_s=float(omega0),
            stiffness_n_m=float(mass * omega0**2),
            rest_length_m=float(rest_length),
            step_length_m=float(step),
            draws=draw,
        )
    raise RuntimeError(
        f"no acceptable synthetic quail in {settings['max_draws']} draws (check the [synth] ranges)"
    )
