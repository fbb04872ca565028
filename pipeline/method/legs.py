"""Virtual legs and leg angles (paper section 2.1.4, Fig. 1B, Fig. 2B and 2D).

Conventions (lab frame: x the direction of travel, y up; see docs/contracts.md):

- A leg's *foot point* is the CoP of its plate where the CoP is valid, else the
  toe-tip landmark (the CoP is invalid below ``forceplate.cop_min_fz_n``, which is
  the case at TD and TO, so lengths at TD and TO use the toe tip).
- *Orientation* of a segment from a top point (hip or CoM) to a foot point is the
  angle between the ground and the segment, measured from the ground *behind*
  the foot, ``atan2(y_top - y_foot, x_foot - x_top)``. A leg reaching forward at
  touch-down has an acute orientation (the paper's alpha_0 of about 58°), a
  vertical leg 90°, a leg trailing behind the body more than 90°. This is the
  paper's "counter-clockwise from the ground" in its figures (bird running to the
  left) and the sign convention of its equations (1)-(2), ``m x'' = -F cos(alpha)``;
  protraction lowers it and retraction raises it, as in Fig. 2B.
- *Aperture* between two legs sharing a top point is ``orientation(stance leg) -
  orientation(swing leg)``: positive while the swing leg is ahead of the stance
  leg, near zero at midstance when the legs are parallel (Fig. 2D), wrapped to
  (-180°, 180°].
- All angles and lengths are taken in the sagittal (x, y) plane by default
  (``legs.plane = "sagittal"``), the plane of the planar BSLIP template;
  ``"3d"`` takes lengths in space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.validation import check_option

PLANES = ("sagittal", "3d")


def foot_point(
    cop: np.ndarray,
    toe_tip: np.ndarray,
    *,
    stance: np.ndarray | None = None,
    invalid_cop: str = "toe_tip",
) -> np.ndarray:
    """The virtual leg's foot point: the CoP where it is valid (finite), else a stand-in.

    Parameters
    ----------
    cop : ndarray, shape (n, 3)
        Centre of pressure (m), NaN where Fz is below the CoP threshold.
    toe_tip : ndarray, shape (n, 3)
        Tip of the middle toe (m).
    stance : ndarray of bool, shape (n,), optional
        The samples of this leg's stance on the plate (needed for ``"nearest_valid_cop"``).
    invalid_cop : {"toe_tip", "nearest_valid_cop"}
        Where the CoP is invalid (at TD and TO, section 2.1.4): the toe-tip landmark
        (the issue's rule), or, inside the stance, the stance's nearest valid CoP — the
        foot does not move in stance, and the low-passed toe tip is smeared across its
        abrupt stop at TD and start at TO (on the synthetic trials: k̂ 1.4 % and α0
        0.3–0.7° off with the toe tip, 0.1 % and 0.03° with the nearest CoP). Outside
        the stance the toe tip is used either way.

    Returns
    -------
    ndarray, shape (n, 3)

    Examples
    --------
    >>> cop = np.array([[np.nan] * 3, [1.0, 0, 0], [2.0, 0, 0], [np.nan] * 3])
    >>> toe = np.full((4, 3), 9.0)
    >>> foot_point(cop, toe)[:, 0].tolist()
    [9.0, 1.0, 2.0, 9.0]
    >>> foot_point(cop, toe, stance=np.array([1, 1, 1, 0], bool), invalid_cop="nearest_valid_cop")[:, 0].tolist()
    [1.0, 1.0, 2.0, 9.0]
    """
    cop = np.asarray(cop, dtype=float)
    valid = np.all(np.isfinite(cop), axis=1)
    foot = np.where(valid[:, None], cop, np.asarray(toe_tip, dtype=float))
    if invalid_cop == "toe_tip":
        return foot
    if invalid_cop != "nearest_valid_cop":
        raise ValueError(
            f"invalid_cop must be 'toe_tip' or 'nearest_valid_cop', got {invalid_cop!r}"
        )
    if stance is None:
        raise ValueError("invalid_cop='nearest_valid_cop' needs the stance mask")
    stance = np.asarray(stance, dtype=bool)
    valid_in_stance = np.flatnonzero(valid & stance)
    if valid_in_stance.size == 0:
        return foot
    for i in np.flatnonzero(stance & ~valid):
        nearest = valid_in_stance[np.argmin(np.abs(valid_in_stance - i))]
        foot[i] = cop[nearest]
    return foot


def cop_toe_distance_leg_lengths(
    cop: np.ndarray, toe_tip: np.ndarray, hip: np.ndarray, stance: np.ndarray
) -> float:
    """How far the CoP lies from the stance toe tip, in leg lengths (dimensionless).

    The median over the stance samples with a valid CoP of the horizontal (x, z)
    CoP–toe-tip distance, divided by the median hip–toe-tip distance. The CoP
    lies under the foot, so this stays well below 1 (a toe is shorter than the
    leg); a plate ``origin_m`` in mm, a sensor depth ``h`` in mm or a wrong plate
    rotation puts it far above (section 2.1.3: CoP and landmarks share the lab frame).

    Parameters
    ----------
    cop, toe_tip, hip : ndarray, shape (n, 3)
        CoP (NaN where invalid), toe tip and hip of the stance leg (m, lab frame).
    stance : ndarray of bool, shape (n,)
        Samples of this stance.

    Returns
    -------
    float
        NaN when no stance sample has a valid CoP.

    Examples
    --------
    >>> toe = np.zeros((3, 3)); hip = np.tile([0.0, 0.1, 0.0], (3, 1))
    >>> cop = np.tile([-0.02, 0.0, 0.0], (3, 1))
    >>> round(cop_toe_distance_leg_lengths(cop, toe, hip, np.ones(3, bool)), 6)
    0.2
    """
    cop = np.asarray(cop, dtype=float)
    toe_tip = np.asarray(toe_tip, dtype=float)
    use = np.asarray(stance, dtype=bool) & np.all(np.isfinite(cop), axis=1)
    use &= np.all(np.isfinite(toe_tip), axis=1) & np.all(np.isfinite(hip), axis=1)
    if not use.any():
        return math.nan
    horizontal = np.linalg.norm((cop[use] - toe_tip[use])[:, [0, 2]], axis=1)
    leg = np.linalg.norm(np.asarray(hip, dtype=float)[use] - toe_tip[use], axis=1)
    return float(np.median(horizontal) / np.median(leg))


def leg_length(top: np.ndarray, foot: np.ndarray, *, plane: str = "sagittal") -> np.ndarray:
    """Distance from the top point (CoM or hip) to the foot point, shape (n,), metres.

    Examples
    --------
    >>> leg_length(np.array([[0.0, 4.0, 9.0]]), np.array([[3.0, 0.0, 0.0]])).tolist()
    [5.0]
    """
    check_option(plane, PLANES, name="legs.plane")
    difference = np.asarray(top, dtype=float) - np.asarray(foot, dtype=float)
    if plane == "sagittal":
        difference = difference[..., :2]
    return np.linalg.norm(difference, axis=-1)


def orientation(top: np.ndarray, foot: np.ndarray) -> np.ndarray:
    """Leg orientation from the ground behind the foot, radians (module docstring).

    Examples
    --------
    >>> foot_ahead = np.array([1.0, 0.0, 0.0]); com = np.array([0.0, 1.0, 0.0])
    >>> round(float(np.degrees(orientation(com, foot_ahead))), 6)
    45.0
    >>> round(float(np.degrees(orientation(com, np.array([-1.0, 0.0, 0.0])))), 6)
    135.0
    """
    top = np.asarray(top, dtype=float)
    foot = np.asarray(foot, dtype=float)
    return np.arctan2(top[..., 1] - foot[..., 1], foot[..., 0] - top[..., 0])


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap radians to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)


def aperture(top: np.ndarray, stance_foot: np.ndarray, swing_foot: np.ndarray) -> np.ndarray:
    """Angle at ``top`` from the swing leg to the stance leg, radians (module docstring).

    Examples
    --------
    >>> com = np.array([0.0, 1.0, 0.0])
    >>> round(float(np.degrees(aperture(com, np.array([-1.0, 0, 0]), np.array([1.0, 0, 0])))), 6)
    90.0
    """
    return wrap_angle(orientation(top, stance_foot) - orientation(top, swing_foot))


def interpolate_rows(time: np.ndarray, values: np.ndarray, at: float) -> np.ndarray:
    """Linear interpolation of each column of ``values`` (n, ...) at one time ``at``.

    NaN if ``at`` is outside ``time`` or a bracketing sample is NaN.
    """
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    if not (time[0] <= at <= time[-1]) or not math.isfinite(at):
        return np.full(values.shape[1:], np.nan)
    i = int(np.searchsorted(time, at, side="right"))
    i = min(max(i, 1), time.size - 1)
    weight = (at - time[i - 1]) / (time[i] - time[i - 1])
    return (1.0 - weight) * values[i - 1] + weight * values[i]


@dataclass(frozen=True)
class PreTouchdownCourse:
    """Angle time courses of the swing leg before its touch-down (Fig. 2B, 2D).

    Attributes
    ----------
    time_to_td_s : ndarray, shape (m,)
        ``t - t_TD`` (s, <= 0), the last samples ending with the TD itself.
    alpha_leg, alpha, phi_leg, phi : ndarray, shape (m,)
        Swing-leg orientation (hip-toe), swing virtual-leg orientation (CoM-toe),
        aperture between legs (toe 1 - hip - toe 2) and between virtual legs
        (foot 1 - CoM - toe 2), radians.
    """

    time_to_td_s: np.ndarray
    alpha_leg: np.ndarray
    alpha: np.ndarray
    phi_leg: np.ndarray
    phi: np.ndarray


def pre_touchdown_course(
    time: np.ndarray,
    touchdown_s: float,
    *,
    window_s: float,
    com: np.ndarray,
    hip_swing: np.ndarray,
    hip_centre: np.ndarray,
    toe_swing: np.ndarray,
    toe_stance: np.ndarray,
    foot_stance: np.ndarray,
) -> PreTouchdownCourse:
    """Leg and aperture angles over the last ``window_s`` before ``touchdown_s``.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    touchdown_s : float
        TD of the swing leg (s), the last point of the course (interpolated).
    window_s : float
        Length of the course (s); the paper shows 80 ms (Fig. 2B).
    com, hip_swing, hip_centre, toe_swing, toe_stance, foot_stance : ndarray, shape (n, 3)
        CoM, the swing leg's hip, the hip joint used for the aperture between legs
        (the mean of both hips), both toe tips and the stance leg's foot point
        (its CoP where valid).

    Returns
    -------
    PreTouchdownCourse
    """
    time = np.asarray(time, dtype=float)
    keep = (time >= touchdown_s - window_s) & (time < touchdown_s)
    sample_times = np.append(time[keep], touchdown_s)

    def at(values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        return np.vstack([values[keep], interpolate_rows(time, values, touchdown_s)[None, :]])

    com_c, hip_s, hip_c = at(com), at(hip_swing), at(hip_centre)
    toe_w, toe_t, foot_t = at(toe_swing), at(toe_stance), at(foot_stance)
    return PreTouchdownCourse(
        time_to_td_s=sample_times - touchdown_s,
        alpha_leg=orientation(hip_s, toe_w),
        alpha=orientation(com_c, toe_w),
        phi_leg=aperture(hip_c, toe_t, toe_w),
        phi=aperture(com_c, foot_t, toe_w),
    )


def plateau_onset(time_to_td_s: np.ndarray, angle: np.ndarray, *, tolerance: float) -> float:
    """Time before TD (s, >= 0) from which ``angle`` stays within ``tolerance`` of its TD value.

    Scanning back from TD, the onset is where ``|angle - angle_TD|`` first exceeds
    the tolerance, interpolated linearly between the two bracketing samples. If the
    angle never leaves the band, the whole course is a plateau and its length is
    returned. The paper found the aperture constant from 20-30 ms before TD
    (section 3.1, Fig. 2D).

    Parameters
    ----------
    time_to_td_s : ndarray, shape (m,)
        ``t - t_TD`` (s), increasing, ending at 0.
    angle : ndarray, shape (m,)
        The angle (any unit, same as ``tolerance``), its last value at TD.
    tolerance : float
        Half-width of the band around the TD value.

    Examples
    --------
    >>> t = np.linspace(-0.08, 0.0, 81)
    >>> phi = np.minimum(t + 0.03, 0.0) * 100.0   # ramps until 30 ms before TD
    >>> round(plateau_onset(t, phi, tolerance=0.5), 4)   # 0.5 / 100 s before that
    0.035
    """
    time_to_td_s = np.asarray(time_to_td_s, dtype=float)
    deviation = np.abs(np.asarray(angle, dtype=float) - angle[-1])
    outside = np.flatnonzero(~(deviation <= tolerance))
    if outside.size == 0:
        return float(-time_to_td_s[0])
    j = outside[-1]
    if j == deviation.size - 1:
        return 0.0
    d0, d1 = deviation[j], deviation[j + 1]
    fraction = 1.0 if not math.isfinite(d0) else (d0 - tolerance) / (d0 - d1)
    onset = time_to_td_s[j] + fraction * (time_to_td_s[j + 1] - time_to_td_s[j])
    return float(-onset)


def maximum_protraction(time_to_td_s: np.ndarray, alpha_leg: np.ndarray) -> tuple[float, float]:
    """Time before TD (s) and value of the swing leg's minimum orientation (max protraction).

    Orientation falls while the leg is protracted and rises once it is retracted
    (Fig. 2B), so the minimum is maximum protraction ("mp" in the paper).
    """
    alpha_leg = np.asarray(alpha_leg, dtype=float)
    if not np.any(np.isfinite(alpha_leg)):
        return math.nan, math.nan
    i = int(np.nanargmin(alpha_leg))
    return float(-time_to_td_s[i]), float(alpha_leg[i])
