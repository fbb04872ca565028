"""A bird skeleton riding on the BSLIP gait, with a known kinematic CoM.

The body (trunk markers, pelvis with the hip joints, neck and head) is rigid and
translates with the gait; the hip joints lie caudal to the CoM, as in birds (paper
section 2.1.4, Fig. 1B). Each leg is thigh (hip–knee), tibiotarsus (knee–intertarsal
joint), tarsometatarsus (intertarsal–tarsometatarso-phalangeal joint, "tmp") and toe
(tmp–tip of the middle toe). In stance the toe tip sits on the foot point of the gait,
i.e. on the CoP. In swing the toe tip is protracted from the take-off point and then,
for the last ``hold`` seconds before touch-down (drawn in 20–30 ms, section 3.1), held
where the fixed-aperture policy holds the model's swing foot (φ0 ahead of the stance leg,
section 2.3.1), so that the aperture between virtual legs stays constant until touch-down and
the toe lands almost at ground speed (0.1 m/s forward). The aperture between legs (toe–hip–toe)
then drifts by 5–8° over the hold, the hips lying 2–3 cm from the CoM; holding it constant too
(the toe on the intersection of the rays from CoM and hip) was tried and rejected: the toe then
hits the ground at ~2.4 m/s (docs/synthetic_trials.md). The knee
and intertarsal joints follow from a pantograph leg (thigh parallel to the
tarsometatarsus) by two-link inverse kinematics.

The body's position is solved (fixed-point iteration to 1e-12 m) so that the segment
CoM of the segment table — computed with :func:`pipeline.method.com.kinematic_com`, the
pipeline's own definition — equals the gait's CoM, optionally plus a slow drift
(``com_bias_m``, a linear ramp along +x over the recording) that mimics the viscera
a real kinematic CoM misses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.method.com import kinematic_com
from pipeline.synth.gait import BirdGait

#: Landmark role -> marker name written to the kinematics files.
MARKER_NAMES = {
    "beak_tip": "tob",
    "occiput": "occ",
    "caudal_cervical": "cmc",
    "hip_l": "hipL",
    "hip_r": "hipR",
    "knee_l": "kneeL",
    "knee_r": "kneeR",
    "intertarsal_l": "itjL",
    "intertarsal_r": "itjR",
    "tmp_l": "tmpL",
    "tmp_r": "tmpR",
    "toe_tip_l": "tomtL",
    "toe_tip_r": "tomtR",
    "trunk_1": "tr1",
    "trunk_2": "tr2",
    "trunk_3": "tr3",
    "tail": "tail",
}
#: Digitized but used by no stage (the "non-critical" marker that gets the long gap).
NON_CRITICAL_MARKERS = ("tail",)

# Rigid body offsets from the trunk-marker centroid (m, for a 0.2 kg bird; x forward, y up,
# z to the bird's right). Their CoM lies cranial to the hips because of head and neck.
_BODY_OFFSETS = {
    "trunk_1": (0.025, 0.010, 0.004),
    "trunk_2": (-0.020, 0.015, -0.004),
    "trunk_3": (-0.005, -0.025, 0.0),
    "hip_l": (-0.018, -0.006, -0.016),
    "hip_r": (-0.018, -0.006, 0.016),
    "caudal_cervical": (0.035, 0.020, 0.0),
    "occiput": (0.047, 0.066, 0.0),
    "beak_tip": (0.075, 0.058, 0.0),
    "tail": (-0.060, 0.012, 0.0),
}
#: Lateral position of each foot (m, 0.2 kg bird): feet land close to the midline.
FOOT_Z_M = {"l": -0.010, "r": 0.010}
#: Pantograph proportions of thigh, tibiotarsus, tarsometatarsus (sum 1).
_SEGMENT_SHARES = (0.30, 0.44, 0.26)
#: Toe length as a fraction of the rest length, and its angle to the ground in stance.
_TOE_FRACTION = 0.22
_TOE_ANGLE_RAD = math.radians(30.0)
#: The leg never stretches beyond this fraction of its full length.
_MAX_REACH = 0.92


@dataclass
class Skeleton:
    """Landmark trajectories of the synthetic bird.

    Attributes
    ----------
    time_s : ndarray, shape (n,)
        Kinematic sample times (s).
    landmarks : dict of str to ndarray, each (n, 3)
        Positions (m, lab frame) by role (``trunk_1..3`` for the trunk, plus ``tail``).
    com_m : ndarray, shape (n, 3)
        The segment CoM of the landmarks (= the gait CoM + the optional bias).
    com_bias_m : ndarray, shape (n, 3)
        The bias added to the gait CoM (zero unless ``com_bias_m`` was given).
    leg_of_foot : list of str
        ``"l"`` or ``"r"`` for each foot of the gait.
    hold_s : dict of int to float
        Per foot touching down in the recording: how long the swing toe was held at the fixed
        aperture before its touch-down (s).
    segment_lengths_m : dict
        Thigh, tibiotarsus, tarsometatarsus and toe lengths (m).
    body_scale : float
        Linear scale of the body offsets ((m / 0.2 kg)^(1/3)).
    """

    time_s: np.ndarray
    landmarks: dict
    com_m: np.ndarray
    com_bias_m: np.ndarray
    leg_of_foot: list
    hold_s: dict = field(default_factory=dict)
    segment_lengths_m: dict = field(default_factory=dict)
    body_scale: float = 1.0


def _quintic(u):
    """Minimum-jerk blend h(u) = 10u³ − 15u⁴ + 6u⁵ and its Hermite velocity basis."""
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def _hermite_velocity_basis(u):
    # quintic Hermite basis for the end velocity (zero end acceleration): -4u^3 + 7u^4 - 3u^5
    return -4 * u**3 + 7 * u**4 - 3 * u**5


def toe_trajectories(
    gait: BirdGait, time_s: np.ndarray, hold_s: dict, *, clearance_m: float
) -> dict:
    """Sagittal (x, y) toe-tip path of each foot's leg over ``time_s``.

    Parameters
    ----------
    gait : BirdGait
    time_s : ndarray, shape (n,)
    hold_s : dict of int to float
        Hold time before touch-down for each foot index >= 2 whose swing is in the recording.
    clearance_m : float
        Peak extra lift of the swing toe above the straight blend (m).

    Returns
    -------
    dict
        ``{"l": (n, 2), "r": (n, 2)}`` toe positions (m), the leg of foot j being
        ``"r"`` for even j and ``"l"`` for odd j (relabelled by the caller).
    """
    feet_x = gait.feet_x_m
    td = gait.touchdown_s
    to = gait.takeoff_s
    n_feet = len(feet_x)
    out = {0: np.full((time_s.size, 2), np.nan), 1: np.full((time_s.size, 2), np.nan)}
    for j in range(n_feet):
        side = j % 2
        # stance of foot j
        end = to[j] if np.isfinite(to[j]) else np.inf
        stance = (time_s >= td[j]) & (time_s < end)
        out[side][stance] = (feet_x[j], 0.0)
        # swing from foot j's take-off to foot j+2's touch-down
        if j + 2 >= n_feet or not np.isfinite(to[j]):
            continue
        t_td = td[j + 2]
        hold = hold_s[j + 2]
        t_hold = t_td - hold
        held = (time_s >= t_hold) & (time_s < t_td)
        if held.any():
            out[side][held] = gait.swing_foot_m(j + 1, time_s[held])
        protraction = (time_s >= to[j]) & (time_s < t_hold)
        if protraction.any():
            eps = 1e-6
            p1 = gait.swing_foot_m(j + 1, np.array([t_hold]))[0]
            v1 = (gait.swing_foot_m(j + 1, np.array([t_hold + eps]))[0] - gait.swing_foot_m(j + 1, np.array([t_hold - eps]))[0]) / (2 * eps)  # fmt: skip
            duration = t_hold - to[j]
            u = (time_s[protraction] - to[j]) / duration
            p0 = np.array([feet_x[j], 0.0])
            path = (
                p0
                + (p1 - p0) * _quintic(u)[:, None]
                + (v1 * duration) * _hermite_velocity_basis(u)[:, None]
            )
            path[:, 1] += clearance_m * np.sin(np.pi * u) ** 2
            out[side][protraction] = path
    return out


def _two_link(
    hip: np.ndarray, target: np.ndarray, a: float, b: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pantograph IK in the sagittal plane: unit vectors u (thigh, tarsometatarsus) and w (tibiotarsus).

    ``target − hip = a·u + b·w`` with the knee (u) rotated forward (counter-clockwise) of the
    hip–target line.
    """
    d = target - hip
    dist = np.hypot(d[:, 0], d[:, 1])
    cos_beta = np.clip((a * a + dist * dist - b * b) / (2 * a * dist), -1.0, 1.0)
    beta = np.arccos(cos_beta)
    dh = d / dist[:, None]
    u = np.stack([dh[:, 0] * np.cos(beta) - dh[:, 1] * np.sin(beta), dh[:, 0] * np.sin(beta) + dh[:, 1] * np.cos(beta)], axis=1)  # fmt: skip
    w = (d - a * u) / b
    return u, w


def build_skeleton(
    gait: BirdGait,
    time_s: np.ndarray,
    *,
    first_leg: str,
    hold_s: dict,
    segment_table,
    com_bias_m: float = 0.0,
) -> Skeleton:
    """Landmarks of a bird whose segment CoM follows ``gait`` (plus an optional drift).

    Parameters
    ----------
    gait : BirdGait
        The dimensional gait (CoM in the sagittal plane, feet, events).
    time_s : ndarray, shape (n,)
        Kinematic sample times (s).
    first_leg : {"l", "r"}
        Leg of foot 0 (feet alternate).
    hold_s : dict of int to float
        Hold time at fixed aperture before each touch-down (s), by foot index.
    segment_table : pipeline.io.segment_table.SegmentTable
        Masses and CoM fractions (the pipeline's table for the synthetic quail).
    com_bias_m : float
        Drift of the kinematic CoM along +x reached at the end of the recording (m), 0 for none.

    Returns
    -------
    Skeleton
    """
    time_s = np.asarray(time_s, dtype=float)
    n = time_s.size
    scale = (gait.mass_kg / 0.2) ** (1.0 / 3.0)
    l0 = gait.rest_length_m
    com2 = gait.com_position(time_s)
    target = np.column_stack([com2, np.zeros(n)])
    ramp = (time_s - time_s[0]) / (time_s[-1] - time_s[0])
    bias = np.zeros((n, 3))
    bias[:, 0] = com_bias_m * ramp
    target = target + bias

    toes_by_parity = toe_trajectories(gait, time_s, hold_s, clearance_m=0.10 * l0)
    other = "r" if first_leg == "l" else "l"
    side_of_parity = {0: first_leg, 1: other}
    toes = {side_of_parity[p]: xy for p, xy in toes_by_parity.items()}
    if any(np.isnan(xy).any() for xy in toes.values()):
        raise ValueError("toe trajectory undefined inside the recording (gait too short)")
    toe_len = _TOE_FRACTION * l0
    toe_to_tmp = toe_len * np.array([-math.cos(_TOE_ANGLE_RAD), math.sin(_TOE_ANGLE_RAD)])
    offsets = {k: np.array(v) * scale for k, v in _BODY_OFFSETS.items()}

    def assemble(body: np.ndarray, shares_total: float) -> dict:
        lm = {role: body + off for role, off in offsets.items()}
        a = (_SEGMENT_SHARES[0] + _SEGMENT_SHARES[2]) * shares_total
        b = _SEGMENT_SHARES[1] * shares_total
        for side in ("l", "r"):
            hip = lm[f"hip_{side}"]
            toe2 = toes[side]
            tmp2 = toe2 + toe_to_tmp
            u, w = _two_link(hip[:, :2], tmp2, a, b)
            knee2 = hip[:, :2] + _SEGMENT_SHARES[0] * shares_total * u
            itj2 = knee2 + b * w
            z_hip = hip[:, 2]
            z_toe = FOOT_Z_M[side] * scale
            # lateral position blends from hip to toe along the chain
            fractions = np.cumsum((_SEGMENT_SHARES[0], _SEGMENT_SHARES[1], _SEGMENT_SHARES[2])) / (
                1.0 + _TOE_FRACTION
            )
            for role, xy, frac in ((f"knee_{side}", knee2, fractions[0]), (f"intertarsal_{side}", itj2, fractions[1]), (f"tmp_{side}", tmp2, fractions[2])):  # fmt: skip
                lm[role] = np.column_stack([xy, z_hip + (z_toe - z_hip) * frac])
            lm[f"toe_tip_{side}"] = np.column_stack([toe2, np.full(n, z_toe)])
        return lm

    # leg length: reach every hip–tmp distance with the body at the CoM (then iterate)
    body = target.copy()
    reach = 0.0
    for side in ("l", "r"):
        hip = (body + offsets[f"hip_{side}"])[:, :2]
        reach = max(reach, float(np.max(np.hypot(*(toes[side] + toe_to_tmp - hip).T))))
    total_length = (reach + 0.01 * l0) / _MAX_REACH
    for _ in range(200):
        lm = assemble(body, total_length)
        com = kinematic_com(lm, segment_table)
        error = target - com
        body = body + error
        if np.max(np.abs(error)) < 1e-13:
            break
    lm = assemble(body, total_length)
    # check the pantograph never over-stretched (the IK clips silently otherwise)
    for side in ("l", "r"):
        d = np.hypot(*(lm[f"tmp_{side}"][:, :2] - lm[f"hip_{side}"][:, :2]).T)
        if np.max(d) > total_length * 0.999:
            raise ValueError("the synthetic leg cannot reach its toe (increase the reach margin)")
    com = kinematic_com(lm, segment_table)
    return Skeleton(
        time_s=time_s,
        landmarks=lm,
        com_m=com,
        com_bias_m=bias,
        leg_of_foot=[side_of_parity[j % 2] for j in range(len(gait.feet_x_m))],
        hold_s=dict(hold_s),
        segment_lengths_m={
            "thigh": _SEGMENT_SHARES[0] * total_length,
            "tibiotarsus": _SEGMENT_SHARES[1] * total_length,
            "tarsometatarsus": _SEGMENT_SHARES[2] * total_length,
            "toe": toe_len,
        },
        body_scale=scale,
    )
