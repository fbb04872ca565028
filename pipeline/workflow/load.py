"""One trial loaded and synchronized: the one path that ``validate`` and ``process`` share.

:func:`load_synchronized` (process) stops at the first problem;
:func:`validation_report` (validate) walks the same steps and lists every problem
it can find. The steps::

    forces (every plate, in the travel frame)      workflow.forces
    -> does the trigger fire at all?               (validate only: before the x-ray files are read)
    -> kinematics (landmarks, lab frame)           workflow.kinematics
    -> landmark checks against trial.json          kinematics_problems
    -> synchronization onto the kinematic frames   synchronize_trial
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.errors import CheckFinding, DataError, check_action
from pipeline.physics.sync import (
    SynchronizedTrial,
    force_offset_from_spec,
    frame_at_time_zero,
    synchronize,
)
from pipeline.settings import load_settings
from pipeline.timeseries import TimeSeries
from pipeline.trial import Trial, trial_file_paths, trial_problems
from pipeline.workflow import kinematics as kinematics_reader
from pipeline.workflow.forces import force_problems


def kinematics_in_travel_frame(kinematics: TimeSeries, trial: Trial) -> TimeSeries:
    """Landmarks rotated into the travel frame (+x the direction of travel), the flip recorded.

    A trial run towards −x (``direction_of_travel`` in ``trial.json``) is rotated by
    180° about the vertical, as its forces are (:func:`pipeline.workflow.forces.load_trial_forces`),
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


def force_offset(
    trial: Trial,
    forces: list[TimeSeries],
    kinematics: TimeSeries | None,
    settings: Mapping[str, Any],
) -> tuple[float, float | None]:
    """``(force_offset_s, trigger_time_s)`` from ``trial.json``'s ``sync`` and the ``[sync]`` settings.

    ``kinematics`` None takes kinematic frame 1 as t = 0 (enough to know whether
    the trigger fires at all).
    """
    first = forces[0]
    frame_rate = float(trial.kinematics["frame_rate_hz"])
    clock = first.info.get("clock") or {}
    reference = trial.recordings.get(
        clock.get("reference", ""), next(iter(trial.recordings.values()))
    )
    with_trigger = next((f for f in forces if "trigger" in f), first)
    return force_offset_from_spec(
        trial.sync,
        force_time=with_trigger.time,
        trigger_values=with_trigger["trigger"] if "trigger" in with_trigger else None,
        force_rate_hz=float(reference["sample_rate_hz"]),
        frame_zero=frame_at_time_zero(kinematics, frame_rate_hz=frame_rate),
        frame_rate_hz=frame_rate,
        trigger_fraction=settings["sync"]["trigger_fraction"],
        source=first.info.get("file", trial.source),
        edge_time_s=first.info.get("trigger_edge_s"),
        record_start_s=float(clock.get("reference_start_s", 0.0)),
        kinematics=kinematics,
    )


def synchronize_trial(
    trial: Trial, kinematics: TimeSeries, forces: list[TimeSeries], settings: Mapping[str, Any]
) -> SynchronizedTrial:
    """:func:`pipeline.physics.sync.synchronize` with the offset from ``trial.json`` and the settings.

    Parameters
    ----------
    trial : Trial
    kinematics : TimeSeries
        From :func:`pipeline.workflow.kinematics.load_trial_kinematics` (kinematic clock).
    forces : list of TimeSeries
        From :func:`pipeline.workflow.forces.load_trial_forces`.
    settings : Settings or mapping
        ``[sync]`` and ``[forceplate]`` sections.
    """
    offset, edge = force_offset(trial, forces, kinematics, settings)
    return synchronize(
        kinematics,
        forces,
        force_offset_s=offset,
        method=trial.sync["method"],
        trigger_time_s=edge,
        require_full_overlap=bool(settings["sync"]["require_full_overlap"]),
        rate_tolerance=settings["sync"]["rate_tolerance"],
        min_fz_n=settings["forceplate"]["cop_min_fz_n"],
        source=trial.source,
        clock_drift_ppm=float(trial.sync.get("clock_drift_ppm", 0.0)),
    )


@dataclass
class LoadReport:
    """What :func:`validation_report` collects: every problem, and the checks skipped (why)."""

    problems: list[DataError] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    warnings: list[DataError] = field(default_factory=list)


def route_findings(
    findings: list[DataError], settings: Mapping[str, Any], warnings: list[DataError]
) -> list[DataError]:
    """The findings that refuse the trial; the warned ones appended to ``warnings`` (``[checks]``)."""
    refused = []
    for finding in findings:
        action = check_action(settings["checks"], finding)
        if action == "error":
            refused.append(finding)
        elif action == "warn":
            warnings.append(finding)
    return refused


def _refuse(report: LoadReport | None, problems: list[DataError]) -> bool:
    """Raise the first problem (``report`` None), or collect them all; True if there were any."""
    if problems and report is None:
        raise problems[0]
    if report is not None:
        report.problems.extend(problems)
    return bool(problems)


def _load_and_synchronize(
    trial: Trial,
    settings: Mapping[str, Any],
    report: LoadReport | None,
    warnings: list[DataError] | None = None,
) -> SynchronizedTrial | None:
    """The steps of the module docstring; ``report`` None raises at the first problem.

    Plausibility findings set to ``"warn"`` go to ``report.warnings`` (or ``warnings``).
    """
    if warnings is None:
        warnings = report.warnings if report is not None else []
    missing_kinematics = False
    if report is not None:
        for key, rel in trial_file_paths(trial.spec):
            if key.startswith(("forces.", "plates[")):
                continue  # the force reader names them
            if not trial.path(rel, key=key).exists():
                missing_kinematics = missing_kinematics or key.startswith("kinematics.")
                report.problems.append(
                    DataError(
                        trial.source,
                        f"file {rel!r} not found in the trial folder",
                        where=f"key {key!r}",
                    )
                )
    plates, force_errors = force_problems(trial, settings)  # in the travel frame
    force_errors = route_findings(force_errors, settings, warnings)
    forces_ok = not _refuse(report, force_errors) and bool(plates)
    if forces_ok and report is not None:
        try:
            force_offset(trial, plates, None, settings)  # does the trigger fire at all?
        except DataError as exc:
            report.problems.append(exc)
            forces_ok = False
    if missing_kinematics:  # listed above; the reader would only report it again
        report.notes.append("kinematics not read: a file named in trial.json is missing")
        return None
    try:
        kinematics = kinematics_reader.load_trial_kinematics(
            trial.trial_dir,
            trial.kinematics,
            trial.landmarks,
            settings=settings,
            # only a lab-described trial has them (keeps the reader's signature optional)
            **({"extra_roots": trial.extra_roots} if trial.extra_roots else {}),
        )
    except DataError as exc:
        _refuse(report, [exc])
        return None
    # NaN-only landmarks, wrong length unit, y not up, wrong direction of travel
    _refuse(
        report,
        route_findings(
            kinematics_problems(trial, kinematics, settings=settings), settings, warnings
        ),
    )
    if not forces_ok:
        return None
    try:
        synced = synchronize_trial(
            trial, kinematics_in_travel_frame(kinematics, trial), plates, settings
        )
    except DataError as exc:
        _refuse(report, [exc])
        return None
    if report is not None:  # process checks the full-support window itself (process_signals)
        finding = loaded_span_force_finding(trial, synced.forces, settings)
        _refuse(report, route_findings([finding] if finding else [], settings, warnings))
    return synced


def loaded_span_force_finding(
    trial: Trial, forces: list[TimeSeries], settings: Mapping[str, Any]
) -> CheckFinding | None:
    """Body mass against the mean vertical reaction over the plates' loaded span (check ``mean_vertical_force``).

    The span runs from the first sample any plate is loaded (above
    ``events.force_threshold_n``) to the last; its ends miss the support of feet
    off the plates, so its mean is at most the full-support window's (measured
    0.86-0.99 body weights on the synthetic trials, 1.05-1.06 over the window).
    """
    if settings["checks"]["mean_vertical_force"] == "off" or not forces:
        return None
    vertical = np.nansum([np.asarray(f["force"], dtype=float)[:, 1] for f in forces], axis=0)
    loaded = np.flatnonzero(vertical > float(settings["events"]["force_threshold_n"]))
    if loaded.size < 2:
        return None
    weight = trial.body_mass_kg * float(settings["com"]["gravity_m_s2"])
    ratio = float(np.mean(vertical[loaded[0] : loaded[-1] + 1])) / weight
    return mean_force_finding(
        ratio, trial.body_mass_kg, settings, source=trial.source, span="the plates' loaded span"
    )


def mean_force_finding(
    ratio: float, body_mass_kg: float, settings: Mapping[str, Any], *, source: str, span: str
) -> CheckFinding | None:
    """A finding when ``ratio`` (mean vertical reaction / body weight) is outside ``checks.mean_vertical_force_range_bw``."""
    low, high = (float(v) for v in settings["checks"]["mean_vertical_force_range_bw"])
    if not np.isfinite(ratio) or low <= ratio <= high:
        return None
    return CheckFinding(
        source,
        f"the mean vertical ground reaction over {span} is {ratio:.3g} body weights of "
        f"{body_mass_kg:g} kg (expected {low:g}..{high:g}): is body_mass_kg this bird's "
        f"(the forces suggest about {ratio * body_mass_kg:.3g} kg)?",
        check="mean_vertical_force",
        where="key 'body_mass_kg'",
    )


def load_synchronized(
    trial: Trial, settings: Mapping[str, Any], *, warnings: list[DataError] | None = None
) -> SynchronizedTrial:
    """Forces and kinematics of a trial on one time base, in the travel frame.

    Plausibility findings set to ``"warn"`` (``[checks]``) are appended to ``warnings``.

    Raises
    ------
    DataError
        The first problem (:func:`validation_report` lists all of them).
    """
    synced = _load_and_synchronize(trial, settings, None, warnings)
    if synced is None:  # every other failure raised
        raise DataError(trial.source, "no force plate could be read", where="key 'plates'")
    return synced


def validation_report(
    trial_dir: str | os.PathLike,
    settings: Mapping[str, Any],
    *,
    lab: str | os.PathLike | None = None,
) -> tuple[list[DataError], list[str]]:
    """Check a trial folder end to end without processing it.

    Parameters
    ----------
    trial_dir : str or path-like
        The trial folder.
    settings : Settings
        Thresholds used by the readers (``[forceplate]``, ``[sync]``, ``[kinematics]``).

    Returns
    -------
    problems : list of DataError
        Schema violations (each naming its key), unit-by-range problems,
        missing files, every force-reader problem (rates, stream lengths,
        NaN-only or saturated channels, mV for V or N), a trigger that never
        fires, the kinematics reader's problems, landmarks whose unit or
        direction contradicts ``trial.json`` (:func:`kinematics_problems`), and a
        force record that does not cover the kinematic frames.
    notes : list of str
        Checks that were skipped, and why.
    """
    report = validation_findings(trial_dir, settings, lab=lab)
    return report.problems, report.notes


def validation_findings(
    trial_dir: str | os.PathLike,
    settings: Mapping[str, Any],
    *,
    lab: str | os.PathLike | None = None,
) -> LoadReport:
    """:func:`validation_report` with the plausibility warnings (``[checks]`` set to ``"warn"``)."""
    trial, problems = trial_problems(trial_dir, lab=lab)
    report = LoadReport(problems=list(problems))
    if trial is not None:
        _load_and_synchronize(trial, settings, report)
    return report


def validate_trial(trial_dir: str | os.PathLike, settings: Mapping[str, Any]) -> list[DataError]:
    """Every problem found in a trial folder, without processing it (see :func:`validation_report`)."""
    return validation_report(trial_dir, settings)[0]


def kinematics_problems(
    trial: Trial, kinematics: TimeSeries, *, settings: Mapping[str, Any] | None = None
) -> list[DataError]:
    """Landmarks whose units or direction contradict ``trial.json`` (detectable by range).

    Parameters
    ----------
    trial : Trial
    kinematics : TimeSeries
        From :func:`pipeline.workflow.kinematics.load_trial_kinematics`, in the recorded lab
        frame (before the travel-frame rotation), positions in m.
    settings : Settings, optional
        ``[kinematics]`` ``leg_length_range_m`` and ``min_hip_height_leg_lengths``;
        default the packaged settings.

    Returns
    -------
    list of DataError
        * a landmark holding no finite point in any frame (NaN-only channel, key
          ``landmarks.<role>``);
        * the median hip–toe-tip distance of a leg outside
          ``kinematics.leg_length_range_m`` (key ``kinematics.length_unit``: mm read
          as m, or the reverse);
        * hips not above the toe tips along lab y (y not up), or travelling more
          along z than along x (key ``kinematics.lab_frame``);
        * hips that move towards −x in the travel frame over the trial (key
          ``direction_of_travel``: a −x run labelled +x or the reverse, which would
          otherwise give supplementary angles and negative apertures, silently).

        Roles missing from ``kinematics`` are skipped (the stages name them).
    """
    problems: list[DataError] = []
    channels = kinematics.info.get("landmark_channels") or {
        name: [name]
        for name, values in kinematics.data.items()
        if np.ndim(values) == 2 and np.shape(values)[1] == 3
    }
    for role, names in channels.items():
        names = [names] if isinstance(names, str) else list(names)
        extra = trial.landmarks.get("extra") or {}
        key = f"landmarks.extra.{role}" if role in extra else f"landmarks.{role}"
        markers = extra.get(role) or trial.landmarks.get(role, names)
        markers = [markers] if isinstance(markers, str) else list(markers)
        for name, marker in zip(names, markers + names[len(markers) :]):
            values = kinematics.data.get(name)
            if values is not None and not np.isfinite(values).any():
                problems.append(
                    DataError(
                        trial.source,
                        f"marker {marker!r} ({name}) holds no reconstructed point in any frame "
                        "(NaN-only: not digitized, or not in two cameras)",
                        where=f"key '{key}'",
                    )
                )
    if settings is None:
        settings = load_settings()
    low, high = (float(v) for v in settings["kinematics"]["leg_length_range_m"])
    min_height = float(settings["kinematics"]["min_hip_height_leg_lengths"])
    checks = settings["checks"]
    unit = trial.kinematics.get("length_unit", "m")
    for side in ("l", "r"):
        hip, toe = kinematics.data.get(f"hip_{side}"), kinematics.data.get(f"toe_tip_{side}")
        if hip is None or toe is None:
            continue
        distance = np.linalg.norm(np.asarray(hip, float) - np.asarray(toe, float), axis=1)
        distance = distance[np.isfinite(distance)]
        if distance.size == 0:
            continue
        median = float(np.median(distance))
        height = np.asarray(hip, float)[:, 1] - np.asarray(toe, float)[:, 1]
        height = height[np.isfinite(height)]
        if (
            checks["hip_above_toe"] != "off"
            and min_height > 0
            and low <= median <= high
            and height.size
            and np.median(height) < min_height * median
        ):
            problems.append(
                CheckFinding(
                    trial.source,
                    f"the hip_{side} is not above toe_tip_{side} along lab y: median height "
                    f"{np.median(height):.3g} m = {np.median(height) / median:.3g} leg lengths of "
                    f"{median:.3g} m (at least kinematics.min_hip_height_leg_lengths = {min_height:g}): "
                    "is y not up? (a DLT space with z up needs kinematics.lab_frame.rotation)",
                    check="hip_above_toe",
                    where="key 'kinematics.lab_frame'",
                )
            )
        if not low <= median <= high:
            problems.append(
                DataError(
                    trial.source,
                    f"the hip_{side}-toe_tip_{side} distance is {median:.4g} m (median), outside any bird's "
                    f"{low:g}..{high:g} m: are the landmarks in another unit than {unit!r}?",
                    where="key 'kinematics.length_unit'",
                )
            )
    hips = [kinematics.data.get(role) for role in ("hip_l", "hip_r")]
    hips = [np.asarray(h, dtype=float) for h in hips if h is not None]
    if hips:
        x = trial.to_travel_frame(np.mean(hips, axis=0))[:, 0]
        finite = np.flatnonzero(np.isfinite(x))
        if finite.size >= 2:
            travelled = float(x[finite[-1]] - x[finite[0]])
            centre = trial.to_travel_frame(np.mean(hips, axis=0))
            sideways = float(centre[finite[-1], 2] - centre[finite[0], 2])
            if abs(sideways) > abs(travelled):
                if checks["travel_along_x"] != "off":
                    problems.append(
                        CheckFinding(
                            trial.source,
                            f"the hips travel {abs(sideways):.3g} m along lab z but {abs(travelled):.3g} m "
                            "along x (x must be the larger): x is not the direction of travel "
                            "(set kinematics.lab_frame.rotation)",
                            check="travel_along_x",
                            where="key 'kinematics.lab_frame'",
                        )
                    )
            elif travelled < 0 and checks["direction_of_travel"] != "off":
                problems.append(
                    CheckFinding(
                        trial.source,
                        f"the hips move {-travelled:.3g} m towards -x of the travel frame over the trial "
                        f"(expected towards +x): the bird runs the other way than {trial.direction_of_travel!r}",
                        check="direction_of_travel",
                        where="key 'direction_of_travel'",
                    )
                )
    return problems
