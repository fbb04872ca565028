"""Ground-contact events: touch-down and take-off per plate, and support phases.

Touch-down (TD) on a plate is where its vertical force rises above
``force_threshold_n``; take-off (TO) where it falls below
``force_threshold_n - hysteresis_n``. The hysteresis keeps noise around the
threshold from splitting one stance into several. Event times are interpolated
linearly between the two samples that bracket the crossing, so they are not
quantized to the sample period. Support phases (aerial, single, double support;
paper section 2.2, Fig. 1C) follow from all plates' contacts together.

Each force TD is cross-checked against the toe's kinematic contact: the toe-tip
landmark counts as on the ground while its height is within
``toe_contact_height_m`` of its lowest height in the trial (landmarks sit above
the skin-ground contact by an unknown, constant amount, so an absolute ground
height would not do). A difference beyond ``td_tolerance_s`` is reported as a
warning; it usually means a mis-assigned leg, a bad sync offset or a toe
landmark lost near the ground.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Contact:
    """One contact of a foot with a plate (or, for kinematic contacts, the ground).

    Attributes
    ----------
    plate : int
        Plate id (or a leg index for kinematic contacts).
    touchdown_s : float
        Interpolated TD time (s); NaN if already in contact at the first sample.
    takeoff_s : float
        Interpolated TO time (s); NaN if still in contact at the last sample.
    first_index, last_index : int
        First and last sample inside the contact.
    """

    plate: int
    touchdown_s: float
    takeoff_s: float
    first_index: int
    last_index: int

    @property
    def complete(self) -> bool:
        """Both TD and TO were observed."""
        return math.isfinite(self.touchdown_s) and math.isfinite(self.takeoff_s)

    @property
    def duration_s(self) -> float:
        return self.takeoff_s - self.touchdown_s

    def covers(self, time: np.ndarray) -> np.ndarray:
        """Boolean mask of the samples of ``time`` inside the contact (open ends count)."""
        start = -np.inf if math.isnan(self.touchdown_s) else self.touchdown_s
        stop = np.inf if math.isnan(self.takeoff_s) else self.takeoff_s
        return (time >= start) & (time <= stop)


def _crossing_time(time: np.ndarray, values: np.ndarray, i: int, level: float) -> float:
    """Time where ``values`` crosses ``level`` between samples ``i - 1`` and ``i``."""
    v0, v1 = values[i - 1], values[i]
    if v1 == v0:
        return float(time[i])
    fraction = (level - v0) / (v1 - v0)
    return float(time[i - 1] + fraction * (time[i] - time[i - 1]))


def threshold_contacts(
    time: np.ndarray,
    values: np.ndarray,
    *,
    on_level: float,
    off_level: float,
    min_duration_s: float = 0.0,
    plate: int = 0,
) -> list[Contact]:
    """Contacts where ``values`` rises above ``on_level`` until it falls below ``off_level``.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    values : ndarray, shape (n,)
        The signal (e.g. vertical force, N); NaN counts as below both levels.
    on_level, off_level : float
        Rising and falling thresholds (``off_level <= on_level``).
    min_duration_s : float
        Complete contacts shorter than this are dropped (force spikes).
    plate : int
        Label stored in each :class:`Contact`.

    Returns
    -------
    list of Contact, in time order.

    Examples
    --------
    >>> t = np.arange(6) * 0.1
    >>> c = threshold_contacts(t, np.array([0, 0, 2, 2, 0, 0.0]), on_level=1, off_level=1)[0]
    >>> round(c.touchdown_s, 3), round(c.takeoff_s, 3)
    (0.15, 0.35)
    """
    if off_level > on_level:
        raise ValueError("off_level must not exceed on_level")
    time = np.asarray(time, dtype=float)
    values = np.nan_to_num(np.asarray(values, dtype=float), nan=-np.inf)
    contacts = []
    in_contact = bool(values[0] > on_level)
    start_time = math.nan
    start_index = 0
    for i in range(1, values.size):
        if not in_contact and values[i] > on_level:
            in_contact = True
            start_index = i
            start_time = _crossing_time(time, np.nan_to_num(values, neginf=off_level), i, on_level)
        elif in_contact and values[i] < off_level:
            stop_time = _crossing_time(time, np.nan_to_num(values, neginf=off_level), i, off_level)
            contacts.append(Contact(plate, start_time, stop_time, start_index, i - 1))
            in_contact = False
    if in_contact:
        contacts.append(Contact(plate, start_time, math.nan, start_index, values.size - 1))
    return [c for c in contacts if not c.complete or c.duration_s >= min_duration_s]


def plate_contacts(
    time: np.ndarray,
    vertical_force: np.ndarray,
    *,
    force_threshold_n: float,
    hysteresis_n: float,
    min_contact_s: float = 0.0,
    plate: int = 0,
) -> list[Contact]:
    """TD and TO on one plate from its vertical force (paper section 2.1.3).

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    vertical_force : ndarray, shape (n,)
        Vertical ground reaction force Fy (N, lab y up).
    force_threshold_n : float
        TD where the force rises above this (N).
    hysteresis_n : float
        TO where it falls below ``force_threshold_n - hysteresis_n`` (N).
    min_contact_s : float
        Contacts shorter than this are ignored (s).
    plate : int
        Plate id.

    Returns
    -------
    list of Contact
    """
    return threshold_contacts(
        time,
        vertical_force,
        on_level=force_threshold_n,
        off_level=force_threshold_n - hysteresis_n,
        min_duration_s=min_contact_s,
        plate=plate,
    )


def _ramp_zero(time: np.ndarray, force: np.ndarray, indices: np.ndarray) -> float:
    """Zero crossing of the least-squares line through ``force[indices]`` (NaN if flat)."""
    slope, intercept = np.polyfit(time[indices], force[indices], 1)
    return float(-intercept / slope) if slope != 0 else math.nan


def refine_edges(
    time: np.ndarray,
    vertical_force: np.ndarray,
    contact: Contact,
    *,
    ramp_upper_n: float,
    min_points: int = 3,
    max_shift_s: float = 0.005,
) -> Contact:
    """TD and TO where the force ramps extrapolate to zero, not where they cross the threshold.

    A threshold is crossed only after the leg has been loaded by that force, so a
    threshold TD is late and a threshold TO early by about threshold / (dF/dt);
    the leg is then already compressed at the "TD", which shortens l_TD and l_TO
    and raises k (section 2.1.4's k = GRF_mid / Δl). Fitting a line to the
    force ramp between zero and ``ramp_upper_n`` just inside the contact and
    extrapolating it to zero force removes that bias for a spring-like leg, whose
    force rises linearly from zero.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    vertical_force : ndarray, shape (n,)
        Vertical force (N), preferably unfiltered (the low-pass rounds the ramp's foot).
    contact : Contact
        From :func:`plate_contacts`.
    ramp_upper_n : float
        Samples with force up to this value (N) at each end of the contact form the ramp.
    min_points : int
        Fewer ramp samples than this leave that edge at its threshold time.
    max_shift_s : float
        An extrapolated edge further than this from the threshold time (s), or on the
        wrong side of it, is not trusted and the threshold time is kept.

    Returns
    -------
    Contact
        The same contact with refined ``touchdown_s`` and ``takeoff_s``.

    Examples
    --------
    >>> t = np.arange(0, 0.05, 0.001)
    >>> f = np.clip(40.0 * np.minimum(t - 0.0105, 0.0405 - t), 0, None)   # ramps from 0 at 10.5 and 40.5 ms
    >>> c = plate_contacts(t, f, force_threshold_n=0.05, hysteresis_n=0.0)[0]
    >>> r = refine_edges(t, f, c, ramp_upper_n=0.2)
    >>> round(c.touchdown_s * 1e3, 2), round(r.touchdown_s * 1e3, 2), round(r.takeoff_s * 1e3, 2)
    (11.75, 10.5, 40.5)
    """
    time = np.asarray(time, dtype=float)
    force = np.asarray(vertical_force, dtype=float)
    touchdown, takeoff = contact.touchdown_s, contact.takeoff_s
    if math.isfinite(touchdown):
        i = contact.first_index
        ramp = []
        while i <= contact.last_index and np.isfinite(force[i]) and force[i] <= ramp_upper_n:
            ramp.append(i)
            i += 1
        if len(ramp) >= min_points:
            zero = _ramp_zero(time, force, np.array(ramp))
            if math.isfinite(zero) and touchdown - max_shift_s <= zero <= touchdown:
                touchdown = zero
    if math.isfinite(takeoff):
        i = contact.last_index
        ramp = []
        while i >= contact.first_index and np.isfinite(force[i]) and force[i] <= ramp_upper_n:
            ramp.append(i)
            i -= 1
        if len(ramp) >= min_points:
            zero = _ramp_zero(time, force, np.array(ramp[::-1]))
            if math.isfinite(zero) and takeoff <= zero <= takeoff + max_shift_s:
                takeoff = zero
    return Contact(contact.plate, touchdown, takeoff, contact.first_index, contact.last_index)


@dataclass(frozen=True)
class SupportPhase:
    """An interval with a constant number of feet on the ground.

    Attributes
    ----------
    kind : str
        ``"aerial"`` (no contact), ``"single"`` or ``"double"`` support.
    start_s, end_s : float
        Interval (s).
    plates : tuple of int
        Plates in contact during the interval.
    """

    kind: str
    start_s: float
    end_s: float
    plates: tuple[int, ...]

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def support_phases(contacts: list[Contact], *, start_s: float, end_s: float) -> list[SupportPhase]:
    """Aerial, single- and double-support phases between ``start_s`` and ``end_s``.

    Parameters
    ----------
    contacts : list of Contact
        Contacts of all plates (open-ended contacts extend to the interval's ends).
    start_s, end_s : float
        The interval to partition (s).

    Returns
    -------
    list of SupportPhase
        Consecutive, non-overlapping phases covering ``[start_s, end_s]``.

    Examples
    --------
    >>> a = Contact(1, 0.0, 0.6, 0, 6); b = Contact(2, 0.5, 1.0, 5, 10)
    >>> [(p.kind, p.start_s, p.end_s) for p in support_phases([a, b], start_s=0.0, end_s=1.0)]
    [('single', 0.0, 0.5), ('double', 0.5, 0.6), ('single', 0.6, 1.0)]
    """
    cuts = {start_s, end_s}
    for c in contacts:
        for t in (c.touchdown_s, c.takeoff_s):
            if math.isfinite(t) and start_s < t < end_s:
                cuts.add(t)
    edges = sorted(cuts)
    phases: list[SupportPhase] = []
    for a, b in itertools.pairwise(edges):
        middle = np.array([(a + b) / 2.0])
        plates = tuple(sorted(c.plate for c in contacts if c.covers(middle)[0]))
        kind = {0: "aerial", 1: "single"}.get(len(plates), "double")
        if phases and phases[-1].plates == plates:
            phases[-1] = SupportPhase(kind, phases[-1].start_s, b, plates)
        else:
            phases.append(SupportPhase(kind, a, b, plates))
    return phases


def toe_ground_contacts(
    time: np.ndarray,
    toe_height_m: np.ndarray,
    *,
    toe_contact_height_m: float,
    min_contact_s: float = 0.0,
    leg: int = 0,
    ground_height_m: float | None = None,
) -> list[Contact]:
    """Kinematic contacts of one toe: height within ``toe_contact_height_m`` of the ground.

    The ground is ``ground_height_m`` when given — the process uses the toe's median
    height while its plate is loaded, where it certainly stands — else the toe's lowest
    height in the trial. A single noise outlier sets the lowest height, so with that
    fallback a band of ~1 mm can miss most of a stance (the landmark sits above it half
    the time) and split contacts into pieces shorter than ``min_contact_s``.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    toe_height_m : ndarray, shape (n,)
        Vertical position of the toe-tip landmark (m, lab y); NaN where lost.
    toe_contact_height_m : float
        Tolerance above the toe's lowest height that still counts as contact (m).
    min_contact_s : float
        Shorter contacts are ignored (s).
    leg : int
        Label stored as ``Contact.plate``.
    ground_height_m : float, optional
        The toe's height when standing (m, lab y); default its lowest height.

    Returns
    -------
    list of Contact
    """
    height = np.asarray(toe_height_m, dtype=float)
    if not np.any(np.isfinite(height)):
        return []
    ground = (
        np.nanmin(height)
        if ground_height_m is None or not math.isfinite(ground_height_m)
        else ground_height_m
    )
    level = ground + toe_contact_height_m
    # A contact is where the (negated) height rises above -level.
    return threshold_contacts(
        time, -height, on_level=-level, off_level=-level, min_duration_s=min_contact_s, plate=leg
    )


@dataclass(frozen=True)
class TouchdownCheck:
    """A force TD compared with the toe's kinematic TD.

    Attributes
    ----------
    plate : int
        Plate id.
    force_touchdown_s, kinematic_touchdown_s : float
        The two estimates (s); the kinematic one is NaN if no toe contact was found.
    difference_s : float
        ``kinematic - force`` (s).
    within_tolerance : bool
        ``|difference_s| <= tolerance``.
    """

    plate: int
    force_touchdown_s: float
    kinematic_touchdown_s: float
    difference_s: float
    within_tolerance: bool

    def warning(self) -> str | None:
        """A one-line warning when the two disagree, else None."""
        if self.within_tolerance:
            return None
        if math.isnan(self.kinematic_touchdown_s):
            return f"plate {self.plate}: no kinematic toe contact near the force touch-down"
        return (
            f"plate {self.plate}: kinematic toe touch-down differs from the force touch-down "
            f"by {1000 * self.difference_s:+.1f} ms"
        )


def check_touchdown(
    contact: Contact,
    time: np.ndarray,
    toe_height_m: np.ndarray,
    *,
    toe_contact_height_m: float,
    td_tolerance_s: float,
    ground_height_m: float | None = None,
) -> TouchdownCheck:
    """Compare a plate's force TD with the kinematic TD of the toe standing on it.

    The kinematic TD is the start of the toe's ground contact (see
    :func:`toe_ground_contacts`) closest to the force TD.
    """
    toe_contacts = toe_ground_contacts(
        time,
        toe_height_m,
        toe_contact_height_m=toe_contact_height_m,
        ground_height_m=ground_height_m,
    )
    starts = np.array([c.touchdown_s for c in toe_contacts if math.isfinite(c.touchdown_s)])
    if starts.size == 0 or not math.isfinite(contact.touchdown_s):
        kinematic = math.nan
    else:
        kinematic = float(starts[np.argmin(np.abs(starts - contact.touchdown_s))])
    difference = kinematic - contact.touchdown_s
    ok = bool(math.isfinite(difference) and abs(difference) <= td_tolerance_s)
    return TouchdownCheck(contact.plate, contact.touchdown_s, kinematic, difference, ok)


def contact_count(time: np.ndarray, contacts: list[Contact]) -> np.ndarray:
    """Number of contacts covering each sample, shape (n,) int."""
    time = np.asarray(time, dtype=float)
    count = np.zeros(time.size, dtype=int)
    for c in contacts:
        count += c.covers(time)
    return count
