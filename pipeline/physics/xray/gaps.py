"""Landmark gaps: fill short ones by cubic spline and flag them; report the longer ones.

A gap is a run of consecutive frames where a landmark is missing (NaN). Interior gaps of at most
``max_gap_frames`` frames (settings ``kinematics.max_gap_frames``) are filled by a cubic spline
(``scipy.interpolate.CubicSpline``, not-a-knot) through the landmark's valid samples within
``window_frames`` (settings ``kinematics.gap_spline_window_frames``; or three gap lengths) on either side of the gap, and the filled frames
are flagged. Longer gaps, and gaps at the start or end of the trial (which a spline
could only extrapolate), stay NaN and are reported.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class GapReport:
    """Gaps of one landmark, as frame-number ranges ``[first, last]`` (inclusive).

    Attributes
    ----------
    filled : list of [int, int]
        Interior gaps filled by the spline.
    unfilled : list of [int, int]
        Interior gaps longer than ``max_gap_frames`` (left NaN).
    edges : list of [int, int]
        Gaps touching the first or last frame (left NaN).
    too_few_samples : bool
        True if fewer than 4 valid samples made any spline impossible (nothing filled).
    """

    filled: list[list[int]] = field(default_factory=list)
    unfilled: list[list[int]] = field(default_factory=list)
    edges: list[list[int]] = field(default_factory=list)
    too_few_samples: bool = False

    def as_dict(self) -> dict:
        return {
            "filled": self.filled,
            "unfilled": self.unfilled,
            "edges": self.edges,
            "too_few_samples": self.too_few_samples,
        }


def find_gaps(missing: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True in a boolean vector as ``(start, stop)`` index pairs (stop exclusive).

    Examples
    --------
    >>> find_gaps(np.array([False, True, True, False, True]))
    [(1, 3), (4, 5)]
    """
    missing = np.asarray(missing, dtype=bool)
    padded = np.concatenate([[False], missing, [False]])
    change = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(change[::2], change[1::2])]


def fill_gaps(
    values: np.ndarray,
    *,
    max_gap_frames: int,
    window_frames: int = 30,
    frames: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, GapReport]:
    """Fill interior gaps of at most ``max_gap_frames`` samples by cubic spline.

    Parameters
    ----------
    values : array_like, shape (n,) or (n, k)
        One landmark's samples (e.g. its (n, 3) coordinates); a sample is missing if any component is NaN.
    max_gap_frames : int
        Longest gap filled (frames); 0 fills nothing.
    window_frames : int
        The spline of a gap runs through the valid samples within this many frames (or three gap
        lengths, if more) on either side.
    frames : array_like of int, shape (n,), optional
        Frame numbers for the report (default 1..n).

    Returns
    -------
    filled : ndarray, same shape as ``values``
    was_filled : ndarray of bool, shape (n,)
        True at the samples the spline supplied.
    report : GapReport

    Examples
    --------
    A cubic is reproduced exactly:

    >>> t = np.arange(10.0)
    >>> x = t**3 - 2 * t
    >>> x[4:6] = np.nan
    >>> out, flag, report = fill_gaps(x, max_gap_frames=3)
    >>> bool(np.allclose(out, t**3 - 2 * t)), flag.nonzero()[0].tolist(), report.filled
    (True, [4, 5], [[5, 6]])
    """
    # SciPy submodules load only when this is called
    from scipy.interpolate import CubicSpline

    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    frames = np.arange(1, n + 1) if frames is None else np.asarray(frames)
    matrix = values.reshape(n, -1)
    missing = ~np.isfinite(matrix).all(axis=1)
    report = GapReport()
    was_filled = np.zeros(n, dtype=bool)
    out = matrix.copy()
    to_fill = []
    for start, stop in find_gaps(missing):
        span = [int(frames[start]), int(frames[stop - 1])]
        if start == 0 or stop == n:
            report.edges.append(span)
        elif stop - start <= max_gap_frames:
            to_fill.append((start, stop, span))
        else:
            report.unfilled.append(span)
    valid = np.flatnonzero(~missing)
    if to_fill and valid.size < 4:
        report.too_few_samples = True
        report.unfilled.extend(span for _, _, span in to_fill)
        to_fill = []
    for start, stop, span in to_fill:
        # The spline runs through the valid samples near the gap: those within window_frames (or three
        # gap lengths) of it. A not-a-knot cubic spline is local enough that farther samples do not
        # change the filled values measurably, and the cost no longer grows with the trial's length.
        reach = max(window_frames, 3 * (stop - start))
        near = valid[(valid >= start - reach) & (valid < stop + reach)]
        if near.size < 4:
            near = valid
        index = np.arange(start, stop)
        out[index] = CubicSpline(near.astype(float), matrix[near], axis=0)(index.astype(float))
        was_filled[index] = True
        report.filled.append(span)
    report.unfilled.sort()
    return out.reshape(values.shape), was_filled, report
