"""Zero-lag low-pass filtering of forces and landmark trajectories.

A Butterworth low-pass applied forwards and backwards (``scipy.signal.sosfiltfilt``)
has no phase lag, but the double pass squares the magnitude response, so a
single-pass design at the requested cutoff would attenuate the requested
frequency by 6 dB, not 3 dB. The design cutoff is therefore corrected (Winter
2009, *Biomechanics and Motor Control of Human Movement*, section 3.4.4.3) so
that the *effective* -3 dB cutoff of the double pass equals the requested one.
The correction is applied in the bilinear transform's warped frequency, where it
is exact for a digital Butterworth filter::

    C = (2 ** (1 / n_passes) - 1) ** (1 / (2 * order))
    tan(pi * f_design / fs) = tan(pi * f_requested / fs) / C

The effective filter has order ``2 * order`` (the passes multiply).

NaN gaps (a landmark out of view, a CoP below its force threshold) are not
interpolated: each gap-free segment is filtered on its own. A segment too short
for the filter's edge padding is left unfiltered and reported.

Winter's residual analysis (:func:`residual_analysis`) proposes a cutoff from
the data. The paper does not state its cutoffs (section 2.1.2-2.1.3); they are
settings (``[filter]``) and are written into every output.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import signal

from pipeline.timeseries import TimeSeries
from pipeline.validation import check_range

N_PASSES = 2


@dataclass(frozen=True)
class FilterDesign:
    """A Butterworth low-pass designed for a forward-backward pass.

    Attributes
    ----------
    cutoff_hz : float
        The requested effective -3 dB cutoff of the double pass (Hz).
    design_cutoff_hz : float
        The single-pass design cutoff after Winter's correction (Hz).
    order : int
        Order of the single-pass design.
    effective_order : int
        Order of the double pass (``2 * order``).
    sample_rate_hz : float
        Sample rate the filter is designed for (Hz).
    sos : ndarray, shape (n_sections, 6)
        Second-order sections of the single-pass design.
    """

    cutoff_hz: float
    design_cutoff_hz: float
    order: int
    effective_order: int
    sample_rate_hz: float
    sos: np.ndarray = field(repr=False)

    @property
    def padlen(self) -> int:
        """Edge padding (samples) ``sosfiltfilt`` uses; shorter segments are not filtered."""
        sos = self.sos
        n_zeros = min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
        return 3 * (2 * len(sos) + 1 - n_zeros)

    def as_info(self) -> dict:
        """Plain-dict record for ``info["filter"]`` and the output tables."""
        record = asdict(self)
        record.pop("sos")
        record["method"] = "butterworth low-pass, sosfiltfilt (zero lag), Winter-corrected cutoff"
        record["n_passes"] = N_PASSES
        return record


def winter_correction(order: int, *, n_passes: int = N_PASSES) -> float:
    """Winter's cutoff correction factor ``C = (2**(1/n_passes) - 1)**(1/(2*order))``.

    Examples
    --------
    >>> round(winter_correction(2), 3)
    0.802
    """
    return (2.0 ** (1.0 / n_passes) - 1.0) ** (1.0 / (2.0 * order))


@functools.lru_cache(maxsize=512)
def design_lowpass(cutoff_hz: float, sample_rate_hz: float, *, order: int) -> FilterDesign:
    """Design a Butterworth low-pass whose double pass has its -3 dB point at ``cutoff_hz``.

    Parameters
    ----------
    cutoff_hz : float
        Requested effective cutoff of the forward-backward filter (Hz).
    sample_rate_hz : float
        Sample rate (Hz).
    order : int
        Single-pass Butterworth order (the double pass has ``2 * order``).

    Returns
    -------
    FilterDesign

    Raises
    ------
    DataError
        If the corrected design cutoff is not below the Nyquist frequency.

    Examples
    --------
    >>> d = design_lowpass(30.0, 1000.0, order=4)
    >>> d.effective_order, round(d.design_cutoff_hz, 2)
    (8, 33.47)
    """
    order = int(order)
    check_range(order, name="order", low=1, high=10)
    check_range(sample_rate_hz, name="sample_rate_hz", low=0, low_inclusive=False, unit="Hz")
    nyquist = sample_rate_hz / 2.0
    check_range(
        cutoff_hz,
        name="cutoff_hz",
        low=0,
        high=nyquist,
        low_inclusive=False,
        high_inclusive=False,
        unit="Hz",
    )
    warped = math.tan(math.pi * cutoff_hz / sample_rate_hz) / winter_correction(order)
    design_cutoff = math.atan(warped) * sample_rate_hz / math.pi
    # atan keeps it below Nyquist, but a cutoff very close to Nyquist leaves no
    # usable transition; refuse rather than design a degenerate filter.
    check_range(
        design_cutoff,
        name="design cutoff (corrected cutoff_hz)",
        low=0,
        high=0.99 * nyquist,
        unit="Hz",
    )
    sos = signal.butter(order, design_cutoff, btype="low", fs=sample_rate_hz, output="sos")
    return FilterDesign(
        cutoff_hz=float(cutoff_hz),
        design_cutoff_hz=float(design_cutoff),
        order=order,
        effective_order=N_PASSES * order,
        sample_rate_hz=float(sample_rate_hz),
        sos=sos,
    )


def effective_gain(design: FilterDesign, frequency_hz: np.ndarray) -> np.ndarray:
    """Magnitude response of the forward-backward pass, ``|H(f)|**2`` (dimensionless)."""
    _, response = signal.sosfreqz(
        design.sos, worN=np.atleast_1d(frequency_hz), fs=design.sample_rate_hz
    )
    return np.abs(response) ** N_PASSES


def _finite_segments(valid: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index pairs of the runs of True in a boolean vector."""
    padded = np.concatenate([[False], valid, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[0::2].tolist(), edges[1::2].tolist()))


def lowpass(values: np.ndarray, design: FilterDesign) -> tuple[np.ndarray, int]:
    """Zero-lag filter each gap-free segment of each column separately.

    Parameters
    ----------
    values : ndarray, shape (n,) or (n, ...)
        Samples (any unit); NaN marks gaps.
    design : FilterDesign
        From :func:`design_lowpass`.

    Returns
    -------
    filtered : ndarray, same shape as ``values``
        NaN where ``values`` is NaN; segments shorter than ``design.padlen + 1``
        samples are returned unfiltered.
    n_unfiltered_samples : int
        Finite samples left unfiltered because their segment was too short.
    """
    values = np.asarray(values, dtype=float)
    flat = values.reshape(values.shape[0], -1)
    out = np.array(flat, copy=True)
    unfiltered = 0
    finite = np.isfinite(flat)
    # Columns with the same gaps are filtered together: one sosfiltfilt call per segment
    # of the group, column by column the same arithmetic as one call per column.
    groups: dict[bytes, list[int]] = {}
    for column in range(flat.shape[1]):
        groups.setdefault(np.packbits(finite[:, column]).tobytes(), []).append(column)
    for columns in groups.values():
        for start, stop in _finite_segments(finite[:, columns[0]]):
            if stop - start <= design.padlen:
                unfiltered += (stop - start) * len(columns)
                continue
            out[start:stop, columns] = signal.sosfiltfilt(
                design.sos, flat[start:stop, columns], axis=0
            )
    return out.reshape(values.shape), unfiltered


def filter_timeseries(
    series: TimeSeries,
    *,
    cutoff_hz: float,
    order: int,
    channels: list[str] | None = None,
    label: str = "signals",
) -> TimeSeries:
    """Low-pass the named channels of ``series`` (all float channels by default).

    Parameters
    ----------
    series : TimeSeries
        Uniformly sampled channels.
    cutoff_hz : float
        Effective -3 dB cutoff of the double pass (Hz).
    order : int
        Single-pass Butterworth order.
    channels : list of str, optional
        Channels to filter; others (flags, residuals) are copied unchanged.
    label : str
        Key under ``info["filter"]`` for this record (e.g. ``"force"``).

    Returns
    -------
    TimeSeries
        A copy with filtered channels; ``info["filter"][label]`` holds the design
        (cutoff, design cutoff, order, effective order) and, per channel, the number
        of samples left unfiltered in too-short segments.
    """
    design = design_lowpass(cutoff_hz, series.sample_rate_hz, order=order)
    if channels is None:
        channels = [name for name, v in series.data.items() if np.issubdtype(v.dtype, np.floating)]
    new_data = {}
    unfiltered = {}
    for name in channels:
        new_data[name], unfiltered[name] = lowpass(series[name], design)
    result = series.with_data(new_data)
    record = design.as_info()
    record["channels"] = list(channels)
    record["unfiltered_samples"] = {k: v for k, v in unfiltered.items() if v}
    filters = dict(result.info.get("filter", {}))
    filters[label] = record
    result.info["filter"] = filters
    return result


@dataclass(frozen=True)
class ResidualAnalysis:
    """Winter's residual analysis of one signal.

    Attributes
    ----------
    cutoffs_hz : ndarray, shape (m,)
        Trial cutoffs (Hz).
    residual : ndarray, shape (m,)
        RMS difference between raw and filtered signal at each cutoff (signal unit).
    noise_rms : float
        Intercept at 0 Hz of the line fitted to the high-cutoff (noise-only) part.
    proposed_cutoff_hz : float
        The lowest cutoff whose residual falls to ``noise_rms`` (linear interpolation).
    """

    cutoffs_hz: np.ndarray
    residual: np.ndarray
    noise_rms: float
    proposed_cutoff_hz: float


def residual_analysis(
    values: np.ndarray,
    sample_rate_hz: float,
    *,
    order: int,
    cutoffs_hz: np.ndarray | None = None,
    tail_fraction: float = 0.5,
) -> ResidualAnalysis:
    """Propose a cutoff by Winter's residual analysis (Winter 2009, section 3.4.4.3).

    The residual ``R(fc) = sqrt(mean((x - x_fc)**2))`` falls with the cutoff
    while signal is removed and then declines linearly once only noise is. A line
    fitted to the upper ``tail_fraction`` of the cutoffs extrapolates to the
    noise RMS at 0 Hz; the proposed cutoff is where ``R`` meets that level.

    Parameters
    ----------
    values : ndarray, shape (n,)
        One gap-free signal.
    sample_rate_hz : float
        Sample rate (Hz).
    order : int
        Single-pass Butterworth order (as for :func:`design_lowpass`).
    cutoffs_hz : ndarray, optional
        Trial cutoffs; default 1 Hz steps from 1 Hz to 40 % of the sample rate.
    tail_fraction : float
        Fraction of the highest trial cutoffs treated as noise-only.

    Returns
    -------
    ResidualAnalysis
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or not np.all(np.isfinite(values)):
        raise ValueError("residual analysis needs one gap-free signal")
    if cutoffs_hz is None:
        cutoffs_hz = np.arange(1.0, 0.4 * sample_rate_hz, 1.0)
    cutoffs_hz = np.asarray(cutoffs_hz, dtype=float)
    residual = np.empty(cutoffs_hz.size)
    for i, cutoff in enumerate(cutoffs_hz):
        filtered, _ = lowpass(values, design_lowpass(cutoff, sample_rate_hz, order=order))
        residual[i] = np.sqrt(np.mean((values - filtered) ** 2))
    tail = cutoffs_hz >= cutoffs_hz.min() + (1.0 - tail_fraction) * np.ptp(cutoffs_hz)
    _slope, intercept = np.polyfit(cutoffs_hz[tail], residual[tail], 1)
    noise_rms = float(intercept)
    below = np.flatnonzero(residual <= noise_rms)
    if below.size == 0:
        proposed = float(cutoffs_hz[-1])
    elif below[0] == 0:
        proposed = float(cutoffs_hz[0])
    else:
        i = below[0]
        r0, r1 = residual[i - 1], residual[i]
        f0, f1 = cutoffs_hz[i - 1], cutoffs_hz[i]
        proposed = float(f0 + (r0 - noise_rms) / (r0 - r1) * (f1 - f0))
    return ResidualAnalysis(cutoffs_hz, residual, noise_rms, proposed)


def propose_cutoff(
    values: np.ndarray,
    sample_rate_hz: float,
    *,
    order: int,
    tail_fraction: float = 0.5,
    max_cutoff_hz: float = 100.0,
) -> float:
    """Winter's proposed cutoff (Hz) for a signal that may hold NaN gaps; NaN if not computable.

    The residual analysis runs on the longest gap-free segment, over 1 Hz steps
    from 1 Hz to ``min(max_cutoff_hz, 0.4 * sample_rate_hz)``. A segment shorter
    than four times the filter's edge padding at the lowest cutoff, or a constant
    one, gives NaN.

    Examples
    --------
    >>> t = np.arange(2000) / 1000.0
    >>> x = np.sin(2 * np.pi * 3 * t) + np.random.default_rng(0).normal(0, 0.02, t.size)
    >>> 3.0 < propose_cutoff(x, 1000.0, order=2) < 40.0
    True
    """
    values = np.asarray(values, dtype=float)
    segments = _finite_segments(np.isfinite(values))
    if not segments:
        return math.nan
    start, stop = max(segments, key=lambda s: s[1] - s[0])
    segment = values[start:stop]
    top = min(max_cutoff_hz, 0.4 * sample_rate_hz)
    if top < 3.0 or np.ptp(segment) == 0:
        return math.nan
    if segment.size <= 4 * design_lowpass(1.0, sample_rate_hz, order=order).padlen:
        return math.nan
    cutoffs = np.arange(1.0, top + 0.5, 1.0)
    return residual_analysis(
        segment, sample_rate_hz, order=order, cutoffs_hz=cutoffs, tail_fraction=tail_fraction
    ).proposed_cutoff_hz
