"""Trials to template parameters: the orchestration of the stages (paper section 2.1).

``process_trials(trial_dirs, settings=...)`` runs, per trial folder::

    load_trial -> load_trial_forces + load_trial_kinematics -> synchronize_trial
      -> filter -> events -> CoM (kinematic, fused) -> virtual legs -> parameters
      -> energies -> the four criteria

and returns three pandas frames (``steps``, ``trials``, ``failed``) and one
time-series frame per trial; with ``out_dir`` it also writes them
(``steps.csv``, ``trials.csv``, ``failed.csv``, ``series/<trial_id>.parquet``),
atomically. Column names are stable (``STEP_COLUMNS``, ``TRIAL_COLUMNS``,
``FAILED_COLUMNS``; described in ``data_schemas/{steps,trials,failed}.schema.json``).
A trial that fails a criterion is processed and kept (``accepted = False``,
``reject_reasons``); a trial that cannot be processed gets one line in
``failed`` and the batch goes on.

The processing after synchronization is :func:`process_signals`, a pure
function of the synchronized signals and a :class:`TrialMeta`, which tests and
analysts can call directly. The definitions are in ``docs/method.md``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline import com as com_stage
from pipeline import criteria as criteria_stage
from pipeline import energy as energy_stage
from pipeline import events as events_stage
from pipeline import legs as legs_stage
from pipeline import params as params_stage
from pipeline.errors import DataError, GroundrunError
from pipeline.filter import filter_timeseries, propose_cutoff
from pipeline.timeseries import TimeSeries

LEG_SUFFIX = {"left": "l", "right": "r"}

STEP_COLUMNS = [
    "trial_id",
    "animal_id",
    "step",
    "plate",
    "leg",
    "touchdown_s",
    "takeoff_s",
    "contact_time_s",
    "midstance_s",
    "l_td_m",
    "l_to_m",
    "l0_m",
    "l_mid_m",
    "delta_l_m",
    "grf_mid_n",
    "k_n_per_m",
    "omega0_rad_s",
    "k_hat",
    "psi",
    "gr",
    "speed_m_s",
    "ltp_speed_m_s",
    "status",
    "kinematic_touchdown_s",
    "touchdown_difference_s",
    "touchdown_check_ok",
    "cop_outside_m",
    "com_fit_residual_rms_m",
    "com_fused_kinematic_rms_m",
    "mean_vertical_force_bw",
    "unloaded_force_rms_n",
    "force_cutoff_hz",
    "kinematics_cutoff_hz",
    "filter_order",
    "filter_effective_order",
]

TRIAL_COLUMNS = [
    "trial_id",
    "animal_id",
    "body_mass_kg",
    "n_steps",
    "step_time_s",
    "alpha0_deg",
    "phi0_deg",
    "phi_leg0_deg",
    "alpha_leg0_deg",
    "aperture_plateau_onset_s",
    "aperture_leg_plateau_onset_s",
    "max_protraction_before_td_s",
    "alpha_leg_mp_deg",
    "phase_shift_deg",
    "k_hat_mean",
    "gr_mean",
    "psi_mean",
    "speed_m_s",
    "double_support_s",
    "aerial_s",
    "cop_outside_m",
    "cop_margin_m",
    "speed_difference",
    "max_speed_difference",
    "max_aerial_s",
    "max_phase_shift_deg",
    "accepted",
    "reject_reasons",
    "warnings",
    "window_start_s",
    "window_end_s",
    "com_fit_residual_rms_m",
    "com_fused_kinematic_rms_m",
    "mean_vertical_force_bw",
    "unloaded_force_rms_n",
    "force_cutoff_hz",
    "kinematics_cutoff_hz",
    "filter_order",
    "filter_effective_order",
    "residual_force_cutoff_hz",
    "residual_kinematics_cutoff_hz",
    "mirrored",
    "settings_digest",
]

FAILED_COLUMNS = ["trial_dir", "trial_id", "error"]


@dataclass(frozen=True)
class PlateGeometry:
    """What the stages need to know about a plate.

    Attributes
    ----------
    id : int
        Plate id, as in ``trial.json``.
    leg : str
        ``"left"``, ``"right"`` or ``"infer"`` (nearest toe tip to the CoP at midstance).
    origin_m : ndarray, shape (3,) or None
        Lab position of the surface centre (m), travel frame.
    size_m : (float, float) or None
        Length along lab x and width along lab z (m); None skips criterion 1.
    """

    id: int
    leg: str = "infer"
    origin_m: np.ndarray | None = None
    size_m: tuple[float, float] | None = None


@dataclass(frozen=True)
class TrialMeta:
    """Trial-level inputs of :func:`process_signals`."""

    trial_id: str
    animal_id: str
    body_mass_kg: float
    plates: tuple[PlateGeometry, ...]
    segment_table: com_stage.SegmentTable
    mirrored: bool = False
    source: str = "trial"


@dataclass
class TrialResult:
    """Everything computed for one trial.

    Attributes
    ----------
    steps : list of dict
        One row per stance (``STEP_COLUMNS``).
    trial : dict
        The trial row (``TRIAL_COLUMNS``).
    series : pandas.DataFrame
        Per-sample time series (filtered forces, CoPs, kinematic and fused CoM,
        velocity, leg lengths and angles, energies).
    criteria : list of Criterion
    warnings : list of str
    provenance : dict
        JSON-ready record of how the trial was read: ``filter`` (the designs used,
        from :func:`process_signals`) and, from :func:`process_trial`, the rest of
        :func:`trial_provenance`.
    """

    steps: list[dict[str, Any]]
    trial: dict[str, Any]
    series: pd.DataFrame
    criteria: list[criteria_stage.Criterion]
    warnings: list[str] = field(default_factory=list)
    provenance: dict[str, Any] = field(default_factory=dict)


@dataclass
class ProcessResult:
    """The batch: ``steps``, ``trials`` and ``failed`` frames and the per-trial series."""

    steps: pd.DataFrame
    trials: pd.DataFrame
    failed: pd.DataFrame
    series: dict[str, pd.DataFrame]
    provenance: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when no trial failed."""
        return self.failed.empty


# --------------------------------------------------------------------------- helpers


def _role(landmarks: Mapping[str, np.ndarray], role: str, source: str) -> np.ndarray:
    try:
        return com_stage.landmark_position(dict(landmarks), role)
    except KeyError:
        raise DataError(
            source, f"landmark role {role!r} is needed but not in the kinematics"
        ) from None


def _complete_contact(
    contacts: list[events_stage.Contact], plate: int, source: str
) -> events_stage.Contact:
    complete = [c for c in contacts if c.complete]
    if not complete:
        raise DataError(
            source,
            "no complete stance (touch-down and take-off) found on this plate",
            where=f"plate {plate}",
        )
    # one stance per plate in a trial; a second touch (a stumble, the tail) is the shorter one
    return max(complete, key=lambda c: c.duration_s)


def _infer_leg(
    plate: PlateGeometry,
    contact: events_stage.Contact,
    time: np.ndarray,
    cop: np.ndarray,
    toes: dict[str, np.ndarray],
    source: str = "trial",
) -> str:
    # The leg on the plate: trial.json's, or (infer) the toe tip nearest the CoP at
    # mid-contact. A declared leg is checked against that nearest toe: with the legs
    # swapped, the foot point at TD and TO would be the other leg's toe and every
    # length and angle silently wrong.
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
    if plate.leg not in LEG_SUFFIX:
        return nearest
    if nearest != plate.leg and math.isfinite(distance[nearest]):
        raise DataError(
            source,
            f"trial.json gives leg {plate.leg!r}, but at mid-contact the {nearest} toe tip is "
            f"{1000 * distance[nearest]:.0f} mm from the CoP and the {plate.leg} one "
            f"{1000 * distance[plate.leg]:.0f} mm: are the legs (or the toe landmarks) swapped?",
            where=f"plate {plate.id}, key 'leg'",
        )
    return plate.leg


def _stance_samples(contact: events_stage.Contact, time: np.ndarray) -> np.ndarray:
    """The samples from the one at or before TD to the one at or after TO, so that
    values interpolated at the (refined) TD and TO times come from the stance's own
    foot point."""
    first = max(0, int(np.searchsorted(time, contact.touchdown_s, side="right")) - 1)
    last = min(time.size - 1, int(np.searchsorted(time, contact.takeoff_s, side="left")))
    if not np.isfinite(contact.touchdown_s):
        first = 0
    if not np.isfinite(contact.takeoff_s):
        last = time.size - 1
    mask = np.zeros(time.size, dtype=bool)
    mask[first : last + 1] = True
    return mask


def _index_window(time: np.ndarray, start_s: float, end_s: float) -> tuple[int, int]:
    first = int(np.searchsorted(time, start_s, side="left"))
    last = int(np.searchsorted(time, end_s, side="right")) - 1
    return first, last


def _degrees(value: float) -> float:
    return float(math.degrees(value)) if math.isfinite(value) else math.nan


def _settings_digest(settings: Any) -> str:
    return settings.digest() if hasattr(settings, "digest") else ""


# --------------------------------------------------------------------------- the stages


def process_signals(
    forces: list[TimeSeries],
    kinematics: TimeSeries,
    meta: TrialMeta,
    *,
    settings: Mapping[str, Mapping[str, Any]],
) -> TrialResult:
    """Run filter -> events -> CoM -> legs -> parameters -> criteria on synchronized signals.

    Parameters
    ----------
    forces : list of TimeSeries
        One per plate, in ``meta.plates`` order, on ``kinematics.time``: ``force``
        (n, 3) N and ``cop`` (n, 3) m (NaN where invalid), travel frame (x forward, y up).
    kinematics : TimeSeries
        One (n, 3) channel per landmark role (m); needs ``toe_tip_l``, ``toe_tip_r``,
        ``hip_l``, ``hip_r`` and the roles of the segment table.
    meta : TrialMeta
        Ids, body mass, plate geometry, segment table.
    settings : Settings or mapping
        Sections ``filter``, ``events``, ``com``, ``legs``, ``params``, ``criteria``.

    Returns
    -------
    TrialResult
        Steps are the first two plates touched (in time order); the trial's angles
        are taken at the second one's touch-down.

    Raises
    ------
    DataError
        When a plate has no complete stance, fewer than two plates are loaded, a
        needed landmark is missing or the CoM cannot be fused.
    """
    source = meta.source
    f_set, e_set, c_set = settings["filter"], settings["events"], settings["com"]
    l_set, p_set, k_set = settings["legs"], settings["params"], settings["criteria"]
    g = float(c_set["gravity_m_s2"])
    mass = float(meta.body_mass_kg)
    warnings: list[str] = []
    if len(forces) != len(meta.plates):
        raise DataError(source, f"{len(forces)} force series for {len(meta.plates)} plates")
    if len(forces) < 2:
        raise DataError(
            source, "the method needs two plates (two consecutive stances)", where="key 'plates'"
        )
    time = kinematics.time
    for plate, series in zip(meta.plates, forces):
        if series.time.shape != time.shape or not np.allclose(series.time, time, rtol=0, atol=1e-9):
            raise DataError(
                source,
                "force series is not on the kinematic time base (synchronize first)",
                where=f"plate {plate.id}",
            )

    # -- filter (zero lag, corrected cutoff; NaN segments separately)
    force_f = [
        filter_timeseries(
            s,
            cutoff_hz=f_set["force_cutoff_hz"],
            order=f_set["order"],
            channels=["force", "cop"],
            label="force",
        )
        for s in forces
    ]
    landmark_channels = [
        n
        for n, v in kinematics.data.items()
        if v.ndim >= 2 and not n.startswith(("residual_", "gap_filled_"))
    ]
    kin_f = filter_timeseries(
        kinematics,
        cutoff_hz=f_set["kinematics_cutoff_hz"],
        order=f_set["order"],
        channels=landmark_channels,
        label="kinematics",
    )
    force_info = force_f[0].info["filter"]["force"]
    filter_columns = {
        "force_cutoff_hz": float(f_set["force_cutoff_hz"]),
        "kinematics_cutoff_hz": float(f_set["kinematics_cutoff_hz"]),
        "filter_order": int(f_set["order"]),
        "filter_effective_order": int(force_info["effective_order"]),
    }
    # Winter's residual analysis on the raw signals: a proposal, reported, not applied
    raw_vertical = np.sum([s["force"][:, 1] for s in forces], axis=0)
    raw_com_height = com_stage.kinematic_com(
        {n: kinematics[n] for n in landmark_channels}, meta.segment_table
    )[:, 1]
    residual_kwargs = {
        "order": int(f_set["order"]),
        "tail_fraction": float(f_set["residual_tail_fraction"]),
    }
    proposals = {
        "residual_force_cutoff_hz": propose_cutoff(
            raw_vertical, kinematics.sample_rate_hz, **residual_kwargs
        ),
        "residual_kinematics_cutoff_hz": propose_cutoff(
            raw_com_height, kinematics.sample_rate_hz, **residual_kwargs
        ),
    }
    landmarks = {n: kin_f[n] for n in landmark_channels}
    toes = {leg: _role(landmarks, f"toe_tip_{s}", source) for leg, s in LEG_SUFFIX.items()}
    hips = {leg: _role(landmarks, f"hip_{s}", source) for leg, s in LEG_SUFFIX.items()}

    # -- events per plate, leg assignment, step order
    force_arrays = [s["force"] for s in force_f]
    cops = [s["cop"] for s in force_f]
    contacts = []
    # Events on the unfiltered vertical force by default: the zero-lag low-pass
    # rounds the kink where the spring force returns to zero, so the filtered Fz
    # crosses threshold - hysteresis 1-2 ms late at take-off (measured on the
    # synthetic trials), which lengthens l_TO and biases k_hat.
    event_forces = (
        [s["force"] for s in forces] if e_set["detect_on_unfiltered_force"] else force_arrays
    )
    for plate, force in zip(meta.plates, event_forces):
        found = events_stage.plate_contacts(
            time,
            force[:, 1],
            force_threshold_n=e_set["force_threshold_n"],
            hysteresis_n=e_set["hysteresis_n"],
            min_contact_s=e_set["min_contact_s"],
            plate=plate.id,
        )
        contact = _complete_contact(found, plate.id, source)
        if e_set["edge_model"] == "linear_ramp":
            contact = events_stage.refine_edges(
                time,
                force[:, 1],
                contact,
                ramp_upper_n=e_set["ramp_upper_n"],
                max_shift_s=e_set["ramp_max_shift_s"],
            )
        contacts.append(contact)
    legs = [
        _infer_leg(p, c, time, cop, toes, source) for p, c, cop in zip(meta.plates, contacts, cops)
    ]
    order = sorted(range(len(contacts)), key=lambda i: contacts[i].touchdown_s)
    first, second = order[0], order[1]
    # The CoP lies under the stance foot: a plate geometry in the wrong unit (origin_m
    # or sensor_offset_h_m in mm) or a wrong rotation puts it far away, and every leg
    # length, angle and k would be silently wrong (docs/method.md, "Foot point").
    limit = float(l_set["max_cop_toe_distance_leg_lengths"])
    for i in order[:2]:
        ratio = legs_stage.cop_toe_distance_leg_lengths(
            cops[i], toes[legs[i]], hips[legs[i]], contacts[i].covers(time)
        )
        if ratio > limit:
            raise DataError(
                source,
                f"the CoP lies {ratio:.3g} leg lengths from the {legs[i]} toe tip in stance "
                f"(at most {limit:g} expected): are the plate's origin_m, sensor_offset_h_m or "
                "rotation wrong, or not in metres?",
                where=f"plate {meta.plates[i].id}",
            )
    if legs[first] == legs[second]:
        warnings.append(
            f"plates {meta.plates[first].id} and {meta.plates[second].id} carry the same leg ({legs[first]})"
        )

    # -- kinematic TD cross-check and the off-plate contacts of the same legs
    # The ground under each toe: its median height while its plate is loaded (robust
    # to the noise outlier that would set its lowest height; events.toe_ground_contacts).
    ground = {}
    for i in order:
        standing = toes[legs[i]][contacts[i].covers(time), 1]
        if np.isfinite(standing).any():
            ground.setdefault(legs[i], float(np.nanmedian(standing)))
    checks = {}
    for i in order:
        check = events_stage.check_touchdown(
            contacts[i],
            time,
            toes[legs[i]][:, 1],
            toe_contact_height_m=e_set["toe_contact_height_m"],
            td_tolerance_s=e_set["td_tolerance_s"],
            ground_height_m=ground.get(legs[i]),
        )
        checks[i] = check
        if check.warning():
            warnings.append(check.warning())
    a, b = contacts[first], contacts[second]
    toe_contacts = {
        leg: events_stage.toe_ground_contacts(
            time,
            toes[leg][:, 1],
            toe_contact_height_m=e_set["toe_contact_height_m"],
            min_contact_s=e_set["min_contact_s"],
            ground_height_m=ground.get(leg),
        )
        for leg in LEG_SUFFIX
    }
    # The window where every contact is on a plate: from the end of the second
    # leg's previous (off-plate) ground contact to the start of the first leg's
    # next one (docs/method.md).
    window_start, window_end = a.touchdown_s, b.takeoff_s
    off_plate = []
    for c in toe_contacts[legs[second]]:
        if math.isfinite(c.takeoff_s) and c.takeoff_s < b.touchdown_s - e_set["td_tolerance_s"]:
            if c.takeoff_s > window_start:
                window_start = c.takeoff_s
            off_plate.append(
                events_stage.Contact(-1, c.touchdown_s, c.takeoff_s, c.first_index, c.last_index)
            )
    for c in toe_contacts[legs[first]]:
        if math.isfinite(c.touchdown_s) and c.touchdown_s > a.takeoff_s + e_set["td_tolerance_s"]:
            if c.touchdown_s < window_end:
                window_end = c.touchdown_s
            off_plate.append(
                events_stage.Contact(-2, c.touchdown_s, c.takeoff_s, c.first_index, c.last_index)
            )
    all_contacts = [contacts[i] for i in order] + off_plate
    window = _index_window(time, window_start, window_end)
    if window[1] - window[0] < 3:
        raise DataError(
            source,
            f"no interval with every contact on a plate ({window_start:.4f}-{window_end:.4f} s)",
        )

    # -- centre of mass
    kinematic = com_stage.kinematic_com(landmarks, meta.segment_table)
    # NaN (outside a partially overlapping force record) stays NaN, so the fusion refuses it
    total_force = np.sum(force_arrays, axis=0)
    try:
        fusion = com_stage.fuse_com(
            time,
            total_force,
            kinematic,
            mass_kg=mass,
            window=window,
            gravity_m_s2=g,
            fit_initial_position=bool(c_set["fit_initial_position"]),
        )
    except ValueError as exc:
        raise DataError(source, f"CoM fusion failed: {exc}") from None
    loaded = events_stage.contact_count(time, [contacts[i] for i in order]) > 0
    quality = {
        "com_fit_residual_rms_m": float(np.sqrt(np.sum(fusion.fit.residual_rms_m**2))),
        "com_fused_kinematic_rms_m": fusion.rms_distance_m,
        "mean_vertical_force_bw": fusion.mean_vertical_force_bw,
        "unloaded_force_rms_n": com_stage.unloaded_force_rms(total_force, ~loaded),
    }

    # -- support phases between the first TD and the last TO
    phases = events_stage.support_phases(all_contacts, start_s=a.touchdown_s, end_s=b.takeoff_s)
    count = events_stage.contact_count(time, all_contacts)
    # the double support of the step: the overlap of the two plates' stances
    double_support = float(max(0.0, a.takeoff_s - b.touchdown_s))

    # -- per-stance parameters
    plane = l_set["plane"]
    feet = [
        legs_stage.foot_point(
            cop,
            toes[leg],
            stance=_stance_samples(contact, time),
            invalid_cop=l_set["invalid_cop_foot"],
        )
        for cop, leg, contact in zip(cops, legs, contacts)
    ]
    steps = []
    stance_params = []
    cop_outside = []
    for step_number, i in enumerate(order[:2], start=1):
        plate, contact = meta.plates[i], contacts[i]
        single = (count == 1) & contact.covers(time)
        p = params_stage.stance_parameters(
            time,
            plate=plate.id,
            leg=legs[i],
            touchdown_s=contact.touchdown_s,
            takeoff_s=contact.takeoff_s,
            com=fusion.fused,
            com_velocity=fusion.velocity,
            foot=feet[i],
            grf=force_arrays[i],
            single_support=single,
            mass_kg=mass,
            gravity_m_s2=g,
            plane=plane,
        )
        stance_params.append(p)
        if plate.size_m is not None and plate.origin_m is not None:
            outside = criteria_stage.cop_outside_distance(
                cops[i], origin_m=plate.origin_m, size_m=plate.size_m
            )
        else:
            outside = math.nan
        cop_outside.append(outside)
        check = checks[i]
        steps.append(
            {
                "trial_id": meta.trial_id,
                "animal_id": meta.animal_id,
                "step": step_number,
                **p.as_row(),
                "kinematic_touchdown_s": check.kinematic_touchdown_s,
                "touchdown_difference_s": check.difference_s,
                "touchdown_check_ok": check.within_tolerance,
                "cop_outside_m": outside,
                **quality,
                **filter_columns,
            }
        )
        if p.status != params_stage.STATUS_OK:
            warnings.append(f"plate {plate.id}: {p.status}")

    # -- angles at the second plate's TD and their courses before it
    old_leg, new_leg = legs[first], legs[second]
    td = b.touchdown_s
    hip_centre = 0.5 * (hips["left"] + hips["right"])
    at = legs_stage.interpolate_rows
    com_td = at(time, fusion.fused, td)
    foot_old_td, foot_new_td = at(time, feet[first], td), at(time, feet[second], td)
    alpha0 = float(legs_stage.orientation(com_td, foot_new_td))
    phi0 = float(legs_stage.aperture(com_td, foot_old_td, foot_new_td))
    phi_leg0 = float(
        legs_stage.aperture(
            at(time, hip_centre, td), at(time, toes[old_leg], td), at(time, toes[new_leg], td)
        )
    )
    alpha_leg0 = float(
        legs_stage.orientation(at(time, hips[new_leg], td), at(time, toes[new_leg], td))
    )
    course = legs_stage.pre_touchdown_course(
        time,
        td,
        window_s=l_set["pre_td_window_s"],
        com=fusion.fused,
        hip_swing=hips[new_leg],
        hip_centre=hip_centre,
        toe_swing=toes[new_leg],
        toe_stance=toes[old_leg],
        foot_stance=feet[first],
    )
    tolerance = math.radians(l_set["plateau_tolerance_deg"])
    plateau_phi = legs_stage.plateau_onset(course.time_to_td_s, course.phi, tolerance=tolerance)
    plateau_phi_leg = legs_stage.plateau_onset(
        course.time_to_td_s, course.phi_leg, tolerance=tolerance
    )
    mp_time, mp_alpha = legs_stage.maximum_protraction(course.time_to_td_s, course.alpha_leg)

    # -- energies and the phase shift over the first step
    ep = energy_stage.potential_energy(fusion.fused, mass, gravity_m_s2=g)
    ek = energy_stage.kinetic_energy(fusion.velocity, mass)
    step_time = b.touchdown_s - a.touchdown_s
    shift = energy_stage.phase_shift_deg(
        time, ep, ek, start_s=a.touchdown_s, step_s=step_time, period=p_set["phase_period"]
    )

    # -- criteria
    speed_diff = criteria_stage.speed_difference(
        stance_params[0].speed_m_s, stance_params[1].speed_m_s
    )
    aerial = criteria_stage.aerial_duration(phases)
    worst_cop = max(cop_outside) if not any(math.isnan(v) for v in cop_outside) else math.nan
    criteria = criteria_stage.evaluate_criteria(
        cop_outside_m=worst_cop,
        speed_difference_value=speed_diff,
        aerial_s=aerial,
        phase_shift_value_deg=shift,
        cop_margin_m=k_set["cop_margin_m"],
        max_speed_difference=k_set["max_speed_difference"],
        max_aerial_s=k_set["max_aerial_s"],
        max_phase_shift_deg=k_set["max_phase_shift_deg"],
    )
    reasons = criteria_stage.reject_reasons(criteria)

    def mean_of(name: str) -> float:
        values = [getattr(p, name) for p in stance_params]
        return float(np.mean(values)) if all(math.isfinite(v) for v in values) else math.nan

    trial_row = {
        "trial_id": meta.trial_id,
        "animal_id": meta.animal_id,
        "body_mass_kg": mass,
        "n_steps": len(stance_params),
        "step_time_s": step_time,
        "alpha0_deg": _degrees(alpha0),
        "phi0_deg": _degrees(phi0),
        "phi_leg0_deg": _degrees(phi_leg0),
        "alpha_leg0_deg": _degrees(alpha_leg0),
        "aperture_plateau_onset_s": plateau_phi,
        "aperture_leg_plateau_onset_s": plateau_phi_leg,
        "max_protraction_before_td_s": mp_time,
        "alpha_leg_mp_deg": _degrees(mp_alpha),
        "phase_shift_deg": shift,
        "k_hat_mean": mean_of("k_hat"),
        "gr_mean": mean_of("gr"),
        "psi_mean": mean_of("psi"),
        "speed_m_s": mean_of("speed_m_s"),
        "double_support_s": double_support,
        "aerial_s": aerial,
        "cop_outside_m": worst_cop,
        "cop_margin_m": float(k_set["cop_margin_m"]),
        "speed_difference": speed_diff,
        "max_speed_difference": float(k_set["max_speed_difference"]),
        "max_aerial_s": float(k_set["max_aerial_s"]),
        "max_phase_shift_deg": float(k_set["max_phase_shift_deg"]),
        "accepted": not reasons,
        "reject_reasons": "; ".join(reasons),
        "warnings": "; ".join(warnings),
        "window_start_s": float(time[window[0]]),
        "window_end_s": float(time[window[1]]),
        **quality,
        **filter_columns,
        **proposals,
        "mirrored": bool(meta.mirrored),
        "settings_digest": _settings_digest(settings),
    }

    # -- per-sample series
    columns: dict[str, np.ndarray] = {"time_s": time, "contact_count": count}
    for plate, force, cop, foot in zip(meta.plates, force_arrays, cops, feet):
        for axis, suffix in enumerate("xyz"):
            columns[f"force_p{plate.id}_{suffix}_n"] = force[:, axis]
        for axis, suffix in enumerate("xyz"):
            columns[f"cop_p{plate.id}_{suffix}_m"] = cop[:, axis]
        columns[f"leg_length_p{plate.id}_m"] = legs_stage.leg_length(
            fusion.fused, foot, plane=plane
        )
        columns[f"alpha_p{plate.id}_deg"] = np.degrees(legs_stage.orientation(fusion.fused, foot))
    for name, values in (("com_kinematic", kinematic), ("com_fused", fusion.fused)):
        for axis, suffix in enumerate("xyz"):
            columns[f"{name}_{suffix}_m"] = values[:, axis]
    for axis, suffix in enumerate("xyz"):
        columns[f"com_velocity_{suffix}_m_s"] = fusion.velocity[:, axis]
    for leg, s in LEG_SUFFIX.items():
        columns[f"alpha_leg_{s}_deg"] = np.degrees(legs_stage.orientation(hips[leg], toes[leg]))
    columns["phi_deg"] = np.degrees(legs_stage.aperture(fusion.fused, feet[first], toes[new_leg]))
    columns["phi_leg_deg"] = np.degrees(
        legs_stage.aperture(hip_centre, toes[old_leg], toes[new_leg])
    )
    columns["ep_j"] = ep
    columns["ek_j"] = ek
    columns["in_com_window"] = (np.arange(time.size) >= window[0]) & (
        np.arange(time.size) <= window[1]
    )
    series = pd.DataFrame(columns)
    # the filter designs (requested and Winter-corrected design cutoff, orders, samples
    # left unfiltered) for provenance/<trial_id>.json; the tables carry the cutoffs
    filters = {"force": [s.info["filter"]["force"] for s in force_f]}
    filters["kinematics"] = kin_f.info["filter"]["kinematics"]
    return TrialResult(steps, trial_row, series, criteria, warnings, provenance={"filter": filters})


# --------------------------------------------------------------------------- trial folders


def trial_meta(trial: Any, settings: Mapping[str, Mapping[str, Any]]) -> TrialMeta:
    """:class:`TrialMeta` from a :class:`pipeline.trial.Trial` (plate origins into the travel frame)."""
    plates = []
    for spec in trial.plates:
        origin = (
            None
            if spec.origin_m is None
            else trial.to_travel_frame(np.asarray(spec.origin_m, dtype=float))
        )
        size = None if spec.size_m is None else (float(spec.size_m[0]), float(spec.size_m[1]))
        plates.append(PlateGeometry(int(spec.id), str(spec.leg), origin, size))
    table_name = trial.segment_table or settings["com"]["default_segment_table"]
    if not str(table_name).startswith("builtin:"):
        table_name = trial.path(table_name, key="segment_table")  # refuses paths leaving the folder
    table = com_stage.load_segment_table(table_name)
    return TrialMeta(
        trial_id=trial.trial_id,
        animal_id=trial.animal_id,
        body_mass_kg=float(trial.body_mass_kg),
        plates=tuple(plates),
        segment_table=table,
        mirrored=bool(trial.mirrored),
        source=trial.source,
    )


def load_synchronized(trial: Any, settings: Mapping[str, Mapping[str, Any]]):
    """Forces and kinematics of a trial on one time base (the ingest and sync stages)."""
    from pipeline import kinematics as kinematics_stage
    from pipeline.ingest.forces import load_trial_forces
    from pipeline.sync import synchronize_trial
    from pipeline.trial import kinematics_problems

    forces = load_trial_forces(trial, settings)  # already rotated into the travel frame
    kinematics = kinematics_stage.load_trial_kinematics(
        trial.trial_dir, trial.kinematics, trial.landmarks, settings=settings
    )
    # NaN-only landmarks, wrong length unit, y not up, wrong direction of travel
    problems = kinematics_problems(trial, kinematics, settings=settings)
    if problems:
        raise problems[0]
    return synchronize_trial(trial, kinematics_in_travel_frame(kinematics, trial), forces, settings)


def kinematics_in_travel_frame(kinematics: TimeSeries, trial: Any) -> TimeSeries:
    """Landmarks rotated into the travel frame (+x the direction of travel), the flip recorded.

    A trial run towards −x (``direction_of_travel`` in ``trial.json``) is rotated by
    180° about the vertical, as its forces are (:func:`pipeline.ingest.forces.load_trial_forces`),
    so that both streams share the frame the stages assume.
    """
    if not trial.mirrored:
        return kinematics
    rotated = {
        name: trial.to_travel_frame(values)
        for name, values in kinematics.data.items()
        if values.ndim == 2 and values.shape[1] == 3
    }
    return kinematics.with_data(rotated, mirrored=True)


def process_trial(
    trial_dir: str | os.PathLike, *, settings: Mapping[str, Mapping[str, Any]]
) -> TrialResult:
    """Process one trial folder (load, synchronize, :func:`process_signals`)."""
    from pipeline.trial import load_trial

    trial = load_trial(trial_dir)
    synced = load_synchronized(trial, settings)
    meta = trial_meta(trial, settings)
    result = process_signals(synced.forces, synced.kinematics, meta, settings=settings)
    result.provenance = {**trial_provenance(trial, synced, settings), **result.provenance}
    return result


def trial_provenance(trial: Any, synced: Any, settings: Any) -> dict[str, Any]:
    """How one trial was read: the record ``write_outputs`` puts in ``provenance/<trial_id>.json``.

    Holds the synchronization actually used (method, ``force_offset_s`` found, trigger
    time, resampling), each plate's ingest record
    (calibration source, bias, drift), the kinematics record (files, pixel convention,
    reconstruction residuals, gaps filled and left "longer gaps ... are
    reported") and the image-intensifier undistortion models, fitted once per grid
    image: ``undistortion_models`` maps a file name to the model's ``to_dict()``,
    which ``write_outputs`` writes as ``provenance/undistortion/<name>`` — the JSON
    that ``kinematics.undistortion.model_file`` reads, so a fit can be reused for
    other trials (saved in the output's provenance, never beside the raw
    data). All values are JSON-ready (numpy converted on writing).
    """
    import hashlib
    import json

    from pipeline.fileio import _json_default

    kinematics_info = dict(synced.kinematics.info)
    models = {}
    cameras = {}
    for camera, model in (kinematics_info.pop("undistortion", None) or {}).items():
        if not isinstance(model, dict):
            cameras[camera] = model
            continue
        text = json.dumps(model, sort_keys=True, default=_json_default)
        name = f"{hashlib.sha256(text.encode()).hexdigest()[:16]}.json"
        models[name] = model
        cameras[camera] = {"model_file": f"undistortion/{name}", "fit": model.get("info")}
    kinematics_info["undistortion"] = cameras
    plates = []
    for plate in synced.forces:
        record = dict(plate.info)
        record.pop("sync", None)
        plates.append(record)
    return {
        "schema": "groundrun.provenance/1",
        "trial_id": trial.trial_id,
        "trial_dir": str(trial.trial_dir),
        "mirrored": bool(trial.mirrored),
        "settings_digest": _settings_digest(settings),
        "sync": {
            "method": synced.method,
            "force_offset_s": synced.force_offset_s,
            "trigger_time_s": synced.trigger_time_s,
            "resampling": synced.resampling,
            **synced.info,
        },
        "plates": plates,
        "kinematics": kinematics_info,
        "undistortion_models": models,
    }


def _frame(rows: list[dict[str, Any]], columns: list[str]) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=columns)
    return frame


def write_outputs(result: ProcessResult, out_dir: str | os.PathLike) -> list[Path]:
    """Write the tables, ``series/<trial_id>.parquet`` and ``provenance/<trial_id>.json`` atomically.

    ``provenance/undistortion/<name>.json`` holds each undistortion model fitted
    (see :func:`trial_provenance`), named by its content. Series and provenance
    files of trials not in ``result`` (left by an earlier batch in the same folder)
    are removed, so that the folder describes this batch only.
    """
    from pipeline.fileio import write_csv_atomic, write_json_atomic, write_parquet_atomic

    out = Path(out_dir)
    written = [
        write_csv_atomic(out / "steps.csv", result.steps),
        write_csv_atomic(out / "trials.csv", result.trials),
        write_csv_atomic(out / "failed.csv", result.failed),
    ]
    for trial_id, series in result.series.items():
        written.append(
            write_parquet_atomic(out / "series" / f"{_safe_name(trial_id)}.parquet", series)
        )
    for trial_id, record in result.provenance.items():
        record = dict(record)
        for name, model in record.pop("undistortion_models", {}).items():
            destination = out / "provenance" / "undistortion" / name
            if not destination.exists():  # named by content: an existing file is this model
                write_json_atomic(destination, model)
            written.append(destination)
        written.append(
            write_json_atomic(out / "provenance" / f"{_safe_name(trial_id)}.json", record)
        )
    _remove_stale_outputs(out, written)
    return written


def _remove_stale_outputs(out: Path, written: list[Path]) -> None:
    # A reused output folder must not keep series/provenance files of trials that are
    # not in this batch: users glob series/*.parquet. Only these tool-owned files go.
    keep = {Path(p).resolve() for p in written}
    for pattern in ("series/*.parquet", "provenance/*.json", "provenance/undistortion/*.json"):
        for path in out.glob(pattern):
            if path.resolve() not in keep:
                path.unlink()


def _safe_name(trial_id: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in str(trial_id))


def process_one(
    trial_dir: str | os.PathLike, settings: Mapping[str, Mapping[str, Any]]
) -> tuple[str, Any]:
    """Process one trial and never raise: ``("ok", TrialResult)`` or ``("failed", one-line error)``.

    This is the unit of work a batch sends to its workers.
    """
    try:
        return "ok", process_trial(trial_dir, settings=settings)
    except GroundrunError as exc:
        return "failed", str(exc)
    except Exception as exc:  # a bug, not bad input: still one line, and the batch goes on
        return "failed", f"internal error: {type(exc).__name__}: {exc}".replace("\n", " ")


def collect(trial_dirs: list[Path], outcomes: list[tuple[str, Any]]) -> ProcessResult:
    """Assemble the batch tables from :func:`process_one`'s outcomes, in trial order."""
    step_rows: list[dict[str, Any]] = []
    trial_rows: list[dict[str, Any]] = []
    failed_rows: list[dict[str, Any]] = []
    series: dict[str, pd.DataFrame] = {}
    provenance: dict[str, dict[str, Any]] = {}
    first_dir: dict[str, Path] = {}
    for trial_dir, (status, value) in zip(trial_dirs, outcomes):
        if status == "failed":
            failed_rows.append(
                {"trial_dir": str(trial_dir), "trial_id": _trial_id_of(trial_dir), "error": value}
            )
            continue
        trial_id = value.trial["trial_id"]
        if trial_id in first_dir:
            # series/<trial_id>.parquet and users' joins are keyed by the id: a second
            # trial with it would overwrite the first's series and double its rows.
            error = DataError(
                Path(trial_dir) / "trial.json",
                f"trial id {trial_id!r} is already used by {first_dir[trial_id]}; "
                "trial ids must be unique within a batch",
                where="key 'trial_id'",
            )
            failed_rows.append(
                {"trial_dir": str(trial_dir), "trial_id": trial_id, "error": str(error)}
            )
            continue
        first_dir[trial_id] = Path(trial_dir)
        step_rows.extend(value.steps)
        trial_rows.append(value.trial)
        series[value.trial["trial_id"]] = value.series
        if value.provenance:
            provenance[trial_id] = value.provenance
    return ProcessResult(
        steps=_frame(step_rows, STEP_COLUMNS),
        trials=_frame(trial_rows, TRIAL_COLUMNS),
        failed=_frame(failed_rows, FAILED_COLUMNS),
        series=series,
        provenance=provenance,
    )


def process_trials(
    trial_dirs: Iterable[str | os.PathLike],
    *,
    settings: Mapping[str, Mapping[str, Any]],
    out_dir: str | os.PathLike | None = None,
    progress: bool = True,
    backend: str = "serial",
    workers: int | None = None,
    scheduler: str | None = None,
) -> ProcessResult:
    """Process a batch of trial folders; a trial that cannot be processed goes to ``failed``.

    Parameters
    ----------
    trial_dirs : iterable of path-like
        Trial folders (each holding ``trial.json``).
    settings : Settings
        From :func:`pipeline.settings.load_settings`.
    out_dir : path-like, optional
        Where to write the tables and series (atomically); nothing is written if None.
    progress : bool
        Show a tqdm progress bar on stderr.
    backend : {"serial", "pool", "dask"}
        Where trials run: in this process, on a local process pool (``workers``
        processes, default all cores), or on Dask (a LocalCluster of ``workers``
        processes, or the running scheduler at ``scheduler``) — the scan engine's
        backends (:mod:`pipeline.scan.engine`). Results do not depend on it.

    Returns
    -------
    ProcessResult
        ``steps`` (one row per stance), ``trials`` (one row per processed trial,
        accepted or rejected), ``failed`` (trial folder, trial id if known, the
        one-line error) and ``series`` (per-trial time-series frames), in the
        order of ``trial_dirs``.
    """
    import concurrent.futures as cf

    from tqdm import tqdm

    from pipeline.scan.engine import open_backend

    trial_dirs = [Path(p) for p in trial_dirs]
    if out_dir is not None:
        check_output_folder(out_dir, trial_dirs)
    if backend == "pool" and len(trial_dirs) <= 1:
        backend = "serial"  # no pool start-up for a single trial
    outcomes: list[tuple[str, Any] | None] = [None] * len(trial_dirs)
    with open_backend(backend, workers=workers, scheduler=scheduler) as executor:
        with tqdm(total=len(trial_dirs), desc="trials", unit="trial", disable=not progress) as bar:
            futures = {}
            for i, d in enumerate(trial_dirs):
                future = executor.submit(process_one, str(d), settings)
                futures[future] = i
                if future.done():  # the serial backend runs each trial as it is submitted
                    outcomes[i] = future.result()
                    bar.update(1)
            running = [f for f, i in futures.items() if outcomes[i] is None]
            for future in cf.as_completed(running):
                outcomes[futures[future]] = future.result()
                bar.update(1)
    result = collect(trial_dirs, outcomes)
    if out_dir is not None:
        write_outputs(result, out_dir)
    return result


def check_output_folder(
    out_dir: str | os.PathLike, trial_dirs: Iterable[str | os.PathLike]
) -> None:
    """Refuse an output folder that is, or lies inside, one of the trial folders.

    Nothing is ever written beside raw data (docs/CONTRIBUTING.md).

    Raises
    ------
    UsageError
        Naming the output folder and the trial folder it lies in.
    """
    from pipeline.errors import UsageError

    out = Path(out_dir).resolve()
    for trial_dir in trial_dirs:
        folder = Path(trial_dir).resolve()
        if out == folder or folder in out.parents:
            raise UsageError(
                f"--out {out_dir}: lies inside the trial folder {trial_dir}; outputs are never "
                "written beside raw data, choose a folder outside the trials"
            )


def _trial_id_of(trial_dir: Path) -> str:
    try:
        from pipeline.trial import read_trial_json

        _, spec = read_trial_json(trial_dir)
        return str(spec.get("trial_id", ""))
    except (GroundrunError, OSError):
        return ""
