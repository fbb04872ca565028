"""One trial to template parameters: the paper's method stages in order (section 2.1).

``process_trial(trial_dir, settings=...)`` runs::

    load_trial -> load_synchronized (forces + kinematics on one time base, workflow.load)
      -> filter -> events -> stances and legs -> CoM (kinematic, fused) -> parameters
      -> touch-down angles -> energies -> the four criteria

The processing after synchronization is :func:`process_signals`, a function of the
synchronized signals, a :class:`TrialMeta` and the settings, which tests and
analysts can call directly; each of its steps below is a short call of a
:mod:`pipeline.method` stage with keyword options taken from the settings. A trial
that fails a criterion is processed and kept (``accepted = False``,
``reject_reasons``). The definitions are in ``docs/method.md``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from pipeline.errors import CheckFinding, DataError
from pipeline.io.segment_table import load_segment_table
from pipeline.method import com as com_stage
from pipeline.method import criteria as criteria_stage
from pipeline.method import diagnostics as diagnostics_stage
from pipeline.method import energy as energy_stage
from pipeline.method import events as events_stage
from pipeline.method import legs as legs_stage
from pipeline.method import stances as stances_stage
from pipeline.method.stances import LEG_SUFFIX
from pipeline.physics.filter import design_lowpass, filter_timeseries, propose_cutoff
from pipeline.timeseries import TimeSeries
from pipeline.trial import Trial, load_trial
from pipeline.workflow.load import load_synchronized, mean_force_finding
from pipeline.workflow.outputs import settings_digest, trial_provenance
from pipeline.workflow.tables import (
    FilteredSignals,
    PlateGeometry,
    Stances,
    TrialMeta,
    series_frame,
    step_rows,
    trial_criteria,
    trial_table_row,
)

Settings = Mapping[str, Mapping[str, Any]]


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
    check_figure_png : bytes or None
        The trial's check figure, when the batch worker drew it
        (:func:`pipeline.workflow.batch.process_one` with ``check_figure``).
    uncertainty : TrialUncertainty or None
        The Monte Carlo (:mod:`pipeline.workflow.uncertainty`), when one was run.
    fits, fit_series : list of dict and DataFrame, or None
        With ``fits``: the trial's rows of ``fits.csv`` and the fitted GRF
        (:mod:`pipeline.workflow.fits`); empty for a rejected trial; None without.
    """

    steps: list[dict[str, Any]]
    trial: dict[str, Any]
    series: pd.DataFrame
    criteria: list[criteria_stage.Criterion]
    warnings: list[str] = field(default_factory=list)
    provenance: dict[str, Any] = field(default_factory=dict)
    check_figure_png: bytes | None = None
    uncertainty: Any = None
    fits: list[dict[str, Any]] | None = None
    fit_series: pd.DataFrame | None = None


def _role(landmarks: Mapping[str, np.ndarray], role: str, source: str) -> np.ndarray:
    try:
        return com_stage.landmark_position(dict(landmarks), role)
    except KeyError:
        raise DataError(
            source, f"landmark role {role!r} is needed but not in the kinematics"
        ) from None


def _check_signals(forces: list[TimeSeries], kinematics: TimeSeries, meta: TrialMeta) -> None:
    source = meta.source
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


def _as_settings_error(
    exc: DataError, settings: Any, forces: list[TimeSeries], kinematics: TimeSeries
) -> DataError:
    # A cutoff the trial's sample rate cannot carry is a setting's fault: name the
    # settings file and the full key, not the filter function's argument.
    if exc.source != "argument" or exc.where != "key 'cutoff_hz'":
        return exc
    cutoffs = settings["filter"]
    for key, series in (("force_cutoff_hz", forces[0]), ("kinematics_cutoff_hz", kinematics)):
        nyquist = series.sample_rate_hz / 2.0
        if not 0 < float(cutoffs[key]) < nyquist:
            return DataError(
                getattr(settings, "source", "settings"),
                f"{float(cutoffs[key]):g} Hz is not below the Nyquist frequency {nyquist:g} Hz "
                f"of this trial's {series.sample_rate_hz:g} Hz signals",
                where=f"key 'filter.{key}'",
            )
    return exc


def _filter_signals(
    forces: list[TimeSeries],
    kinematics: TimeSeries,
    meta: TrialMeta,
    f_set: Mapping[str, Any],
    *,
    residual_analysis: bool = True,
) -> FilteredSignals:
    """Zero-lag filters (corrected cutoff; NaN segments separately) and Winter's proposals.

    Without ``residual_analysis`` the proposals are NaN (the Monte Carlo's draws, which
    need only the filtered signals).
    """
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
    columns = {
        "force_cutoff_hz": float(f_set["force_cutoff_hz"]),
        "kinematics_cutoff_hz": float(f_set["kinematics_cutoff_hz"]),
        "filter_order": int(f_set["order"]),
        "filter_effective_order": int(force_info["effective_order"]),
    }
    if not residual_analysis:
        proposals = dict.fromkeys(
            ("residual_force_cutoff_hz", "residual_kinematics_cutoff_hz"), math.nan
        )
        return FilteredSignals(force_f, kin_f, landmark_channels, columns, proposals)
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
    return FilteredSignals(force_f, kin_f, landmark_channels, columns, proposals)


def _plate_stances(
    time: np.ndarray,
    event_forces: list[np.ndarray],
    cops: list[np.ndarray],
    toes: dict[str, np.ndarray],
    hips: dict[str, np.ndarray],
    meta: TrialMeta,
    settings: Settings,
    warnings: list[str],
) -> Stances:
    """Events per plate, leg assignment, step order, kinematic TD check, on-plate window."""
    source = meta.source
    e_set, l_set = settings["events"], settings["legs"]
    contacts = []
    for plate, force in zip(meta.plates, event_forces):
        found = events_stage.plate_contacts(
            time,
            force[:, 1],
            force_threshold_n=e_set["force_threshold_n"],
            hysteresis_n=e_set["hysteresis_n"],
            min_contact_s=e_set["min_contact_s"],
            plate=plate.id,
        )
        contact = stances_stage.complete_contact(found, plate=plate.id, source=source)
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
        stances_stage.infer_leg(c, time, cop, toes, declared_leg=p.leg, plate=p.id, source=source)
        for p, c, cop in zip(meta.plates, contacts, cops)
    ]
    order = sorted(range(len(contacts)), key=lambda i: contacts[i].touchdown_s)
    first, second = order[0], order[1]
    # The CoP lies under the stance foot: a plate geometry in the wrong unit (origin_m
    # or sensor_offset_h_m in mm) or a wrong rotation puts it far away, and every leg
    # length, angle and k would be silently wrong (docs/method.md, "Foot point").
    limit = float(l_set["max_cop_toe_distance_leg_lengths"])
    action = settings["checks"]["cop_toe_distance"]
    for i in order[:2]:
        ratio = legs_stage.cop_toe_distance_leg_lengths(
            cops[i], toes[legs[i]], hips[legs[i]], contacts[i].covers(time)
        )
        if ratio > limit:
            finding = CheckFinding(
                source,
                f"the CoP lies {ratio:.3g} leg lengths from the {legs[i]} toe tip in stance "
                f"(at most legs.max_cop_toe_distance_leg_lengths = {limit:g} expected): are the "
                "plate's origin_m, sensor_offset_h_m or rotation wrong, or not in metres?",
                check="cop_toe_distance",
                where=f"plate {meta.plates[i].id}",
            )
            if action == "error" or ratio > IMPOSSIBLE_COP_TOE_LEG_LENGTHS:
                raise finding
            if action == "warn":
                warnings.append(str(finding))
    if legs[first] == legs[second]:
        warnings.append(
            f"plates {meta.plates[first].id} and {meta.plates[second].id} carry the same leg ({legs[first]})"
        )

    # The ground under each toe: its median height while its plate is loaded (robust
    # to the noise outlier that would set its lowest height; events.toe_ground_contacts).
    ground = {}
    for i in order:
        standing = toes[legs[i]][contacts[i].covers(time), 1]
        if np.isfinite(standing).any():
            ground.setdefault(legs[i], float(np.nanmedian(standing)))
    checks = {}
    takeoff_checks = {}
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
        takeoff_checks[i] = diagnostics_stage.check_takeoff(
            contacts[i],
            time,
            toes[legs[i]][:, 1],
            toe_contact_height_m=e_set["toe_contact_height_m"],
            ground_height_m=ground.get(legs[i]),
        )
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
    window_start, window_end, off_plate = stances_stage.on_plate_window(
        contacts[first],
        contacts[second],
        second_leg_contacts=toe_contacts[legs[second]],
        first_leg_contacts=toe_contacts[legs[first]],
        td_tolerance_s=e_set["td_tolerance_s"],
    )
    window = stances_stage.index_window(time, window_start, window_end)
    if window[1] - window[0] < 3:
        raise DataError(
            source,
            f"no interval with every contact on a plate ({window_start:.4f}-{window_end:.4f} s)",
        )
    all_contacts = [contacts[i] for i in order] + off_plate
    return Stances(contacts, legs, order, checks, all_contacts, window, takeoff_checks)


def _fuse_com(
    time: np.ndarray,
    force_arrays: list[np.ndarray],
    landmarks: dict[str, np.ndarray],
    stances: Stances,
    meta: TrialMeta,
    c_set: Mapping[str, Any],
    com_offset_m: np.ndarray | None = None,
) -> tuple[np.ndarray, com_stage.ComFusion, dict[str, float]]:
    """Kinematic CoM, the fused CoM over the on-plate window and the fusion's quality columns."""
    kinematic = com_stage.kinematic_com(landmarks, meta.segment_table)
    if com_offset_m is not None:
        kinematic = kinematic + com_offset_m
    # NaN (outside a partially overlapping force record) stays NaN, so the fusion refuses it
    total_force = np.sum(force_arrays, axis=0)
    try:
        fusion = com_stage.fuse_com(
            time,
            total_force,
            kinematic,
            mass_kg=float(meta.body_mass_kg),
            window=stances.window,
            gravity_m_s2=float(c_set["gravity_m_s2"]),
            fit_initial_position=bool(c_set["fit_initial_position"]),
        )
    except ValueError as exc:
        raise DataError(meta.source, f"CoM fusion failed: {exc}") from None
    loaded = events_stage.contact_count(time, [stances.contacts[i] for i in stances.order]) > 0
    quality = {
        "com_fit_residual_rms_m": float(np.sqrt(np.sum(fusion.fit.residual_rms_m**2))),
        "com_fused_kinematic_rms_m": fusion.rms_distance_m,
        "mean_vertical_force_bw": fusion.mean_vertical_force_bw,
        "unloaded_force_rms_n": com_stage.unloaded_force_rms(total_force, ~loaded),
    }
    return kinematic, fusion, quality


def _trunk_direction(landmarks: Mapping[str, np.ndarray], n_samples: int) -> np.ndarray:
    """The trunk axis per sample from the trunk markers (the lab x axis without two of them)."""
    if "trunk" in landmarks:
        trunk = np.asarray(landmarks["trunk"])
        markers = [trunk[:, j] for j in range(trunk.shape[1])] if trunk.ndim == 3 else [trunk]
    else:
        markers = [v for k, v in sorted(landmarks.items()) if k.startswith("trunk_")]
    if not markers:
        return np.tile([1.0, 0.0], (n_samples, 1))
    return diagnostics_stage.trunk_axis(markers)


def _touchdown_angles(
    time: np.ndarray,
    stances: Stances,
    fusion: com_stage.ComFusion,
    feet: list[np.ndarray],
    hips: dict[str, np.ndarray],
    toes: dict[str, np.ndarray],
    l_set: Mapping[str, Any],
) -> stances_stage.TouchdownAngles:
    """The angles at the second stance's touch-down, the old leg standing, the new one landing."""
    old_leg, new_leg = stances.legs[stances.first], stances.legs[stances.second]
    return stances_stage.touchdown_angles(
        time,
        stances.contacts[stances.second].touchdown_s,
        com=fusion.fused,
        foot_stance=feet[stances.first],
        foot_swing=feet[stances.second],
        hip_centre=0.5 * (hips["left"] + hips["right"]),
        hip_swing=hips[new_leg],
        toe_stance=toes[old_leg],
        toe_swing=toes[new_leg],
        pre_td_window_s=l_set["pre_td_window_s"],
        plateau_tolerance_rad=math.radians(l_set["plateau_tolerance_deg"]),
    )


def process_signals(
    forces: list[TimeSeries],
    kinematics: TimeSeries,
    meta: TrialMeta,
    *,
    settings: Settings,
    com_offset_m: np.ndarray | None = None,
    residual_analysis: bool = True,
    fits: bool = False,
    fit_window: str = "on_plate",
) -> TrialResult:
    """Run filter -> events -> stances -> CoM -> parameters -> angles -> criteria on synchronized signals.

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
        Sections ``filter``, ``events``, ``com``, ``legs``, ``params``, ``criteria``,
        ``diagnostics``.
    com_offset_m : ndarray, shape (n, 3), optional
        Added to the kinematic CoM before the fusion (m): an error of the segment model's
        CoM, as the uncertainty analysis draws it (:mod:`pipeline.workflow.uncertainty`).
    residual_analysis : bool
        Run Winter's residual analysis for the ``residual_*_cutoff_hz`` proposals (NaN
        without it).
    fits : bool
        Also fit the BSLIP family to each stance of an accepted trial
        (:func:`pipeline.workflow.fits.trial_fits`, about 0.3 s of CPU per stance).
    fit_window : {"on_plate", "stance"}
        The fit window (:mod:`pipeline.workflow.fits`).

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
    l_set, p_set = settings["legs"], settings["params"]
    g = float(settings["com"]["gravity_m_s2"])
    mass = float(meta.body_mass_kg)
    warnings: list[str] = []
    # departures from the template's assumptions: warnings of their own column, which
    # never reject a trial (pipeline/method/diagnostics.py)
    diagnostic_warnings: list[str] = []
    _check_signals(forces, kinematics, meta)
    time = kinematics.time
    try:
        filtered = _filter_signals(
            forces, kinematics, meta, settings["filter"], residual_analysis=residual_analysis
        )
    except DataError as exc:
        raise _as_settings_error(exc, settings, forces, kinematics) from None
    landmarks = {n: filtered.kinematics[n] for n in filtered.landmark_channels}
    toes = {leg: _role(landmarks, f"toe_tip_{s}", source) for leg, s in LEG_SUFFIX.items()}
    hips = {leg: _role(landmarks, f"hip_{s}", source) for leg, s in LEG_SUFFIX.items()}
    force_arrays = [s["force"] for s in filtered.forces]
    cops = [s["cop"] for s in filtered.forces]
    # Events on the unfiltered vertical force by default: the zero-lag low-pass
    # rounds the kink where the spring force returns to zero, so the filtered Fz
    # crosses threshold - hysteresis 1-2 ms late at take-off (measured on the
    # synthetic trials), which lengthens l_TO and biases k_hat.
    unfiltered = settings["events"]["detect_on_unfiltered_force"]
    event_forces = [s["force"] for s in forces] if unfiltered else force_arrays
    stances = _plate_stances(time, event_forces, cops, toes, hips, meta, settings, warnings)
    kinematic, fusion, quality = _fuse_com(
        time, force_arrays, landmarks, stances, meta, settings["com"], com_offset_m
    )
    finding = (
        mean_force_finding(
            fusion.mean_vertical_force_bw,
            meta.body_mass_kg,
            settings,
            source=source,
            span="the full-support window",
        )
        if settings["checks"]["mean_vertical_force"] != "off"
        else None
    )
    if finding is not None:
        if settings["checks"]["mean_vertical_force"] == "error":
            raise finding
        warnings.append(str(finding))
    a, b = stances.contacts[stances.first], stances.contacts[stances.second]

    # -- support phases between the first TD and the last TO
    phases = events_stage.support_phases(
        stances.all_contacts, start_s=a.touchdown_s, end_s=b.takeoff_s
    )
    count = events_stage.contact_count(time, stances.all_contacts)
    # the double support of the step: the overlap of the two plates' stances
    double_support = float(max(0.0, a.takeoff_s - b.touchdown_s))

    # -- per-stance parameters
    feet = [
        legs_stage.foot_point(
            cop,
            toes[leg],
            stance=stances_stage.stance_samples(contact, time),
            invalid_cop=l_set["invalid_cop_foot"],
        )
        for cop, leg, contact in zip(cops, stances.legs, stances.contacts)
    ]
    steps, stance_params, cop_outside = step_rows(
        time,
        stances,
        fusion,
        feet,
        force_arrays,
        cops,
        count,
        meta,
        settings,
        {**quality, **filtered.columns},
        warnings,
        trunk_direction=_trunk_direction(landmarks, time.size),
        diagnostic_warnings=diagnostic_warnings,
        dlt_residuals={
            n: kinematics[f"residual_{n}"]
            for n in filtered.landmark_channels
            if f"residual_{n}" in kinematics.data
        },
    )
    diagnostic_warnings += diagnostics_stage.exceeded(
        {"com_residual_rms_m": quality["com_fused_kinematic_rms_m"]}, settings["diagnostics"]
    )

    # -- angles at the second plate's TD and their courses before it
    angles = _touchdown_angles(time, stances, fusion, feet, hips, toes, l_set)

    # -- energies and the phase shift over the first step
    ep = energy_stage.potential_energy(fusion.fused, mass, gravity_m_s2=g)
    ek = energy_stage.kinetic_energy(fusion.velocity, mass)
    step_time = b.touchdown_s - a.touchdown_s
    shift = energy_stage.phase_shift_deg(
        time, ep, ek, start_s=a.touchdown_s, step_s=step_time, period=p_set["phase_period"]
    )

    # -- criteria
    criteria, criteria_columns = trial_criteria(
        stance_params, phases, cop_outside, shift, settings["criteria"]
    )
    reasons = criteria_stage.reject_reasons(criteria)

    trial_row = trial_table_row(
        meta,
        stance_params=stance_params,
        angles=angles,
        step_time_s=step_time,
        phase_shift_deg=shift,
        double_support_s=double_support,
        criteria_columns=criteria_columns,
        reasons=reasons,
        warnings=warnings,
        window_s=(float(time[stances.window[0]]), float(time[stances.window[1]])),
        quality=quality,
        filtered=filtered,
        settings_digest=settings_digest(settings),
    )
    trial_row["diagnostic_warnings"] = "; ".join(diagnostic_warnings)
    series = series_frame(
        time,
        count,
        meta,
        force_arrays,
        cops,
        feet,
        kinematic,
        fusion,
        toes,
        hips,
        stances,
        (ep, ek),
        l_set["plane"],
    )
    # the filter designs (requested and Winter-corrected design cutoff, orders, samples
    # left unfiltered) for provenance/<trial_id>.json; the tables carry the cutoffs
    filters = {"force": [s.info["filter"]["force"] for s in filtered.forces]}
    filters["kinematics"] = filtered.kinematics.info["filter"]["kinematics"]
    result = TrialResult(
        steps, trial_row, series, criteria, warnings, provenance={"filter": filters}
    )
    if fits:
        # deferred: the fits load numba and the BSLIP family, which processing alone never needs
        from pipeline.workflow import fits as fits_stage

        result.fits, result.fit_series = [], None
        if not reasons:
            f_set = settings["filter"]
            force_filter = design_lowpass(
                f_set["force_cutoff_hz"], forces[0].sample_rate_hz, order=f_set["order"]
            )
            result.fits, result.fit_series = fits_stage.trial_fits(
                time,
                stances=stances,
                fusion=fusion,
                feet=feet,
                force_arrays=force_arrays,
                steps=steps,
                mass_kg=mass,
                window=fit_window,
                grf_filter_sos=force_filter.sos,
            )
    return result


# Not a tuning knob: a CoP this many leg lengths from the toe on its plate cannot be (a
# quail's plate is under one leg length long); a plate geometry in mm puts it there. It
# is refused whatever [checks] cop_toe_distance says.
IMPOSSIBLE_COP_TOE_LEG_LENGTHS = 10.0


def trial_meta(trial: Trial, settings: Mapping[str, Mapping[str, Any]]) -> TrialMeta:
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
    table = load_segment_table(table_name)
    return TrialMeta(
        trial_id=trial.trial_id,
        animal_id=trial.animal_id,
        body_mass_kg=float(trial.body_mass_kg),
        plates=tuple(plates),
        segment_table=table,
        mirrored=bool(trial.mirrored),
        source=trial.source,
    )


def process_trial(
    trial_dir: str | os.PathLike,
    *,
    settings: Settings,
    lab: str | os.PathLike | None = None,
    fits: bool = False,
    fit_window: str = "on_plate",
) -> TrialResult:
    """Process one trial folder (load, synchronize, :func:`process_signals`).

    ``lab`` is the lab description (``--lab``) of a ``schema_version`` 2 trial that names none;
    ``fits`` also fits the BSLIP family to each stance in ``fit_window``
    (:mod:`pipeline.workflow.fits`).
    """
    trial = load_trial(trial_dir, lab=lab)
    load_warnings: list[DataError] = []
    synced = load_synchronized(trial, settings, warnings=load_warnings)
    meta = trial_meta(trial, settings)
    result = process_signals(
        synced.forces, synced.kinematics, meta, settings=settings, fits=fits, fit_window=fit_window
    )
    result.warnings[:0] = [str(w) for w in load_warnings]
    result.provenance = {**trial_provenance(trial, synced, settings), **result.provenance}
    return result
