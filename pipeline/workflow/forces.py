"""One trial's force plates: read the file (any format), calibrate, CoP, lab frame.

``load_trial_forces(trial, settings)`` returns one :class:`TimeSeries` per plate
(docs/contracts.md): ``force`` (n, 3) N, the ground reaction on the bird;
``moment`` (n, 3) N·m about the plate-surface centre; ``cop`` (n, 3) m (NaN
where the vertical reaction is not above ``forceplate.cop_min_fz_n``);
``free_moment`` (n,) N·m about the surface normal; and ``trigger`` (n,) when
the trial synchronizes by a trigger channel. All in the travel frame (a −x
trial is rotated onto +x, ``info["mirrored"]``), time on the force clock (s).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.errors import CheckFinding, DataError, check_action
from pipeline.io import FORCE_READERS
from pipeline.io import read_force_file as read_force_format
from pipeline.physics.forceplate import bias_signal, calibrate, lab_grf_loads, plate_loads_to_lab
from pipeline.physics.sync import DEFAULT_CROSSING, DEFAULT_EDGE, trigger_edge_time, trigger_level
from pipeline.timeseries import TimeSeries
from pipeline.trial import PlateSpec, Trial
from pipeline.trial.model import SINGLE_RECORDING
from pipeline.validation import uniform_sample_rate

_LOAD_KEYS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


def read_force_file(trial: Trial, recording: str | None = None) -> TimeSeries:
    """One of the trial's force files as raw scalar channels (any supported format).

    Parameters
    ----------
    trial : Trial
    recording : str, optional
        The recording (``forces.recordings``); default the first (the only one of a
        ``forces`` section without ``recordings``).

    Raises
    ------
    DataError
        From the format's reader, naming the file and line/column.
    """
    recordings = trial.recordings
    name = recording if recording is not None else next(iter(recordings))
    spec = recordings[name]
    key = "forces" if name == SINGLE_RECORDING else f"forces.recordings.{name}"
    path = trial.path(spec["file"], key=f"{key}.file")
    fmt = spec["format"]
    if not path.is_file():
        raise DataError(
            trial.source, f"force file {spec['file']!r} not found", where=f"key '{key}.file'"
        )
    if fmt not in FORCE_READERS:
        raise DataError(trial.source, f"unknown force format {fmt!r}", where=f"key '{key}.format'")
    return read_force_format(
        path,
        fmt,
        group=spec.get("tdms_group"),
        time_column=spec.get("time_column"),
        sample_rate_hz=spec["sample_rate_hz"],
    )


def load_trial_forces(trial: Trial, settings: Mapping[str, Any]) -> list[TimeSeries]:
    """Per-plate ground reactions of one trial, in the travel frame.

    Parameters
    ----------
    trial : Trial
        From :func:`pipeline.trial.load_trial`.
    settings : Settings or mapping
        Uses the ``[forceplate]`` section (CoP threshold, drift, tolerances and
        unit-by-range limits).

    Returns
    -------
    list of TimeSeries
        One per plate, in ``trial.plates`` order (see module docstring).

    Raises
    ------
    DataError
        The first problem that refuses the trial (see :func:`force_problems` for all
        of them; a plausibility finding refuses it only if ``[checks]`` says ``"error"``).
    """
    plates, problems = force_problems(trial, settings)
    refused = [p for p in problems if check_action(settings["checks"], p) == "error"]
    if refused:
        raise refused[0]
    return plates


def force_problems(
    trial: Trial, settings: Mapping[str, Any]
) -> tuple[list[TimeSeries], list[DataError]]:
    """Load the plates and collect every problem instead of stopping at the first.

    Returns
    -------
    plates : list of TimeSeries
        The plates that could be computed (all of them when ``problems`` is empty).
    problems : list of DataError
        Unreadable file, rate mismatch, missing columns, NaN-only / NaN /
        saturated channels, values out of range for their unit (mV for V,
        mV for N), bias windows outside the record, a missing trigger channel.
    """
    fp = settings["forceplate"]
    # the one g of the pipeline: body weights here, CoM, parameters and energies downstream
    gravity = float(settings["com"]["gravity_m_s2"])
    problems: list[DataError] = []
    raws: dict[str, TimeSeries] = {}
    for name, spec in trial.recordings.items():
        raw = _read_recording(trial, name, spec, fp, problems)
        if raw is not None:
            raws[name] = raw
    if not raws:
        return [], problems
    trigger_name = _trigger_recording(trial, raws)
    triggers: dict[str, np.ndarray] = {}
    edges: dict[str, float] = {}
    if trial.sync.get("method") == "trigger" and trigger_name is not None:
        raw = raws[trigger_name]
        channel = trial.sync["trigger_channel"]
        if channel not in raw:
            problems.append(_missing(trial, raw, channel, "sync.trigger_channel"))
        else:
            triggers[trigger_name] = raw[channel]
            found = _channel_problems(
                raw[channel], channel, raw, raw.info.get("file"), check_saturation=False, fp=fp
            )
            problems.extend(found)
            if not found:
                edge = _edge_or_problem(
                    trial, raw, channel, trial.sync, settings, problems, key="sync"
                )
                if edge is not None:
                    edges[trigger_name] = edge
    reference = trial.forces.get("reference_recording") or trigger_name or next(iter(raws))
    clocks = _recording_clocks(trial, raws, reference, edges, settings, problems)
    plates = []
    for index, plate in enumerate(trial.plates):
        raw = raws.get(plate.recording)
        if raw is None or plate.recording not in clocks:
            continue  # the recording's own problem is listed
        try:
            series = _plate_series(
                trial,
                plate,
                index,
                raw,
                raw.info.get("file", trial.recordings[plate.recording]["file"]),
                triggers.get(plate.recording),
                fp,
                problems,
                gravity_m_s2=gravity,
                clock=clocks[plate.recording],
            )
        except DataError as exc:
            problems.append(exc)
            continue
        if series is not None:
            if trigger_name in edges and trigger_name in clocks:
                # the trigger's edge on the reference clock, where the plates' times are
                edge = clocks[trigger_name].to_reference(np.array([edges[trigger_name]]))[0]
                series.info["trigger_edge_s"] = float(edge)
            plates.append(series)
    if (
        plates
        and len(plates) == len(trial.plates)
        and settings["checks"]["peak_force_body_weights"] != "off"
    ):
        problem = _body_weight_problem(trial, plates, fp, gravity_m_s2=gravity)
        if problem is not None:
            problems.append(problem)
    return plates, problems


@dataclass(frozen=True)
class RecordClock:
    """How one recording's clock maps onto the reference recording's.

    Times inside the pipeline run from the start of the reference record (its first
    sample is 0 s whatever the file's clock says, so a LabVIEW absolute time of
    3.4e9 s loses no precision); a recording's own time from its first sample,
    ``τ``, is at ``shift_s + (τ − anchor_s) / (1 + drift_ppm·1e-6) + anchor_s`` there.

    Attributes
    ----------
    recording, reference : str
    method : str
        ``"reference"`` (the reference itself), ``"clock"``, ``"start"``, ``"offset"`` or ``"trigger"``.
    shift_s, anchor_s, drift_ppm : float
    start_s : float
        The record's first sample on the file's own clock (s; absolute for LabVIEW absolute time).
    absolute : bool
        The file's clock is absolute (LabVIEW ``Time_Pref Absolute``).
    """

    recording: str
    reference: str
    method: str
    shift_s: float = 0.0
    anchor_s: float = 0.0
    drift_ppm: float = 0.0
    start_s: float = 0.0
    absolute: bool = False
    reference_start_s: float = 0.0

    def to_reference(self, time_from_start: np.ndarray) -> np.ndarray:
        """Own times from the record's start (s) -> the reference clock (s)."""
        scale = 1.0 + self.drift_ppm * 1e-6
        return self.shift_s + self.anchor_s + (np.asarray(time_from_start) - self.anchor_s) / scale

    def as_info(self) -> dict[str, Any]:
        """What the outputs record (``info["clock"]``)."""
        return {
            "recording": self.recording,
            "reference": self.reference,
            "alignment": self.method,
            "offset_s": self.shift_s,
            "drift_ppm": self.drift_ppm,
            "record_start_s": self.start_s,
            "reference_start_s": self.reference_start_s,
            "absolute_clock": self.absolute,
        }


def _recording_key(name: str) -> str:
    return "forces" if name == SINGLE_RECORDING else f"forces.recordings.{name}"


def _absolute_clock(raw: TimeSeries) -> bool:
    """Whether the file says when its record started (LabVIEW ``Time_Pref Absolute``: s since 1904)."""
    return raw.info.get("absolute_start_s") is not None


def _clock_start(raw: TimeSeries) -> float:
    """The record's first sample on the file's clock: absolute when the file says, else its time stamp."""
    absolute = raw.info.get("absolute_start_s")
    return float(absolute) if absolute is not None else float(raw.time[0])


def _read_recording(
    trial: Trial, name: str, spec: Mapping[str, Any], fp, problems: list[DataError]
) -> TimeSeries | None:
    """One recording read, its rate checked against the description; None if it cannot be used."""
    try:
        raw = read_force_file(trial, name)
    except DataError as exc:
        problems.append(exc)
        return None
    source = raw.info.get("file", spec["file"])
    try:
        file_rate = uniform_sample_rate(
            raw.time - raw.time[0],
            source=source,
            jitter_fraction=fp["time_jitter_fraction"],
            first_line=raw.info.get("first_data_line"),
        )
    except DataError as exc:
        problems.append(exc)
        return None
    declared = float(spec["sample_rate_hz"])
    if abs(file_rate / declared - 1.0) > fp["rate_tolerance"]:
        problems.append(
            DataError(
                trial.source,
                f"declares {declared:g} Hz but {source} is sampled at {file_rate:.6g} Hz",
                where=f"key '{_recording_key(name)}.sample_rate_hz'",
            )
        )
    raw.info["recording"] = name
    raw.info["record_start_s"] = float(raw.time[0])
    raw.info["absolute_clock"] = _absolute_clock(raw)
    return raw


def _trigger_recording(trial: Trial, raws: Mapping[str, TimeSeries]) -> str | None:
    """The recording holding ``sync.trigger_channel``: named, else the first that has it."""
    if trial.sync.get("method") != "trigger":
        return None
    named = trial.sync.get("trigger_recording")
    if named is not None:
        return named if named in raws else None
    channel = trial.sync["trigger_channel"]
    for name, raw in raws.items():
        if channel in raw:
            return name
    return next(iter(raws))  # reported there as a missing column


def _edge_or_problem(
    trial: Trial,
    raw: TimeSeries,
    channel: str,
    rule: Mapping[str, Any],
    settings: Mapping[str, Any],
    problems: list[DataError],
    *,
    key: str,
) -> float | None:
    """The trigger's edge (s from the record's start) by ``rule``'s level, edge and crossing."""
    values = raw[channel]
    level = rule.get("level_v")
    if level is None:
        level = trigger_level(values, fraction=settings["sync"]["trigger_fraction"])
    try:
        return trigger_edge_time(
            raw.time - raw.time[0],
            values,
            level=float(level),
            edge=rule.get("edge", DEFAULT_EDGE),
            crossing=rule.get("crossing", DEFAULT_CROSSING),
            source=raw.info.get("file", trial.source),
            where=f"channel {channel!r} ({key})",
        )
    except DataError as exc:
        problems.append(exc)
        return None


def _recording_clocks(
    trial: Trial,
    raws: Mapping[str, TimeSeries],
    reference: str,
    edges: dict[str, float],
    settings: Mapping[str, Any],
    problems: list[DataError],
) -> dict[str, RecordClock]:
    """Each recording's clock on the reference recording's, checked against the files' own stamps.

    The alignment of a recording is ``forces.recordings.<name>.alignment``; by default
    ``clock`` when both files stamp absolute time, else ``start``. A declared ``start``
    that the files' absolute stamps contradict, or an alignment that leaves a recording
    not overlapping the reference, is an error: the description is wrong.
    """
    if reference not in raws:
        return {}
    ref = raws[reference]
    ref_start = _clock_start(ref)
    ref_span = float(ref.time[-1] - ref.time[0])
    clocks = {
        reference: RecordClock(
            reference,
            reference,
            "reference",
            start_s=ref_start,
            absolute=_absolute_clock(ref),
            reference_start_s=ref_start,
        )
    }
    specs = trial.forces.get("recordings") or {}
    for name, raw in raws.items():
        if name == reference:
            continue
        key = f"forces.recordings.{name}.alignment"
        absolute = _absolute_clock(raw)
        both_absolute = absolute and clocks[reference].absolute
        alignment = dict(specs.get(name, {}).get("alignment") or {})
        method = alignment.get("method", "clock" if both_absolute else "start")
        drift = float(alignment.get("drift_ppm", 0.0))
        start = _clock_start(raw)
        period = 1.0 / float(trial.recordings[name]["sample_rate_hz"])
        # two samples or 1 ms: what a shared start can differ by (one DAQ scan), not a tuning knob
        start_tolerance = max(2.0 * period, 1e-3)
        shift, anchor = 0.0, 0.0
        if method == "clock":
            shift = start - ref_start
        elif method == "start":
            if both_absolute and abs(start - ref_start) > start_tolerance:
                problems.append(
                    DataError(
                        trial.source,
                        f"alignment 'start', but the files' absolute clocks say recording {name!r} "
                        f"started {1e3 * (start - ref_start):+.3f} ms after {reference!r}: use 'clock'",
                        where=f"key '{key}'",
                    )
                )
                continue
        elif method == "offset":
            shift = float(alignment["offset_s"])
        else:  # trigger
            channel = alignment["trigger_channel"]
            if channel not in raw:
                problems.append(_missing(trial, raw, channel, f"{key}.trigger_channel"))
                continue
            own = _edge_or_problem(trial, raw, channel, alignment, settings, problems, key=key)
            if own is None:
                continue
            if reference not in edges:
                problems.append(
                    DataError(
                        trial.source,
                        f"alignment by trigger needs the reference recording {reference!r}'s "
                        "trigger (sync.trigger_channel in it)",
                        where=f"key '{key}'",
                    )
                )
                continue
            shift, anchor = edges[reference] - own, own
        clock = RecordClock(
            name, reference, method, shift, anchor, drift, start, absolute, ref_start
        )
        span = clock.to_reference(np.array([0.0, float(raw.time[-1] - raw.time[0])]))
        if span[1] < 0.0 or span[0] > ref_span:
            problems.append(
                DataError(
                    trial.source,
                    f"after alignment {method!r} recording {name!r} spans {span[0]:.6g}..{span[1]:.6g} s "
                    f"of {reference!r}'s 0..{ref_span:.6g} s: they do not overlap",
                    where=f"key '{key}'",
                )
            )
            continue
        clocks[name] = clock
    return clocks


def _body_weight_problem(
    trial: Trial, plates: list[TimeSeries], fp, *, gravity_m_s2: float
) -> DataError | None:
    """A problem when no plate's vertical reaction comes near the body weight.

    Every stance of a walking or running bird peaks near or above one body
    weight (the paper's quails at 1.6, section 3.1). A most-loaded plate peaking
    below ``forceplate.min_peak_body_weights`` body weights means ``body_mass_kg``
    is too large (grams typed as kilograms, which the 160 kg bound of
    :mod:`pipeline.trial` cannot catch for a bird under 160 g) or the forces are
    not in newtons.
    """
    weight = trial.body_mass_kg * float(gravity_m_s2)
    peak = max(float(np.nanmax(s["force"][:, 1], initial=0.0)) for s in plates)
    limit = float(fp["min_peak_body_weights"])
    if peak >= limit * weight:
        return None
    return CheckFinding(
        trial.source,
        f"the most loaded plate peaks at {peak:.4g} N = {peak / weight:.3g} body weights of "
        f"{trial.body_mass_kg:g} kg (at least forceplate.min_peak_body_weights = {limit:g} expected): "
        "is body_mass_kg in grams, the force signal not in N, or a plate rotation that does not map "
        "the sensor's z to lab y (up)?",
        check="peak_force_body_weights",
        where="key 'body_mass_kg'",
    )


def _missing(trial: Trial, raw: TimeSeries, name: str, key: str) -> DataError:
    available = ", ".join(repr(c) for c in raw.channels[:20])
    return DataError(
        trial.source,
        f"column {name!r} is not in {raw.info.get('file')} (it has {available})",
        where=f"key {key!r}",
    )


_VOLT_LABELS = {"v", "volt", "volts"}
_MILLIVOLT_LABELS = {"mv", "millivolt", "millivolts"}
_FORCE_LABELS = {
    "n", "newton", "newtons", "n·m", "n.m", "nm", "n-m", "n*m", "n·mm", "n.mm", "nmm", "n-mm", "n*mm",
}  # fmt: skip


def _unit_problem(unit: str, signal: str, component: str) -> str | None:
    """A problem when the file's own unit label contradicts forces.signal (unlabelled: no check)."""
    label = unit.strip().lower()
    if not label:
        return None
    if signal == "volts" and label in _MILLIVOLT_LABELS:
        return "the file labels this channel mV but forces.signal is 'volts' (V expected)"
    if signal == "volts" and label in _FORCE_LABELS:
        # calibrated forces or torques put through the volts calibration: plausible sizes,
        # wrong numbers
        return f"the file labels this channel {unit!r} (a force or torque) but forces.signal is 'volts'; use signal 'forces'"
    if (
        signal in ("forces", "lab_grf")
        and (label in _VOLT_LABELS or label in _MILLIVOLT_LABELS)
        and not component.startswith("CoP")
    ):
        return f"the file labels this channel {unit!r} but forces.signal is {signal!r} (N, N·m expected); use signal 'volts' with a calibration"
    return None


def _channel_problems(values, name, raw, source, *, check_saturation, fp) -> list[DataError]:
    problems = []
    missing = np.isnan(values)
    if missing.all():
        problems.append(
            DataError(
                source, "channel holds no numbers (NaN-only / empty)", where=f"column {name!r}"
            )
        )
        return problems
    if missing.any():
        i = int(np.argmax(missing))
        first = raw.info.get("first_data_line")
        where = (
            f"line {first + i}, column {name!r}"
            if first is not None
            else f"column {name!r}, sample {i}"
        )
        problems.append(
            DataError(source, f"{int(missing.sum())} missing value(s), the first here", where=where)
        )
    if check_saturation:
        peak = float(np.nanmax(np.abs(values)))
        if peak > fp["max_abs_volts"]:
            problems.append(
                DataError(
                    source,
                    f"values up to {peak:g} exceed the ±{fp['max_abs_volts']:g} V input range: is the channel in mV, not V?",
                    where=f"column {name!r}",
                )
            )
        elif peak >= fp["saturation_v"]:
            n = int((np.abs(values) >= fp["saturation_v"]).sum())
            problems.append(
                DataError(
                    source,
                    f"saturated: {n} sample(s) at |V| >= {fp['saturation_v']:g} V (the amplifier clipped)",
                    where=f"column {name!r}",
                )
            )
    return problems


def _plate_series(
    trial: Trial,
    plate: PlateSpec,
    index: int,
    raw: TimeSeries,
    source: str,
    trigger: np.ndarray | None,
    fp: Mapping[str, Any],
    problems: list[DataError],
    *,
    gravity_m_s2: float,
    clock: RecordClock | None = None,
) -> TimeSeries | None:
    recording = trial.recordings[plate.recording]
    signal = recording["signal"]
    key = f"plates[{index}].channels"
    columns = {}
    local = []
    for component, name in plate.channels.items():
        if name not in raw:
            local.append(_missing(trial, raw, name, f"{key}.{component}"))
            continue
        columns[component] = raw[name]
        unit_problem = _unit_problem(raw.unit(name), signal, component)
        if unit_problem:
            local.append(DataError(source, unit_problem, where=f"column {name!r}"))
        local.extend(
            _channel_problems(
                raw[name], name, raw, source, check_saturation=signal == "volts", fp=fp
            )
        )
    if local:
        problems.extend(local)
        return None  # this plate cannot be computed; its problems are listed
    # from the record's first sample: the bias windows' clock, whatever the file's clock
    time = raw.time - raw.time[0]
    bias_window, drift_window = _windows(plate, time, raw, trial, index)
    info: dict[str, Any] = {
        "file": source,
        "format": recording["format"],
        "signal": signal,
        "plate": plate.id,
        "leg": plate.leg,
    }
    if signal == "lab_grf":
        lab = _lab_grf(columns, plate, recording, fp)
    else:
        values = np.column_stack([columns[k] for k in _LOAD_KEYS])
        if signal == "volts":
            bias, bias_info = bias_signal(
                values,
                time,
                bias_window_s=bias_window,
                drift_window_s=drift_window,
                remove_drift=bool(fp["remove_drift"]),
                source=trial.source,
                where=f"key 'plates[{index}].bias_window_s'",
            )
            loads = calibrate(values, plate.calibration_matrix, bias)
            info.update(calibration=plate.calibration_source, **bias_info)
        else:
            loads = values.copy()
            loads[:, 3:] *= plate.torque_to_nm
            if bias_window is not None:
                bias, bias_info = bias_signal(
                    loads,
                    time,
                    bias_window_s=plate.bias_window_s,
                    drift_window_s=plate.drift_window_s,
                    remove_drift=bool(fp["remove_drift"]),
                    source=trial.source,
                    where=f"key 'plates[{index}].bias_window_s'",
                )
                loads = loads - bias
                info.update(bias_info)
        lab = plate_loads_to_lab(
            loads,
            rotation=plate.rotation,
            origin_m=plate.origin_m,
            sensor_offset_h_m=plate.sensor_offset_h_m,
            surface_centre_xy_m=plate.surface_centre_xy_m,
            min_fz_n=fp["cop_min_fz_n"],
        )
        lab["normal"] = plate.rotation[:, 2]
        lab["origin"] = plate.origin_m
    weight = trial.body_mass_kg * float(gravity_m_s2)
    peak = float(np.nanmax(np.abs(lab["force"]))) if lab["force"].size else 0.0
    if peak > fp["max_peak_body_weights"] * weight:
        unit = "mV, not V" if signal == "volts" else "mV (or another unit), not N"
        problems.append(
            DataError(
                source,
                f"plate {plate.id} peaks at {peak:.4g} N = {peak / weight:.0f} body weights (limit {fp['max_peak_body_weights']:g}): is the signal in {unit}, or body_mass_kg wrong?",
                where=f"columns {', '.join(repr(plate.channels[k]) for k in ('Fx', 'Fy', 'Fz'))}",
            )
        )
    rot = trial.travel_rotation
    data = {
        "force": lab["force"] @ rot.T,
        "moment": lab["moment"] @ rot.T,
        "cop": lab["cop"] @ rot.T,
        "free_moment": lab["free_moment"],
    }
    units = {"force": "N", "moment": "N·m", "cop": "m", "free_moment": "N·m"}
    if trigger is not None:
        data["trigger"] = trigger
        units["trigger"] = raw.unit(trial.sync["trigger_channel"]) or "V"
    info.update(
        mirrored=trial.mirrored,
        origin_m=(rot @ lab["origin"]).tolist(),
        normal=(rot @ lab["normal"]).tolist(),
        sample_rate_hz=float(recording["sample_rate_hz"]),
        cop_min_fz_n=fp["cop_min_fz_n"],
    )
    if clock is not None:
        info["clock"] = clock.as_info()
        time = clock.to_reference(time)
    return TimeSeries(time, data, units=units, info=info)


def _windows(
    plate: PlateSpec, time: np.ndarray, raw: TimeSeries, trial: Trial, index: int
) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
    """The bias and drift windows in s from the record's start (samples converted: [first, stop))."""
    out = []
    for unit in ("bias", "drift"):
        seconds = getattr(plate, f"{unit}_window_s")
        samples = getattr(plate, f"{unit}_window_samples")
        if samples is None:
            out.append(seconds)
            continue
        if samples[1] > time.size:
            raise DataError(
                trial.source,
                f"window {list(samples)} reaches beyond the record's {time.size} samples "
                f"({raw.info.get('file')})",
                where=f"key 'plates[{index}].{unit}_window_samples'",
            )
        # the window's samples are [first, stop): the mean over exactly those samples
        period = float(time[-1] - time[0]) / max(time.size - 1, 1)
        out.append(
            (float(time[samples[0]]) - 0.25 * period, float(time[samples[1] - 1]) + 0.25 * period)
        )
    return out[0], out[1]


def _lab_grf(columns, plate: PlateSpec, recording: Mapping[str, Any], fp) -> dict[str, np.ndarray]:
    # Already the reaction on the bird in the lab frame, applied at the CoP
    # with a torque (OpenSim convention: torque about the point of application).
    to_m = 1e-3 if recording.get("length_unit", "m") == "mm" else 1.0
    force = np.column_stack([columns["Fx"], columns["Fy"], columns["Fz"]])
    point = np.column_stack([columns["CoPx"], columns["CoPy"], columns["CoPz"]]) * to_m
    torque = np.column_stack([columns.get(k, np.zeros(len(force))) for k in ("Tx", "Ty", "Tz")])
    return lab_grf_loads(force, point, torque, origin_m=plate.origin_m, min_fz_n=fp["cop_min_fz_n"])
