"""Shared validators whose errors name the parameter, what was allowed and what came.

Used by readers, stages and the CLI alike so that every message reads the same.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

from pipeline.errors import DataError


def check_option(value: Any, allowed: Collection[Any], *, name: str, source: str = "argument") -> Any:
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
            source, f"must be in {left}{lo}, {hi}{right}{suffix}; got {value!r}", where=f"key {name!r}"
        )
    return number
