"""Synchronization of the force and kinematic streams (paper section 2.1.3: a post-trigger).

Clocks: the kinematic clock is the one :func:`pipeline.workflow.kinematics.load_trial_kinematics`
produces, t = (frame − 1) / frame_rate_hz (frame numbers as in the file, see
``kinematics.first_frame``; when the kinematics carry ``info["frames"]`` the
frame at t = 0 is taken from them); the force clock is the force file's own
time column. ``force_offset_s`` is the force-clock time of kinematic
t = 0, so a force sample at force time τ is at kinematic time τ − force_offset_s.

* ``sync.method = "trigger"``: the offset is the force-clock time of the trigger's
  first edge (``edge``: rising, default, or falling) through ``level_v``, minus the
  kinematic time of ``kinematics_trigger_frame`` (a frame number, or ``"first"`` /
  ``"last"``). ``crossing`` says which time the edge is: ``"first_sample"``
  (default), the first sample at or beyond the level, which is what DAQ software
  means by a trigger; or ``"interpolated"``, the linear interpolation between the
  samples around the crossing. A 0 → 5 V step read at 2.5 V differs by half a
  sample between the two.
* ``sync.method = "offset"``: ``force_offset_s`` (or ``force_offset_samples``
  / force sample rate) as given.
* ``sync.clock_drift_ppm``: the force clock runs this many parts per million faster
  than the x-ray clock; a force time τ is at kinematic time
  (τ − force_offset_s) / (1 + drift·1e-6).

Resampling onto the kinematic frames (the one time base the stages use):

* rates equal and the offset a whole number of force samples: the samples are
  picked, unchanged (``"shift"``);
* force rate above the kinematic rate: the mean of the force over each frame's
  interval [t − Δ/2, t + Δ/2], Δ the frame interval, computed exactly for the
  piecewise-linear force from its cumulative trapezoid integral (a boxcar
  anti-alias filter; ``"interval_mean"``);
* otherwise: linear interpolation (``"linear"``).

Force and moment are resampled; CoP and free moment are then recomputed from
them (:func:`pipeline.physics.forceplate.cop_from_surface_moment`), because a
ratio of resampled signals is not the resampled ratio.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.physics.forceplate import cop_from_surface_moment
from pipeline.timeseries import TimeSeries

#: The trigger edge rule when the description gives none (docs/trial_folder.md, "Synchronization").
DEFAULT_EDGE = "rising"
DEFAULT_CROSSING = "first_sample"


@dataclass
class SynchronizedTrial:
    """Kinematics and forces on one time base (the kinematic frames' times).

    Attributes
    ----------
    kinematics : TimeSeries
        Unchanged.
    forces : list of TimeSeries
        One per plate, resampled onto ``kinematics.time`` (NaN outside the force
        record when partial overlap is allowed).
    force_offset_s : float
        Force-clock time of kinematic t = 0 (s).
    method : str
        ``"trigger"`` or ``"offset"``.
    resampling : str
        ``"shift"``, ``"interval_mean"`` or ``"linear"``.
    trigger_time_s : float or None
        Force-clock time of the trigger edge (s).
    info : dict
        ``force_coverage_s`` (kinematic-clock interval the force record covers), rates.
    """

    kinematics: TimeSeries
    forces: list[TimeSeries]
    force_offset_s: float
    method: str
    resampling: str
    trigger_time_s: float | None = None
    info: dict[str, Any] = field(default_factory=dict)


def trigger_level(values: np.ndarray, *, fraction: float) -> float:
    """Threshold at ``fraction`` of the channel's range: ``min + fraction · (max − min)``.

    Examples
    --------
    >>> trigger_level(np.array([0.0, 0.1, 5.0]), fraction=0.5)
    2.5
    """
    low = float(np.nanmin(values))
    high = float(np.nanmax(values))
    return low + fraction * (high - low)


def first_rising_edge(
    time: np.ndarray,
    values: np.ndarray,
    *,
    level: float,
    source: str = "force file",
    where: str = "trigger channel",
) -> float:
    """Time of the first upward crossing of ``level`` (s), linearly interpolated.

    A crossing is a sample pair with ``v[i−1] < level <= v[i]``; a channel that
    starts above the level must first fall below it.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    values : ndarray, shape (n,)
        The trigger channel.
    level : float
        Threshold in the channel's unit.

    Returns
    -------
    float
        Crossing time (s).

    Raises
    ------
    DataError
        If the channel never rises through ``level`` (the trigger never fired).

    Examples
    --------
    >>> first_rising_edge(np.arange(5) * 0.001, np.array([0.0, 0.0, 1.0, 5.0, 5.0]), level=2.5)
    0.002375
    """
    values = np.asarray(values, dtype=float)
    below = values[:-1] < level
    above = values[1:] >= level
    edges = np.flatnonzero(below & above)
    if edges.size == 0:
        low, high = np.nanmin(values), np.nanmax(values)
        raise DataError(
            source,
            f"the trigger never fires: no rise through {level:g} (channel spans {low:g}..{high:g})",
            where=where,
        )
    i = int(edges[0])
    fraction = (level - values[i]) / (values[i + 1] - values[i])
    return float(time[i] + fraction * (time[i + 1] - time[i]))


def trigger_edge_time(
    time: np.ndarray,
    values: np.ndarray,
    *,
    level: float,
    edge: str = DEFAULT_EDGE,
    crossing: str = DEFAULT_CROSSING,
    source: str = "force file",
    where: str = "trigger channel",
) -> float:
    """Time of the trigger's first ``edge`` through ``level`` (s), by the ``crossing`` rule.

    Parameters
    ----------
    time, values : ndarray, shape (n,)
        Sample times (s) and the trigger channel.
    level : float
        Threshold in the channel's unit.
    edge : {"rising", "falling"}
        A rising edge is a sample pair ``v[i−1] < level <= v[i]``, a falling one
        ``v[i−1] > level >= v[i]``; a channel already past the level must first come back.
    crossing : {"first_sample", "interpolated"}
        ``"first_sample"``: the time of ``v[i]``, the first sample at (or beyond) the
        level; ``"interpolated"``: the linearly interpolated crossing between the two.

    Raises
    ------
    DataError
        If the channel never passes the level that way (the trigger never fired).

    Examples
    --------
    >>> t, v = np.arange(5) * 0.001, np.array([0.0, 0.0, 5.0, 5.0, 5.0])
    >>> trigger_edge_time(t, v, level=2.5), trigger_edge_time(t, v, level=2.5, crossing="interpolated")
    (0.002, 0.0015)
    >>> trigger_edge_time(t, 5.0 - v, level=2.5, edge="falling")
    0.002
    """
    if edge not in ("rising", "falling"):
        raise ValueError(f"edge must be 'rising' or 'falling', got {edge!r}")
    if crossing not in ("first_sample", "interpolated"):
        raise ValueError(f"crossing must be 'first_sample' or 'interpolated', got {crossing!r}")
    values = np.asarray(values, dtype=float)
    sign = 1.0 if edge == "rising" else -1.0
    if crossing == "interpolated" and edge == "rising":
        return first_rising_edge(time, values, level=level, source=source, where=where)
    if crossing == "interpolated":
        return first_rising_edge(time, -values, level=-level, source=source, where=where)
    signed, threshold = sign * values, sign * level
    edges = np.flatnonzero((signed[:-1] < threshold) & (signed[1:] >= threshold))
    if edges.size == 0:
        low, high = np.nanmin(values), np.nanmax(values)
        way = "rise" if edge == "rising" else "fall"
        raise DataError(
            source,
            f"the trigger never fires: no {way} through {level:g} (channel spans {low:g}..{high:g})",
            where=where,
        )
    return float(time[int(edges[0]) + 1])


def kinematic_frame_time(frame: int, *, frame_zero: int, frame_rate_hz: float) -> float:
    """Kinematic-clock time of a frame number (s); ``frame_zero`` is the frame at t = 0.

    Examples
    --------
    >>> kinematic_frame_time(101, frame_zero=1, frame_rate_hz=1000.0)
    0.1
    """
    return (frame - frame_zero) / frame_rate_hz


def frame_at_time_zero(kinematics: TimeSeries | None, *, frame_rate_hz: float) -> int:
    """The frame number at kinematic t = 0: from ``kinematics.info["frames"]`` if present, else 1.

    Examples
    --------
    >>> ts = TimeSeries(np.array([0.004, 0.005]), info={"frames": [5, 6]})
    >>> frame_at_time_zero(ts, frame_rate_hz=1000.0)
    1
    """
    if kinematics is not None and kinematics.info.get("frames") is not None:
        frames = np.asarray(kinematics.info["frames"])
        return round(float(frames[0]) - float(kinematics.time[0]) * frame_rate_hz)
    return 1


def trigger_frame_number(
    value: int | str, kinematics: TimeSeries | None, *, frame_zero: int
) -> int:
    """The frame number of ``sync.kinematics_trigger_frame``: a number, ``"first"`` or ``"last"``.

    ``"last"`` needs the kinematics (their last frame); without them (a first
    check that the trigger fires at all) the first frame stands in.

    Examples
    --------
    >>> ts = TimeSeries(np.arange(3) * 0.001, info={"frames": [1, 2, 3]})
    >>> trigger_frame_number("last", ts, frame_zero=1), trigger_frame_number(7, None, frame_zero=1)
    (3, 7)
    """
    if not isinstance(value, str):
        return int(value)
    if value == "first" or kinematics is None:
        if kinematics is not None and kinematics.info.get("frames") is not None:
            return int(np.asarray(kinematics.info["frames"])[0])
        return (
            frame_zero
            if kinematics is None
            else frame_zero + round(float(kinematics.time[0]) * kinematics.sample_rate_hz)
        )
    if kinematics.info.get("frames") is not None:
        return int(np.asarray(kinematics.info["frames"])[-1])
    return frame_zero + round(float(kinematics.time[-1]) * kinematics.sample_rate_hz)


def force_offset_from_spec(
    sync_spec: Mapping[str, Any],
    *,
    force_time: np.ndarray | None = None,
    trigger_values: np.ndarray | None = None,
    force_rate_hz: float,
    frame_zero: int = 1,
    frame_rate_hz: float,
    trigger_fraction: float,
    source: str = "trial.json",
    edge_time_s: float | None = None,
    record_start_s: float = 0.0,
    kinematics: TimeSeries | None = None,
) -> tuple[float, float | None]:
    """``(force_offset_s, trigger_time_s)`` from a ``trial.json`` ``sync`` section.

    Parameters
    ----------
    sync_spec : mapping
        ``{"method": "trigger", "trigger_channel", "level_v"?, "edge"?, "crossing"?,
        "kinematics_trigger_frame", "clock_drift_ppm"?}`` or ``{"method": "offset",
        "force_offset_s" | "force_offset_samples"}``.
    force_time, trigger_values : ndarray, shape (n,), optional
        The force clock and the trigger channel (method ``"trigger"``), unless
        ``edge_time_s`` is given.
    force_rate_hz : float
        Force sample rate (for ``force_offset_samples``).
    frame_zero, frame_rate_hz : int, float
        The frame number at kinematic t = 0 (see :func:`frame_at_time_zero`) and the frame rate.
    trigger_fraction : float
        ``sync.trigger_fraction``, used when ``level_v`` is absent.
    edge_time_s : float, optional
        The trigger's edge already found (force clock, s).
    record_start_s : float
        The file-clock time of the force clock's 0 (the record's first sample):
        ``force_offset_s`` is given on the file's clock.
    kinematics : TimeSeries, optional
        For ``kinematics_trigger_frame`` ``"first"`` / ``"last"``.

    Returns
    -------
    force_offset_s : float
        Force-clock time of kinematic t = 0 (s).
    trigger_time_s : float or None
    """
    drift = 1.0 + float(sync_spec.get("clock_drift_ppm", 0.0)) * 1e-6
    if sync_spec["method"] == "offset":
        if "force_offset_samples" in sync_spec:
            return float(sync_spec["force_offset_samples"]) / force_rate_hz, None
        return float(sync_spec["force_offset_s"]) - record_start_s, None
    edge = edge_time_s
    if edge is None:
        if force_time is None or trigger_values is None:
            raise DataError(
                source,
                "trigger synchronization needs the trigger channel",
                where="key 'sync.trigger_channel'",
            )
        level = sync_spec.get("level_v")
        if level is None:
            level = trigger_level(trigger_values, fraction=trigger_fraction)
        edge = trigger_edge_time(
            force_time,
            trigger_values,
            level=level,
            edge=sync_spec.get("edge", DEFAULT_EDGE),
            crossing=sync_spec.get("crossing", DEFAULT_CROSSING),
            source=source,
            where=f"channel {sync_spec['trigger_channel']!r}",
        )
    frame = trigger_frame_number(
        sync_spec["kinematics_trigger_frame"], kinematics, frame_zero=frame_zero
    )
    frame_time = kinematic_frame_time(frame, frame_zero=frame_zero, frame_rate_hz=frame_rate_hz)
    return edge - frame_time * drift, edge


def resample(
    time: np.ndarray,
    values: np.ndarray,
    target: np.ndarray,
    *,
    method: str,
    interval_s: float | None = None,
) -> np.ndarray:
    """Resample ``values`` (n, ...) from ``time`` onto ``target`` (m,); NaN outside ``time``.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Source times, on the target's clock (s).
    values : ndarray, shape (n,) or (n, k)
    target : ndarray, shape (m,)
    method : {"linear", "interval_mean"}
    interval_s : float
        Frame interval Δ for ``"interval_mean"``.

    Returns
    -------
    ndarray, shape (m,) or (m, k)

    Examples
    --------
    The interval mean of a line is the line:

    >>> t = np.arange(11) * 0.001
    >>> resample(t, 2.0 * t, np.array([0.004]), method="interval_mean", interval_s=0.004).round(12).tolist()
    [0.008]
    """
    values = np.asarray(values, dtype=float)
    flat = values.reshape(values.shape[0], -1)
    out = np.empty((target.size, flat.shape[1]))
    inside = (target >= time[0] - 1e-12) & (target <= time[-1] + 1e-12)
    if method == "linear":
        for k in range(flat.shape[1]):
            out[:, k] = np.interp(target, time, flat[:, k])
    elif method == "interval_mean":
        half = 0.5 * float(interval_s)
        lo = np.clip(target - half, time[0], time[-1])
        hi = np.clip(target + half, time[0], time[-1])
        width = hi - lo
        integral = _piecewise_linear_integral(time, flat, hi) - _piecewise_linear_integral(
            time, flat, lo
        )
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = integral / width[:, None]
        point = np.column_stack([np.interp(target, time, flat[:, k]) for k in range(flat.shape[1])])
        out[:] = np.where((width > 0)[:, None], mean, point)
    else:
        raise ValueError(f"unknown resampling method {method!r}")
    out[~inside] = np.nan
    return out.reshape((target.size, *values.shape[1:]))


def _piecewise_linear_integral(time: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Exact integral from ``time[0]`` to ``at`` (m,) of the piecewise-linear interpolant of ``values`` (n, k)."""
    steps = np.diff(time)
    cumulative = np.vstack(
        [
            np.zeros((1, values.shape[1])),
            np.cumsum(0.5 * (values[1:] + values[:-1]) * steps[:, None], axis=0),
        ]
    )
    j = np.clip(np.searchsorted(time, at, side="right") - 1, 0, time.size - 2)
    s = (at - time[j])[:, None]
    slope = (values[j + 1] - values[j]) / steps[j][:, None]
    return cumulative[j] + values[j] * s + 0.5 * slope * s * s


def _on_sample_grid(
    shifted: np.ndarray, target: np.ndarray, force_rate: float, tolerance: float
) -> bool:
    """Whether every kinematic frame falls on a force sample (within ``tolerance`` of a sample)."""
    if shifted.size < 2:
        return False
    index = (target - shifted[0]) * force_rate
    return bool(np.allclose(index, np.rint(index), atol=tolerance, rtol=0.0))


def choose_resampling(
    force_rate_hz: float, frame_rate_hz: float, offset_samples: float, *, rate_tolerance: float
) -> str:
    """``"shift"``, ``"interval_mean"`` or ``"linear"`` (see the module docstring).

    Examples
    --------
    >>> choose_resampling(1000.0, 1000.0, 12.0, rate_tolerance=1e-3)
    'shift'
    >>> choose_resampling(2000.0, 500.0, 3.3, rate_tolerance=1e-3)
    'interval_mean'
    """
    same_rate = abs(force_rate_hz / frame_rate_hz - 1.0) <= rate_tolerance
    if same_rate and abs(offset_samples - round(offset_samples)) <= rate_tolerance:
        return "shift"
    if force_rate_hz > frame_rate_hz * (1.0 + rate_tolerance):
        return "interval_mean"
    return "linear"


def synchronize(
    kinematics: TimeSeries,
    forces: list[TimeSeries],
    *,
    force_offset_s: float,
    method: str,
    trigger_time_s: float | None = None,
    require_full_overlap: bool,
    rate_tolerance: float,
    min_fz_n: float,
    source: str = "trial",
    clock_drift_ppm: float = 0.0,
) -> SynchronizedTrial:
    """Put the plates' forces on the kinematic frames' times.

    Parameters
    ----------
    kinematics : TimeSeries
        Landmarks on the kinematic clock (s).
    forces : list of TimeSeries
        Plates from :func:`pipeline.workflow.forces.load_trial_forces` (force clock).
    force_offset_s : float
        Force-clock time of kinematic t = 0 (s).
    method : str
        How the offset was found (recorded).
    trigger_time_s : float, optional
        Recorded.
    require_full_overlap : bool
        Refuse when the force record does not cover every kinematic frame.
    rate_tolerance : float
        ``sync.rate_tolerance``.
    min_fz_n : float
        CoP validity threshold after resampling (N).
    clock_drift_ppm : float
        How much faster the force clock runs than the kinematic one (ppm; see the module docstring).

    Returns
    -------
    SynchronizedTrial

    Raises
    ------
    DataError
        Mismatched stream lengths (the force record does not cover the frames).
    """
    target = kinematics.time
    frame_rate = kinematics.sample_rate_hz
    synced = []
    resampling = "shift"
    coverage = None
    for plate in forces:
        drift = 1.0 + float(clock_drift_ppm) * 1e-6
        force_rate = plate.sample_rate_hz * drift
        shifted = (plate.time - force_offset_s) / drift
        coverage = (float(shifted[0]), float(shifted[-1]))
        gap = 0.5 / max(force_rate, frame_rate)
        if require_full_overlap and (
            target[0] < coverage[0] - gap or target[-1] > coverage[1] + gap
        ):
            raise DataError(
                source,
                f"mismatched stream lengths: kinematic frames span {target[0]:.4f}..{target[-1]:.4f} s but plate "
                f"{plate.info.get('plate')} covers {coverage[0]:.4f}..{coverage[1]:.4f} s after synchronization "
                f"(offset {force_offset_s:.6f} s)",
                where=f"file {plate.info.get('file')!r}",
            )
        offset_samples = (target[0] - shifted[0]) * force_rate
        resampling = choose_resampling(
            force_rate, frame_rate, offset_samples, rate_tolerance=rate_tolerance
        )
        if resampling == "shift" and not _on_sample_grid(
            shifted, target, force_rate, rate_tolerance
        ):
            # drift, or a recording aligned by a fraction of a sample: not a pure shift
            resampling = (
                "linear" if force_rate <= frame_rate * (1 + rate_tolerance) else "interval_mean"
            )
        data: dict[str, np.ndarray] = {}
        if resampling == "shift":
            index = np.rint((target - shifted[0]) * force_rate).astype(int)
            ok = (index >= 0) & (index < plate.n_samples)
            for name, values in plate.data.items():
                picked = np.full((target.size, *values.shape[1:]), np.nan)
                picked[ok] = values[index[ok]]
                data[name] = picked
        else:
            for name in ("force", "moment", "trigger"):
                if name in plate:
                    data[name] = resample(
                        shifted, plate[name], target, method=resampling, interval_s=1.0 / frame_rate
                    )
            cop, free = cop_from_surface_moment(
                data["force"],
                data["moment"],
                origin_m=np.asarray(plate.info["origin_m"]),
                normal=np.asarray(plate.info["normal"]),
                min_fz_n=min_fz_n,
            )
            data["cop"] = cop
            data["free_moment"] = free
        info = dict(plate.info)
        info["sync"] = {
            "method": method,
            "force_offset_s": force_offset_s,
            "trigger_time_s": trigger_time_s,
            "resampling": resampling,
            "force_rate_hz": force_rate,
            "frame_rate_hz": frame_rate,
            "clock_drift_ppm": float(clock_drift_ppm),
        }
        synced.append(
            TimeSeries(
                target.copy(), data, units=dict(plate.units), events=list(plate.events), info=info
            )
        )
    return SynchronizedTrial(
        kinematics=kinematics,
        forces=synced,
        force_offset_s=float(force_offset_s),
        method=method,
        resampling=resampling,
        trigger_time_s=trigger_time_s,
        info={"force_coverage_s": coverage, "frame_rate_hz": frame_rate},
    )
