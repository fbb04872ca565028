"""The truth of a synthetic trial: what a perfect pipeline must recover, from the exact signals.

Every value follows the paper's definitions (section 2.1.4), evaluated on the exact gait
(dense output of the integrator, event times located to 1e-11), never on sampled or
noisy data:

- per stance: l_TD, l_TO the CoM–foot distance (sagittal plane) at the foot's touch-down and
  take-off, l0 = (l_TD + l_TO)/2; midstance = the CoM's lowest point in that foot's single
  support (ẏ = 0, located by root finding); Δl = l0 − l_mid; k = |GRF_mid|/Δl;
  ω0 = √(k/m); k̂ = ω0² l0 / g; GR = v ω0 / g with v the CoM's horizontal speed at the
  lowest point; ψ = |GRF_mid| / BW;
- per trial, at the touch-down on plate 2: α0 the acute angle between the ground and the
  CoM–foot line of the new leg; φ0 the angle at the CoM between the two feet; φ_leg0 the
  angle toe tip 1 – hip – toe tip 2 and α_leg0 the acute angle between the ground and the
  new leg's hip–toe line (sagittal projection; both hips project onto one point);
- the four acceptance criteria with the definitions of :mod:`pipeline.method.criteria` and
  :mod:`pipeline.method.energy` (step period, plate 1's TD to plate 2's TD).

For a steady BSLIP gait these equal the model's parameters (k̂ = l̂0, ψ at the LTP, GR):
the touch-down and take-off lengths are both l0, the lowest point of single support is the
model's lower turning point, and the leg force there is k(l0 − l). Both are recorded
(``model`` and ``stances``) and the test suite checks they agree to 1e-8.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.bslip.constants import GRAVITY_M_S2
from pipeline.synth.gait import BirdGait


def _lowest_point_s(gait: BirdGait, start_s: float, stop_s: float) -> float:
    """Time (s) of the CoM's lowest point in [start_s, stop_s] (root of ẏ where it is interior)."""
    from scipy.optimize import brentq

    sim = gait.simulation
    times = np.linspace(start_s, stop_s, 401)
    state = sim.state(gait.to_hat_time(times))
    i = int(np.argmin(state[:, 1]))
    lo, hi = max(i - 1, 0), min(i + 1, times.size - 1)
    if state[lo, 3] < 0.0 < state[hi, 3]:

        def vertical_speed(t):
            return float(sim.state(gait.to_hat_time(t))[0, 3])

        return float(brentq(vertical_speed, times[lo], times[hi], xtol=1e-14, rtol=1e-15))
    return float(times[i])


def _com(gait: BirdGait, times: np.ndarray, com_bias) -> tuple[np.ndarray, np.ndarray]:
    position, velocity, _ = gait.com(times)
    if com_bias is not None:
        offset, rate = com_bias(times)
        position = position + offset
        velocity = velocity + rate
    return position, velocity


def stance_truth(gait: BirdGait, foot: int, *, com_bias=None) -> dict:
    """The paper's template parameters of one stance, from the exact gait.

    Parameters
    ----------
    gait : BirdGait
    foot : int
        Foot index (its touch-down, take-off and the neighbouring feet must be in the gait).
    com_bias : callable, optional
        ``t -> (offset (n, 2) m, rate (n, 2) m/s)`` added to the CoM before applying the
        definitions: what a perfect pipeline reports when its CoM carries that bias (the
        ``--com-bias`` sensitivity). The bias must not move the lowest point (x-only drift).

    Returns
    -------
    dict
        ``k_hat``, ``psi``, ``gr`` (dimensionless), ``k_n_per_m``, ``l0_m``, ``l_td_m``,
        ``l_to_m``, ``l_mid_m``, ``delta_l_m``, ``grf_mid_n``, ``speed_m_s`` (at the lowest
        point), ``omega0_rad_s``, ``touchdown_s``, ``takeoff_s``, ``midstance_s``,
        ``foot_x_m``, ``mean_speed_m_s`` (mean horizontal CoM speed over the stance).
    """
    td = float(gait.touchdown_s[foot])
    to = float(gait.takeoff_s[foot])
    foot_x = float(gait.feet_x_m[foot])
    # single support on this foot: from the previous foot's take-off to the next touch-down
    ss_start = float(gait.takeoff_s[foot - 1]) if foot > 0 else td
    ss_start = td if not math.isfinite(ss_start) or ss_start < td else ss_start
    ss_stop = float(gait.touchdown_s[foot + 1]) if foot + 1 < len(gait.feet_x_m) else to
    ss_stop = min(ss_stop, to)
    t_mid = _lowest_point_s(gait, ss_start, ss_stop)
    times = np.array([td, to, t_mid])
    position, velocity = _com(gait, times, com_bias)
    lengths = np.hypot(position[:, 0] - foot_x, position[:, 1])
    grf_mid = float(np.hypot(*gait.leg_force_n(foot, np.array([t_mid]))[0]))
    l_td, l_to, l_mid = (float(v) for v in lengths)
    l0 = 0.5 * (l_td + l_to)
    delta_l = l0 - l_mid
    k = grf_mid / delta_l
    omega0 = math.sqrt(k / gait.mass_kg)
    speed = float(velocity[2, 0])
    weight = gait.mass_kg * GRAVITY_M_S2
    return {
        "foot": int(foot),
        "foot_x_m": foot_x,
        "touchdown_s": td,
        "takeoff_s": to,
        "midstance_s": t_mid,
        "l_td_m": l_td,
        "l_to_m": l_to,
        "l_mid_m": l_mid,
        "l0_m": l0,
        "delta_l_m": delta_l,
        "grf_mid_n": grf_mid,
        "k_n_per_m": k,
        "omega0_rad_s": omega0,
        "k_hat": omega0**2 * l0 / GRAVITY_M_S2,
        "speed_m_s": speed,
        "gr": speed * omega0 / GRAVITY_M_S2,
        "psi": grf_mid / weight,
        "mean_speed_m_s": float((position[1, 0] - position[0, 0]) / (to - td)),
    }


def _angle_between(a: np.ndarray, b: np.ndarray) -> float:
    cos = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def _acute_to_ground(vector: np.ndarray) -> float:
    deg = math.degrees(math.atan2(abs(vector[1]), abs(vector[0])))
    return min(deg, 180.0 - deg)


def touchdown_angles(
    gait: BirdGait, skeleton, hind_foot: int, new_foot: int, *, com_bias=None
) -> dict:
    """α0, φ0, φ_leg0 and α_leg0 (deg) at ``new_foot``'s touch-down, from the exact signals.

    The hip comes from the skeleton's exact landmarks interpolated to the touch-down instant
    (cubic, between 1 kHz samples of a smooth rigid-body motion; error < 1e-9 m). The toe tips
    are at the feet (the new toe lands on its foot point; the hind toe stands on its own).
    """
    t = float(gait.touchdown_s[new_foot])
    com = _com(gait, np.array([t]), com_bias)[0][0]
    hind = np.array([gait.feet_x_m[hind_foot], 0.0])
    new = np.array([gait.feet_x_m[new_foot], 0.0])
    from scipy.interpolate import CubicSpline

    side = skeleton.leg_of_foot[new_foot]
    hip = CubicSpline(skeleton.time_s, skeleton.landmarks[f"hip_{side}"][:, :2])(t)
    return {
        "touchdown_s": t,
        "alpha0_deg": _acute_to_ground(new - com),
        "phi0_deg": _angle_between(hind - com, new - com),
        "phi_leg0_deg": _angle_between(hind - hip, new - hip),
        "alpha_leg0_deg": _acute_to_ground(new - hip),
    }


def criteria_truth(gait: BirdGait, plates, stance_feet: tuple[int, int], *, stances: list) -> dict:
    """The four acceptance criteria's values from the exact signals (definitions of pipeline.method.criteria).

    Returns
    -------
    dict
        ``cop_outside_plate_m`` (largest distance of a foot beyond its plate's edge, 0 inside),
        ``speed_difference`` (|v1 − v2| / mean), ``aerial_s`` (time with no foot on the
        ground between plate 1's TD and plate 2's TO), ``phase_shift_deg`` (Ep–Ek minima,
        step period, cyclic).
    """
    outside = 0.0
    for plate, foot_point in zip(plates, [s["cop_m"] for s in stances]):
        dx = abs(foot_point[0] - plate.origin_m[0]) - plate.size_m[0] / 2
        dz = abs(foot_point[2] - plate.origin_m[2]) - plate.size_m[1] / 2
        outside = max(outside, dx, dz)
    v1, v2 = stances[0]["mean_speed_m_s"], stances[1]["mean_speed_m_s"]
    a, b = stance_feet
    start, stop = float(gait.touchdown_s[a]), float(gait.takeoff_s[b])
    times = np.arange(start, stop, 1e-5)
    contact = np.zeros(times.size, dtype=bool)
    for foot in range(len(gait.feet_x_m)):
        contact |= gait.simulation.in_contact(foot, gait.to_hat_time(times))
    aerial = float((~contact).sum() * 1e-5)
    step_start, step = float(gait.touchdown_s[a]), float(gait.touchdown_s[b] - gait.touchdown_s[a])
    times = np.arange(step_start, step_start + step, 1e-5)
    position, velocity, _ = gait.com(times)
    ep = gait.mass_kg * GRAVITY_M_S2 * position[:, 1]
    ek = 0.5 * gait.mass_kg * (velocity**2).sum(axis=1)
    difference = abs(float(times[np.argmin(ek)] - times[np.argmin(ep)]))
    difference = min(difference, step - difference)
    return {
        "cop_outside_plate_m": float(max(outside, 0.0)),
        "speed_difference": abs(v1 - v2) / (0.5 * (v1 + v2)),
        "aerial_s": aerial,
        "phase_shift_deg": 360.0 * difference / step,
    }
