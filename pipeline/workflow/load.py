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

from pipeline.errors import DataError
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
    return force_offset_from_spec(
        trial.sync,
        force_time=first.time,
        trigger_values=first["trigger"] if "trigger" in first else None,
        force_rate_hz=float(trial.forces["sample_rate_hz"]),
        frame_zero=frame_at_time_zero(kinematics, frame_rate_hz=frame_rate),
        frame_rate_hz=frame_rate,
        trigger_fraction=settings["sync"]["trigger_fraction"],
        source=first.info.get("file", trial.source),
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
    )


@dataclass
class LoadReport:
    """What :func:`validation_report` collects: every problem, and the checks skipped (why)."""

    problems: list[DataError] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _refuse(report: LoadReport | None, problems: list[DataError]) -> bool:
    """Raise the first problem (``report`` None), or collect them all; True if there were any."""
    if problems and report is None:
        raise problems[0]
    if report is not None:
        report.problems.extend(problems)
    return bool(problems)


def _load_and_synchronize(
    trial: Trial, settings: Mapping[str, Any], report: LoadReport | None
) -> SynchronizedTrial | None:
    """The steps of the module docstring; ``report`` None raises at the first problem."""
    missing_kinematics = False
    if report is not None:
        for key, rel in trial_file_paths(trial.spec):
            if key == "forces.file" or key.startswith("plates["):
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
            trial.trial_dir, trial.kinematics, trial.landmarks, settings=settings
        )
    except DataError as exc:
        _refuse(report, [exc])
        return None
    # NaN-only landmarks, wrong length unit, y not up, wrong direction of travel
    _refuse(report, kinematics_problems(trial, kinematics, settings=settings))
    if not forces_ok:
        return None
    try:
        return synchronize_trial(
            trial, kinematics_in_travel_frame(kinematics, trial), plates, settings
        )
    except DataError as exc:
        _refuse(report, [exc])
        return None


def load_synchronized(trial: Trial, settings: Mapping[str, Any]) -> SynchronizedTrial:
    """Forces and kinematics of a trial on one time base, in the travel frame.

    Raises
    ------
    DataError
        The first problem (:func:`validation_report` lists all of them).
    """
    synced = _load_and_synchronize(trial, settings, None)
    if synced is None:  # every other failure raised
        raise DataError(trial.source, "no force plate could be read", where="key 'plates'")
    return synced


def validation_report(
    trial_dir: str | os.PathLike, settings: Mapping[str, Any]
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
    trial, problems = trial_problems(trial_dir)
    report = LoadReport(problems=list(problems))
    if trial is not None:
        _load_and_synchronize(trial, settings, report)
    return report.problems, report.notes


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
        markers = trial.landmarks.get(role, names)
        markers = [markers] if isinstance(markers, str) else list(markers)
        for name, marker in zip(names, markers + names[len(markers) :]):
            values = kinematics.data.get(name)
            if values is not None and not np.isfinite(values).any():
                problems.append(
                    DataError(
                        trial.source,
                        f"marker {marker!r} ({name}) holds no reconstructed point in any frame "
                        "(NaN-only: not digitized, or not in two cameras)",
                        where=f"key 'landmarks.{role}'",
                    )
                )
    if settings is None:
        settings = load_settings()
    low, high = (float(v) for v in settings["kinematics"]["leg_length_range_m"])
    min_height = float(settings["kinematics"]["min_hip_height_leg_lengths"])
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
        if low <= median <= high and height.size and np.median(height) < min_height * median:
            problems.append(
                DataError(
                    trial.source,
                    f"the hip_{side} is not above toe_tip_{side} along lab y (median height "
                    f"{np.median(height):.3g} m for a {median:.3g} m leg): is y not up? (a DLT "
                    "space with z up needs kinematics.lab_frame.rotation)",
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
                problems.append(
                    DataError(
                        trial.source,
                        f"the hips travel {abs(sideways):.3g} m along lab z but {abs(travelled):.3g} m "
                        "along x: x is not the direction of travel (set kinematics.lab_frame.rotation)",
                        where="key 'kinematics.lab_frame'",
                    )
                )
            elif travelled < 0:
                problems.append(
                    DataError(
                        trial.source,
                        f"the hips move {-travelled:.3g} m towards -x of the travel frame over the trial: "
                        f"the bird runs the other way than {trial.direction_of_travel!r}",
                        where="key 'direction_of_travel'",
                    )
                )
    return problems
