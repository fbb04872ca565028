"""One trial's rows and series: what ``steps.csv``, ``trials.csv`` and ``series/`` hold of the stages' results.

The intermediate results of :func:`pipeline.workflow.process.process_signals`
(:class:`FilteredSignals`, :class:`Stances`) and the functions that lay them out
as the rows of :data:`~pipeline.workflow.outputs.STEP_COLUMNS` and the per-sample
series.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from pipeline.io.segment_table import SegmentTable
from pipeline.method import com as com_stage
from pipeline.method import criteria as criteria_stage
from pipeline.method import diagnostics as diagnostics_stage
from pipeline.method import events as events_stage
from pipeline.method import legs as legs_stage
from pipeline.method import params as params_stage
from pipeline.method.stances import LEG_SUFFIX, TouchdownAngles
from pipeline.timeseries import TimeSeries

Settings = Mapping[str, Mapping[str, Any]]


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
    """Trial-level inputs of :func:`pipeline.workflow.process.process_signals`."""

    trial_id: str
    animal_id: str
    body_mass_kg: float
    plates: tuple[PlateGeometry, ...]
    segment_table: SegmentTable
    mirrored: bool = False
    source: str = "trial"


@dataclass
class FilteredSignals:
    """The filtered signals of one trial and what the tables report of the filters."""

    forces: list[TimeSeries]
    kinematics: TimeSeries
    landmark_channels: list[str]
    columns: dict[str, Any]
    proposals: dict[str, float]


@dataclass
class Stances:
    """The plate stances of one trial, their legs, the step order and the on-plate window.

    ``order`` lists plate indices by touch-down time; ``first`` and ``second`` are
    the two stances of the step, ``window`` the sample range of the CoM fusion;
    ``checks`` and ``takeoff_checks`` compare each plate's force TD and TO with its toe's.
    """

    contacts: list[events_stage.Contact]
    legs: list[str]
    order: list[int]
    checks: dict[int, events_stage.TouchdownCheck]
    all_contacts: list[events_stage.Contact]
    window: tuple[int, int]
    takeoff_checks: dict[int, diagnostics_stage.TakeoffCheck] = field(default_factory=dict)

    @property
    def first(self) -> int:
        """Index of the first stance of the step."""
        return self.order[0]

    @property
    def second(self) -> int:
        """Index of the second stance of the step."""
        return self.order[1]


def step_rows(
    time: np.ndarray,
    stances: Stances,
    fusion: com_stage.ComFusion,
    feet: list[np.ndarray],
    force_arrays: list[np.ndarray],
    cops: list[np.ndarray],
    count: np.ndarray,
    meta: TrialMeta,
    settings: Settings,
    extra_columns: dict[str, Any],
    warnings: list[str],
    *,
    trunk_direction: np.ndarray | None = None,
    diagnostic_warnings: list[str] | None = None,
    dlt_residuals: Mapping[str, np.ndarray] | None = None,
) -> tuple[list[dict[str, Any]], list[params_stage.StanceParameters], list[float]]:
    """Per-stance parameters (section 2.1.4) and the rows of ``steps.csv``.

    Returns the rows, the :class:`~pipeline.method.params.StanceParameters` of the
    two stances in time order, and each stance's CoP distance outside its plate (m).
    With ``trunk_direction`` (:func:`pipeline.method.diagnostics.trunk_axis`) each row
    also gets the stance's self-consistency measures, and the ones beyond the settings'
    ``[diagnostics]`` thresholds are appended to ``diagnostic_warnings``: with them the
    kinematic take-off check (``stances.takeoff_checks``), the touch-down check's
    difference and, from ``dlt_residuals`` (each landmark's DLT residual per frame, m),
    the stance's worst landmark by RMS residual.
    """
    steps = []
    stance_params = []
    cop_outside = []
    for step_number, i in enumerate(stances.order[:2], start=1):
        plate, contact = meta.plates[i], stances.contacts[i]
        single = (count == 1) & contact.covers(time)
        p = params_stage.stance_parameters(
            time,
            plate=plate.id,
            leg=stances.legs[i],
            touchdown_s=contact.touchdown_s,
            takeoff_s=contact.takeoff_s,
            com=fusion.fused,
            com_velocity=fusion.velocity,
            foot=feet[i],
            grf=force_arrays[i],
            single_support=single,
            mass_kg=float(meta.body_mass_kg),
            gravity_m_s2=float(settings["com"]["gravity_m_s2"]),
            plane=settings["legs"]["plane"],
        )
        stance_params.append(p)
        if plate.size_m is not None and plate.origin_m is not None:
            outside = criteria_stage.cop_outside_distance(
                cops[i], origin_m=plate.origin_m, size_m=plate.size_m
            )
        else:
            outside = math.nan
        cop_outside.append(outside)
        check = stances.checks[i]
        measures = {}
        if trunk_direction is not None:
            measures = diagnostics_stage.stance_diagnostics(
                time,
                grf=force_arrays[i],
                cop=cops[i],
                foot=feet[i],
                com=fusion.fused,
                trunk_direction=trunk_direction,
                stance=contact.covers(time),
                single_support=single,
                midstance_s=p.midstance_s,
            ).as_row()
            takeoff = stances.takeoff_checks.get(
                i, diagnostics_stage.TakeoffCheck(math.nan, math.nan)
            )
            residual, worst = diagnostics_stage.reconstruction_residual(
                dlt_residuals or {}, contact.covers(time)
            )
            measures.update(
                kinematic_takeoff_s=takeoff.kinematic_takeoff_s,
                takeoff_difference_s=takeoff.difference_s,
                dlt_residual_rms_m=residual,
                dlt_residual_landmark=worst,
            )
            judged = {
                k: v
                for k, v in measures.items()
                if k not in ("dlt_residual_landmark", "kinematic_takeoff_s")
            }
            judged["touchdown_difference_s"] = check.difference_s
            if diagnostic_warnings is not None:
                diagnostic_warnings += [
                    f"plate {plate.id}: {w}"
                    for w in diagnostics_stage.exceeded(judged, settings["diagnostics"])
                ]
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
                **extra_columns,
                **measures,
            }
        )
        if p.status != params_stage.STATUS_OK:
            warnings.append(f"plate {plate.id}: {p.status}")
    return steps, stance_params, cop_outside


def trial_criteria(
    stance_params: list[params_stage.StanceParameters],
    phases: list[events_stage.SupportPhase],
    cop_outside: list[float],
    shift: float,
    k_set: Mapping[str, Any],
) -> tuple[list[criteria_stage.Criterion], dict[str, Any]]:
    """The paper's four acceptance criteria and their columns of ``trials.csv``."""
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
    columns = {
        "aerial_s": aerial,
        "cop_outside_m": worst_cop,
        "cop_margin_m": float(k_set["cop_margin_m"]),
        "speed_difference": speed_diff,
        "max_speed_difference": float(k_set["max_speed_difference"]),
        "max_aerial_s": float(k_set["max_aerial_s"]),
        "max_phase_shift_deg": float(k_set["max_phase_shift_deg"]),
    }
    return criteria, columns


def series_frame(
    time: np.ndarray,
    count: np.ndarray,
    meta: TrialMeta,
    force_arrays: list[np.ndarray],
    cops: list[np.ndarray],
    feet: list[np.ndarray],
    kinematic: np.ndarray,
    fusion: com_stage.ComFusion,
    toes: dict[str, np.ndarray],
    hips: dict[str, np.ndarray],
    stances: Stances,
    energies: tuple[np.ndarray, np.ndarray],
    plane: str,
) -> pd.DataFrame:
    """The per-sample series of ``series/<trial_id>.parquet``."""
    old_leg, new_leg = stances.legs[stances.first], stances.legs[stances.second]
    hip_centre = 0.5 * (hips["left"] + hips["right"])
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
    columns["phi_deg"] = np.degrees(
        legs_stage.aperture(fusion.fused, feet[stances.first], toes[new_leg])
    )
    columns["phi_leg_deg"] = np.degrees(
        legs_stage.aperture(hip_centre, toes[old_leg], toes[new_leg])
    )
    columns["ep_j"], columns["ek_j"] = energies
    window = stances.window
    columns["in_com_window"] = (np.arange(time.size) >= window[0]) & (
        np.arange(time.size) <= window[1]
    )
    return pd.DataFrame(columns)


def _degrees(value: float) -> float:
    return float(math.degrees(value)) if math.isfinite(value) else math.nan


def trial_table_row(
    meta: TrialMeta,
    *,
    stance_params: list[params_stage.StanceParameters],
    angles: TouchdownAngles,
    step_time_s: float,
    phase_shift_deg: float,
    double_support_s: float,
    criteria_columns: dict[str, Any],
    reasons: list[str],
    warnings: list[str],
    window_s: tuple[float, float],
    quality: dict[str, float],
    filtered: FilteredSignals,
    settings_digest: str,
) -> dict[str, Any]:
    """The trial's row of ``trials.csv`` (:data:`~pipeline.workflow.outputs.TRIAL_COLUMNS`).

    Angles in degrees (radians inside); the stance means are NaN unless both stances
    have a finite value.
    """

    def mean_of(name: str) -> float:
        values = [getattr(p, name) for p in stance_params]
        return float(np.mean(values)) if all(math.isfinite(v) for v in values) else math.nan

    return {
        "trial_id": meta.trial_id,
        "animal_id": meta.animal_id,
        "body_mass_kg": float(meta.body_mass_kg),
        "n_steps": len(stance_params),
        "step_time_s": step_time_s,
        "alpha0_deg": _degrees(angles.alpha0),
        "phi0_deg": _degrees(angles.phi0),
        "phi_leg0_deg": _degrees(angles.phi_leg0),
        "alpha_leg0_deg": _degrees(angles.alpha_leg0),
        "aperture_plateau_onset_s": angles.aperture_plateau_onset_s,
        "aperture_leg_plateau_onset_s": angles.aperture_leg_plateau_onset_s,
        "max_protraction_before_td_s": angles.max_protraction_before_td_s,
        "alpha_leg_mp_deg": _degrees(angles.alpha_leg_mp),
        "phase_shift_deg": phase_shift_deg,
        "k_hat_mean": mean_of("k_hat"),
        "gr_mean": mean_of("gr"),
        "psi_mean": mean_of("psi"),
        "speed_m_s": mean_of("speed_m_s"),
        "double_support_s": double_support_s,
        **criteria_columns,
        "accepted": not reasons,
        "reject_reasons": "; ".join(reasons),
        "warnings": "; ".join(warnings),
        "window_start_s": window_s[0],
        "window_end_s": window_s[1],
        **quality,
        **filtered.columns,
        **filtered.proposals,
        "mirrored": bool(meta.mirrored),
        "settings_digest": settings_digest,
    }
