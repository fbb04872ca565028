"""Shared validators whose errors name the parameter, what was allowed and what came.

Used by readers, stages and the CLI alike so that every message reads the same.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

import numpy as np

from pipeline.errors import DataError


def check_option(
    value: Any, allowed: Collection[Any], *, name: str, source: str = "argument"
) -> Any:
    """Return ``value`` if it is one of ``allowed``; otherwise raise :class:`DataError`.

    Examples
    --------
    >>> check_option("attack", ("aperture", "attack"), name="policy")
    'attack'
    >>> check_option("angle", ("aperture", "attack"), name="policy")
    Traceback (most recent call last):
    ...
    pipeline.errors.DataError: argument: key 'policy': must be one of 'aperture', 'attack'; got 'angle'
    """
    if value not in allowed:
        choices = ", ".join(repr(a) for a in allowed)
        raise DataError(source, f"must be one of {choices}; got {value!r}", where=f"key {name!r}")
    return value


def check_range(
    value: Any,
    *,
    name: str,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
    unit: str = "",
    source: str = "argument",
) -> float:
    """Return ``float(value)`` if it is finite and inside the given bounds.

    Examples
    --------
    >>> check_range(0.2, name="body_mass_kg", low=0.01, high=5, unit="kg")
    0.2
    >>> check_range(200, name="body_mass_kg", low=0.01, high=5, unit="kg")
    Traceback (most recent call last):
    ...
    pipeline.errors.DataError: argument: key 'body_mass_kg': must be in [0.01, 5] kg; got 200
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise DataError(source, f"must be a number; got {value!r}", where=f"key {name!r}") from None
    lo_ok = low is None or (number >= low if low_inclusive else number > low)
    hi_ok = high is None or (number <= high if high_inclusive else number < high)
    if not math.isfinite(number) or not (lo_ok and hi_ok):
        left = "[" if low_inclusive else "("
        right = "]" if high_inclusive else ")"
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        suffix = f" {unit}" if unit else ""
        raise DataError(
            source,
            f"must be in {left}{lo}, {hi}{right}{suffix}; got {value!r}",
            where=f"key {name!r}",
        )
    return number


def check_increasing_time(
    time: Any, *, source: str, where: str = "column 'time'", first_line: int | None = None
) -> None:
    """Raise :class:`DataError` unless ``time`` is finite and strictly increasing.

    Parameters
    ----------
    time : array_like, shape (n,)
        Sample times (s).
    source, where : str
        The file and the column named in the error.
    first_line : int, optional
        File line of ``time[0]``; when given, the error names the offending line.

    Examples
    --------
    >>> check_increasing_time([0.0, 0.001, 0.001], source="f.csv", first_line=2)
    Traceback (most recent call last):
    ...
    pipeline.errors.DataError: f.csv: column 'time', line 4: duplicated time 0.001 s (same as the previous sample)
    """
    values = np.asarray(time, dtype=float)

    def _where(index: int) -> str:
        return (
            f"{where}, line {first_line + index}"
            if first_line is not None
            else f"{where}, sample {index}"
        )

    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise DataError(source, "time is missing or not a number", where=_where(int(bad[0])))
    steps = np.diff(values)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        if steps[i - 1] == 0:
            raise DataError(
                source,
                f"duplicated time {values[i]:g} s (same as the previous sample)",
                where=_where(i),
            )
        raise DataError(
            source,
            f"time goes backwards ({values[i - 1]:g} s then {values[i]:g} s)",
            where=_where(i),
        )


def uniform_sample_rate(
    time: Any,
    *,
    source: str,
    jitter_fraction: float,
    where: str = "column 'time'",
    first_line: int | None = None,
) -> float:
    """The sample rate (Hz) of a uniformly sampled time vector, or :class:`DataError`.

    ``time`` must be strictly increasing (see :func:`check_increasing_time`) and
    every step within ``jitter_fraction`` of a sample interval of the mean step.

    Examples
    --------
    >>> uniform_sample_rate([0.0, 0.001, 0.002, 0.003], source="f.csv", jitter_fraction=0.01)
    1000.0
    """
    values = np.asarray(time, dtype=float)
    if values.size < 2:
        raise DataError(source, f"needs at least two samples, got {values.size}", where=where)
    check_increasing_time(values, source=source, where=where, first_line=first_line)
    step = (values[-1] - values[0]) / (values.size - 1)
    deviation = np.abs(np.diff(values) - step)
    worst = int(np.argmax(deviation))
    if deviation[worst] > jitter_fraction * step:
        line = (
            f", line {first_line + worst + 1}"
            if first_line is not None
            else f", sample {worst + 1}"
        )
        raise DataError(
            source,
            f"time is not uniformly sampled: step {values[worst + 1] - values[worst]:.6g} s where the mean step is {step:.6g} s",
            where=where + line,
        )
    return float(round(1.0 / step, 9))
