"""The paper's four trial-acceptance criteria (section 2.1), each with value and threshold.

A trial is disregarded for steady grounded running if

1. ``cop_outside_plate``: the CoP of any leg leaves its plate's area; value: the
   largest distance (m) of a valid CoP beyond its plate's edge (0 inside);
   threshold ``criteria.cop_margin_m``;
2. ``speed_difference``: the mean horizontal CoM speed over the two plates'
   stances differs by more than 5 %; value ``|v1 - v2| / ((v1 + v2) / 2)``;
   threshold ``criteria.max_speed_difference``;
3. ``aerial_phase``: there is a phase without ground contact between the first
   plate's TD and the last plate's TO; value: its total duration (s); threshold
   ``criteria.max_aerial_s``;
4. ``phase_shift``: the Ep-Ek phase shift exceeds 45° (non-bouncing mechanics);
   value in degrees; threshold ``criteria.max_phase_shift_deg``.

A criterion whose value is NaN (not computable, e.g. plate geometry unknown)
counts as not passed, so a trial is accepted only on evidence. A rejected trial
is still processed and written, with ``accepted = False`` and its reasons.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.method.events import SupportPhase


@dataclass(frozen=True)
class Criterion:
    """One acceptance criterion: passed when ``value <= threshold``."""

    name: str
    value: float
    threshold: float
    unit: str

    @property
    def passed(self) -> bool:
        return bool(math.isfinite(self.value) and self.value <= self.threshold)

    def reason(self) -> str:
        if math.isnan(self.value):
            return f"{self.name}: not computable"
        return (
            f"{self.name}: {self.value:.4g} {self.unit} > {self.threshold:g} {self.unit}".replace(
                "  ", " "
            )
        )


def cop_outside_distance(
    cop: np.ndarray,
    *,
    origin_m: np.ndarray,
    size_m: tuple[float, float],
    rotation: np.ndarray | None = None,
) -> float:
    """Largest distance (m) of a valid CoP beyond the plate's rectangle (0 if all inside).

    Parameters
    ----------
    cop : ndarray, shape (n, 3)
        CoP in the lab frame (m); NaN rows (invalid CoP) are ignored.
    origin_m : ndarray, shape (3,)
        Lab position of the plate surface centre (m).
    size_m : (float, float)
        Plate length along its x axis and width along its z axis (m).
    rotation : ndarray, shape (3, 3), optional
        Plate axes to lab axes; the rectangle's edges follow the plate's x and z.

    Examples
    --------
    >>> cop = np.array([[0.05, 0.0, 0.0], [np.nan] * 3])
    >>> round(cop_outside_distance(cop, origin_m=np.zeros(3), size_m=(0.09, 0.08)), 3)
    0.005
    """
    cop = np.asarray(cop, dtype=float)
    cop = cop[np.all(np.isfinite(cop), axis=1)]
    if cop.size == 0:
        return 0.0
    local = cop - np.asarray(origin_m, dtype=float)
    if rotation is not None:
        local = local @ np.asarray(rotation, dtype=float)  # lab -> plate axes (R orthonormal)
    beyond_x = np.abs(local[:, 0]) - size_m[0] / 2.0
    beyond_z = np.abs(local[:, 2]) - size_m[1] / 2.0
    return float(max(0.0, np.max(np.maximum(beyond_x, beyond_z))))


def speed_difference(speed_a_m_s: float, speed_b_m_s: float) -> float:
    """``|v1 - v2| / mean(v1, v2)`` (dimensionless).

    Examples
    --------
    >>> round(speed_difference(1.0, 1.1), 4)
    0.0952
    """
    mean = 0.5 * (speed_a_m_s + speed_b_m_s)
    if mean == 0:
        return math.nan
    return abs(speed_a_m_s - speed_b_m_s) / abs(mean)


def aerial_duration(phases: list[SupportPhase]) -> float:
    """Total duration (s) of the aerial phases in ``phases``."""
    return float(sum(p.duration_s for p in phases if p.kind == "aerial"))


def evaluate_criteria(
    *,
    cop_outside_m: float,
    speed_difference_value: float,
    aerial_s: float,
    phase_shift_value_deg: float,
    cop_margin_m: float,
    max_speed_difference: float,
    max_aerial_s: float,
    max_phase_shift_deg: float,
) -> list[Criterion]:
    """The four criteria of section 2.1 with their values and thresholds.

    Examples
    --------
    >>> cs = evaluate_criteria(cop_outside_m=0.0, speed_difference_value=0.02, aerial_s=0.01,
    ...     phase_shift_value_deg=10.0, cop_margin_m=0.0, max_speed_difference=0.05,
    ...     max_aerial_s=0.0, max_phase_shift_deg=45.0)
    >>> [c.name for c in cs if not c.passed]
    ['aerial_phase']
    """
    return [
        Criterion("cop_outside_plate", float(cop_outside_m), float(cop_margin_m), "m"),
        Criterion(
            "speed_difference", float(speed_difference_value), float(max_speed_difference), ""
        ),
        Criterion("aerial_phase", float(aerial_s), float(max_aerial_s), "s"),
        Criterion("phase_shift", float(phase_shift_value_deg), float(max_phase_shift_deg), "deg"),
    ]


def reject_reasons(criteria: list[Criterion]) -> list[str]:
    """One reason per failed criterion (empty if the trial is accepted)."""
    return [c.reason() for c in criteria if not c.passed]
