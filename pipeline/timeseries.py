"""One time-series container that carries units and events.

Readers produce :class:`TimeSeries`, and stages pass them along. Data are
positional; options are keyword-only. Modelled on Kinetics Toolkit's
``TimeSeries``: a time vector, named channels of any trailing shape, a unit per
channel, a list of named events, and free-form ``info`` (provenance: source
file, filter settings applied, ...).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Event:
    """A named instant, e.g. ``Event(0.213, "touchdown", plate=2)``."""

    time: float
    name: str
    plate: int | None = None
    leg: str | None = None


@dataclass
class TimeSeries:
    """Channels sampled on a common, strictly increasing time vector.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times in seconds (or dimensionless time, with ``time_unit``).
    data : dict of str to ndarray, each of shape (n, ...)
        The channels.
    units : dict of str to str
        The unit of each channel ("N", "N·m", "m", "V", "1" for dimensionless).
    events : list of Event
        Named instants.
    info : dict
        Provenance and settings applied (e.g. ``{"filter": {...}}``).
    time_unit : str
        ``"s"`` unless the series is dimensionless.

    Examples
    --------
    >>> ts = TimeSeries(np.arange(3) / 1000.0, {"Fz": np.array([0.0, 1.0, 2.0])}, units={"Fz": "N"})
    >>> ts.sample_rate_hz
    1000.0
    >>> ts.unit("Fz")
    'N'
    """

    time: np.ndarray
    data: dict[str, np.ndarray] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    time_unit: str = "s"

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, dtype=float)
        if self.time.ndim != 1:
            raise ValueError(f"time must be one-dimensional, got shape {self.time.shape}")
        for name, values in self.data.items():
            values = np.asarray(values)
            if values.shape[:1] != self.time.shape:
                raise ValueError(
                    f"channel {name!r} has {values.shape[0] if values.ndim else 0} samples, time has {self.time.size}"
                )
            self.data[name] = values

    @property
    def n_samples(self) -> int:
        return int(self.time.size)

    @property
    def sample_rate_hz(self) -> float:
        """Nominal sample rate from the median time step."""
        if self.time.size < 2:
            raise ValueError("a sample rate needs at least two samples")
        return float(1.0 / np.median(np.diff(self.time)))

    def unit(self, name: str) -> str:
        return self.units.get(name, "")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def __contains__(self, name: object) -> bool:
        return name in self.data

    @property
    def channels(self) -> list[str]:
        return list(self.data)

    def add_event(self, time: float, name: str, **kwargs: Any) -> None:
        self.events.append(Event(float(time), name, **kwargs))

    def events_named(self, name: str) -> list[Event]:
        return sorted((e for e in self.events if e.name == name), key=lambda e: e.time)

    def copy(self) -> TimeSeries:
        return copy.deepcopy(self)

    def with_data(self, data: dict[str, np.ndarray], **info: Any) -> TimeSeries:
        """A copy with ``data`` replacing the channels it names, and ``info`` merged in.

        Unchanged channels are copied; the values of ``info`` are shared with the
        original (provenance records such as a fitted undistortion model are large
        and never modified, so they are not deep-copied on every stage).
        """
        channels = {name: values.copy() for name, values in self.data.items() if name not in data}
        channels.update({name: np.asarray(values) for name, values in data.items()})
        return TimeSeries(
            self.time.copy(),
            channels,
            units=dict(self.units),
            events=list(self.events),
            info={**self.info, **info},
            time_unit=self.time_unit,
        )

    def slice_time(self, start: float, stop: float) -> TimeSeries:
        """Samples with ``start <= t <= stop`` (events outside are dropped)."""
        keep = (self.time >= start) & (self.time <= stop)
        return TimeSeries(
            self.time[keep],
            {k: v[keep] for k, v in self.data.items()},
            units=dict(self.units),
            events=[e for e in self.events if start <= e.time <= stop],
            info=copy.deepcopy(self.info),
            time_unit=self.time_unit,
        )

    def to_frame(self):
        """A tidy :class:`pandas.DataFrame`: ``time_s`` and one column per scalar component.

        Vector channels of shape (n, 3) become ``<name>_x``, ``<name>_y``, ``<name>_z``.
        """
        # pandas (heavy) loads only when this is called
        import pandas as pd

        columns: dict[str, np.ndarray] = {f"time_{self.time_unit}": self.time}
        for name, values in self.data.items():
            if values.ndim == 1:
                columns[name] = values
            else:
                flat = values.reshape(values.shape[0], -1)
                suffixes = "xyz" if flat.shape[1] == 3 else [str(i) for i in range(flat.shape[1])]
                for i, suffix in enumerate(suffixes):
                    columns[f"{name}_{suffix}"] = flat[:, i]
        return pd.DataFrame(columns)
