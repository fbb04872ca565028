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
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.io import FORCE_READERS
from pipeline.io import read_force_file as read_force_format
from pipeline.physics.forceplate import bias_signal, calibrate, lab_grf_loads, plate_loads_to_lab
from pipeline.timeseries import TimeSeries
from pipeline.trial import PlateSpec, Trial
from pipeline.validation import uniform_sample_rate

_LOAD_KEYS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


def read_force_file(trial: Trial) -> TimeSeries:
    """The trial's force file as raw scalar channels (any supported format).

    Raises
    ------
    DataError
        From the format's reader, naming the file and line/column.
    """
    spec = trial.forces
    path = trial.path(spec["file"], key="forces.file")
    fmt = spec["format"]
    if not path.is_file():
        raise DataError(
            trial.source, f"force file {spec['file']!r} not found", where="key 'forces.file'"
        )
    if fmt not in FORCE_READERS:
        raise DataError(trial.source, f"unknown force format {fmt!r}", where="key 'forces.format'")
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
        The first problem (see :func:`force_problems` for all of them).
    """
    plates, problems = force_problems(trial, settings)
    if problems:
        raise problems[0]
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
    try:
        raw = read_force_file(trial)
    except DataError as exc:
        return [], [exc]
    source = raw.info.get("file", trial.forces["file"])
    problems: list[DataError] = []
    try:
        file_rate = uniform_sample_rate(
            raw.time,
            source=source,
            jitter_fraction=fp["time_jitter_fraction"],
            first_line=raw.info.get("first_data_line"),
        )
    except DataError as exc:
        return [], [exc]
    declared = float(trial.forces["sample_rate_hz"])
    if abs(file_rate / declared - 1.0) > fp["rate_tolerance"]:
        problems.append(
            DataError(
                trial.source,
                f"declares {declared:g} Hz but {source} is sampled at {file_rate:.6g} Hz",
                where="key 'forces.sample_rate_hz'",
            )
        )
    trigger = None
    if trial.sync.get("method") == "trigger":
        name = trial.sync["trigger_channel"]
        if name not in raw:
            problems.append(_missing(trial, raw, name, "sync.trigger_channel"))
        else:
            trigger = raw[name]
            problems.extend(
                _channel_problems(trigger, name, raw, source, check_saturation=False, fp=fp)
            )
    plates = []
    for index, plate in enumerate(trial.plates):
        try:
            series = _plate_series(
                trial, plate, index, raw, source, trigger, fp, problems, gravity_m_s2=gravity
            )
        except DataError as exc:
            problems.append(exc)
            continue
        if series is not None:
            plates.append(series)
    if plates and len(plates) == len(trial.plates):
        problem = _body_weight_problem(trial, plates, fp, gravity_m_s2=gravity)
        if problem is not None:
            problems.append(problem)
    return plates, problems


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
    return DataError(
        trial.source,
        f"the most loaded plate peaks at {peak:.4g} N = {peak / weight:.3g} body weights of "
        f"{trial.body_mass_kg:g} kg (at least {limit:g} expected): is body_mass_kg in grams, "
        "the force signal not in N, or a plate rotation that does not map the sensor's z to lab y (up)?",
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
) -> TimeSeries | None:
    signal = trial.forces["signal"]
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
    time = raw.time
    info: dict[str, Any] = {
        "file": source,
        "format": trial.forces["format"],
        "signal": signal,
        "plate": plate.id,
        "leg": plate.leg,
    }
    if signal == "lab_grf":
        lab = _lab_grf(columns, plate, trial, fp)
    else:
        values = np.column_stack([columns[k] for k in _LOAD_KEYS])
        if signal == "volts":
            bias, bias_info = bias_signal(
                values,
                time,
                bias_window_s=plate.bias_window_s,
                drift_window_s=plate.drift_window_s,
                remove_drift=bool(fp["remove_drift"]),
                source=trial.source,
                where=f"key 'plates[{index}].bias_window_s'",
            )
            loads = calibrate(values, plate.calibration_matrix, bias)
            info.update(calibration=plate.calibration_source, **bias_info)
        else:
            loads = values.copy()
            loads[:, 3:] *= plate.torque_to_nm
            if plate.bias_window_s is not None:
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
        sample_rate_hz=float(trial.forces["sample_rate_hz"]),
        cop_min_fz_n=fp["cop_min_fz_n"],
    )
    return TimeSeries(time, data, units=units, info=info)


def _lab_grf(columns, plate: PlateSpec, trial: Trial, fp) -> dict[str, np.ndarray]:
    # Already the reaction on the bird in the lab frame, applied at the CoP
    # with a torque (OpenSim convention: torque about the point of application).
    to_m = 1e-3 if trial.forces.get("length_unit", "m") == "mm" else 1.0
    force = np.column_stack([columns["Fx"], columns["Fy"], columns["Fz"]])
    point = np.column_stack([columns["CoPx"], columns["CoPy"], columns["CoPz"]]) * to_m
    torque = np.column_stack([columns.get(k, np.zeros(len(force))) for k in ("Tx", "Ty", "Tz")])
    return lab_grf_loads(force, point, torque, origin_m=plate.origin_m, min_fz_n=fp["cop_min_fz_n"])
