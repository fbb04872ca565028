"""Stances and legs: which leg stands on which plate, the stance windows, the touch-down angles.

Paper section 2.1: two consecutive stances on two plates give one step; the
trial's angles (α0, φ0, and the leg-based φ_leg0, α_leg0) are taken at the
second stance's touch-down, and the swing leg's timing (aperture plateau,
maximum protraction) over the window before it. Definitions in ``docs/method.md``.
Pure functions of arrays and :class:`~pipeline.method.events.Contact`; options keyword-only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from pipeline.errors import DataError
from pipeline.method import legs as legs_stage
from pipeline.method.events import Contact

#: Leg name → landmark suffix (``toe_tip_l``, ``hip_r``).
LEG_SUFFIX = {"left": "l", "right": "r"}


def complete_contact(contacts: list[Contact], *, plate: int, source: str) -> Contact:
    """The plate's stance: its longest complete contact (touch-down and take-off found).

    One stance per plate in a trial; a second touch (a stumble, the tail) is the shorter one.

    Raises
    ------
    DataError
        No complete contact on the plate.
    """
    complete = [c for c in contacts if c.complete]
    if not complete:
        raise DataError(
            source,
            "no complete stance (touch-down and take-off) found on this plate",
            where=f"plate {plate}",
        )
    return max(complete, key=lambda c: c.duration_s)


def infer_leg(
    contact: Contact,
    time: np.ndarray,
    cop: np.ndarray,
    toes: Mapping[str, np.ndarray],
    *,
    declared_leg: str,
    plate: int,
    source: str = "trial",
) -> str:
    """The leg on a plate: the declared one, checked, or (``"infer"``) the toe tip nearest the CoP.

    Parameters
    ----------
    contact : Contact
        The plate's stance.
    time : ndarray, shape (n,)
        s.
    cop : ndarray, shape (n, 3)
        The plate's CoP (m), NaN where invalid.
    toes : mapping of str to ndarray, shape (n, 3)
        ``"left"`` and ``"right"`` toe tips (m).
    declared_leg : str
        ``trial.json``'s ``leg``: ``"left"``, ``"right"`` or ``"infer"``.
    plate : int
        Plate id (named in errors).

    Returns
    -------
    str
        ``"left"`` or ``"right"``.

    Raises
    ------
    DataError
        A declared leg whose toe is not the one nearest the CoP at mid-contact: with
        the legs swapped, the foot point at TD and TO would be the other leg's toe and
        every length and angle silently wrong.
    """
    middle = 0.5 * (contact.touchdown_s + contact.takeoff_s)
    cop_mid = legs_stage.interpolate_rows(time, cop, middle)
    if not np.all(np.isfinite(cop_mid)):
        valid = np.all(np.isfinite(cop), axis=1) & contact.covers(time)
        cop_mid = np.nanmean(cop[valid], axis=0) if valid.any() else cop_mid
    distance = {
        leg: float(
            np.linalg.norm((legs_stage.interpolate_rows(time, toe, middle) - cop_mid)[[0, 2]])
        )
        for leg, toe in toes.items()
    }
    nearest = min(
        distance, key=lambda leg: distance[leg] if math.isfinite(distance[leg]) else math.inf
    )
    if declared_leg not in LEG_SUFFIX:
        return nearest
    if nearest != declared_leg and math.isfinite(distance[nearest]):
        raise DataError(
            source,
            f"trial.json gives leg {declared_leg!r}, but at mid-contact the {nearest} toe tip is "
            f"{1000 * distance[nearest]:.0f} mm from the CoP and the {declared_leg} one "
            f"{1000 * distance[declared_leg]:.0f} mm: are the legs (or the toe landmarks) swapped?",
            where=f"plate {plate}, key 'leg'",
        )
    return declared_leg


def stance_samples(contact: Contact, time: np.ndarray) -> np.ndarray:
    """Mask of the samples from the one at or before TD to the one at or after TO.

    So that values interpolated at the (refined) TD and TO times come from the
    stance's own foot point.
    """
    first = max(0, int(np.searchsorted(time, contact.touchdown_s, side="right")) - 1)
    last = min(time.size - 1, int(np.searchsorted(time, contact.takeoff_s, side="left")))
    if not np.isfinite(contact.touchdown_s):
        first = 0
    if not np.isfinite(contact.takeoff_s):
        last = time.size - 1
    mask = np.zeros(time.size, dtype=bool)
    mask[first : last + 1] = True
    return mask


def index_window(time: np.ndarray, start_s: float, end_s: float) -> tuple[int, int]:
    """First and last sample index inside ``[start_s, end_s]``."""
    first = int(np.searchsorted(time, start_s, side="left"))
    last = int(np.searchsorted(time, end_s, side="right")) - 1
    return first, last


def on_plate_window(
    first: Contact,
    second: Contact,
    *,
    second_leg_contacts: list[Contact],
    first_leg_contacts: list[Contact],
    td_tolerance_s: float,
) -> tuple[float, float, list[Contact]]:
    """The interval where every ground contact is on a plate, and the off-plate contacts.

    From the end of the second leg's previous (off-plate) ground contact to the
    start of the first leg's next one (docs/method.md), within the first plate's
    TD and the second plate's TO.

    Parameters
    ----------
    first, second : Contact
        The two plate stances, in time order.
    second_leg_contacts, first_leg_contacts : list of Contact
        Each leg's toe-ground contacts from the kinematics
        (:func:`pipeline.method.events.toe_ground_contacts`).
    td_tolerance_s : float
        A toe contact ending (starting) this close to the plate TD (TO) is the plate's own.

    Returns
    -------
    start_s, end_s : float
    off_plate : list of Contact
        Plate ``-1`` before the step, ``-2`` after it.
    """
    window_start, window_end = first.touchdown_s, second.takeoff_s
    off_plate = []
    for c in second_leg_contacts:
        if math.isfinite(c.takeoff_s) and c.takeoff_s < second.touchdown_s - td_tolerance_s:
            if c.takeoff_s > window_start:
                window_start = c.takeoff_s
            off_plate.append(Contact(-1, c.touchdown_s, c.takeoff_s, c.first_index, c.last_index))
    for c in first_leg_contacts:
        if math.isfinite(c.touchdown_s) and c.touchdown_s > first.takeoff_s + td_tolerance_s:
            if c.touchdown_s < window_end:
                window_end = c.touchdown_s
            off_plate.append(Contact(-2, c.touchdown_s, c.takeoff_s, c.first_index, c.last_index))
    return window_start, window_end, off_plate


@dataclass(frozen=True)
class TouchdownAngles:
    """The trial's angles at the second stance's touch-down (rad) and the swing leg's timing.

    Attributes
    ----------
    alpha0, phi0 : float
        Angle of attack and aperture of the virtual legs (CoM–foot), rad.
    phi_leg0, alpha_leg0 : float
        The same from the anatomical legs (hip–toe), rad.
    aperture_plateau_onset_s, aperture_leg_plateau_onset_s : float
        Time before TD where φ (φ_leg) reached its plateau (s).
    max_protraction_before_td_s : float
        Time before TD of the swing leg's maximum protraction (s).
    alpha_leg_mp : float
        The swing leg's angle at maximum protraction, rad.
    """

    alpha0: float
    phi0: float
    phi_leg0: float
    alpha_leg0: float
    aperture_plateau_onset_s: float
    aperture_leg_plateau_onset_s: float
    max_protraction_before_td_s: float
    alpha_leg_mp: float


def touchdown_angles(
    time: np.ndarray,
    touchdown_s: float,
    *,
    com: np.ndarray,
    foot_stance: np.ndarray,
    foot_swing: np.ndarray,
    hip_centre: np.ndarray,
    hip_swing: np.ndarray,
    toe_stance: np.ndarray,
    toe_swing: np.ndarray,
    pre_td_window_s: float,
    plateau_tolerance_rad: float,
) -> TouchdownAngles:
    """Angles at a touch-down and the swing leg's course before it (paper section 2.1, Fig. 2).

    Parameters
    ----------
    time : ndarray, shape (n,)
        s.
    touchdown_s : float
        The touch-down of the new stance (s).
    com : ndarray, shape (n, 3)
        Fused CoM (m).
    foot_stance, foot_swing : ndarray, shape (n, 3)
        Foot points of the old (stance) and new (touching-down) leg (m).
    hip_centre, hip_swing, toe_stance, toe_swing : ndarray, shape (n, 3)
        Mid-hip, the new leg's hip, and both toe tips (m).
    pre_td_window_s : float
        Length of the course before TD (s).
    plateau_tolerance_rad : float
        Aperture plateau tolerance (rad).

    Returns
    -------
    TouchdownAngles
    """
    at = legs_stage.interpolate_rows
    td = touchdown_s
    com_td = at(time, com, td)
    foot_old_td, foot_new_td = at(time, foot_stance, td), at(time, foot_swing, td)
    alpha0 = float(legs_stage.orientation(com_td, foot_new_td))
    phi0 = float(legs_stage.aperture(com_td, foot_old_td, foot_new_td))
    phi_leg0 = float(
        legs_stage.aperture(
            at(time, hip_centre, td), at(time, toe_stance, td), at(time, toe_swing, td)
        )
    )
    alpha_leg0 = float(legs_stage.orientation(at(time, hip_swing, td), at(time, toe_swing, td)))
    course = legs_stage.pre_touchdown_course(
        time,
        td,
        window_s=pre_td_window_s,
        com=com,
        hip_swing=hip_swing,
        hip_centre=hip_centre,
        toe_swing=toe_swing,
        toe_stance=toe_stance,
        foot_stance=foot_stance,
    )
    plateau_phi = legs_stage.plateau_onset(
        course.time_to_td_s, course.phi, tolerance=plateau_tolerance_rad
    )
    plateau_phi_leg = legs_stage.plateau_onset(
        course.time_to_td_s, course.phi_leg, tolerance=plateau_tolerance_rad
    )
    mp_time, mp_alpha = legs_stage.maximum_protraction(course.time_to_td_s, course.alpha_leg)
    return TouchdownAngles(
        alpha0=alpha0,
        phi0=phi0,
        phi_leg0=phi_leg0,
        alpha_leg0=alpha_leg0,
        aperture_plateau_onset_s=plateau_phi,
        aperture_leg_plateau_onset_s=plateau_phi_leg,
        max_protraction_before_td_s=mp_time,
        alpha_leg_mp=mp_alpha,
    )
