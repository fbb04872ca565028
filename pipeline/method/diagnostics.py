"""Self-consistency diagnostics: how far a stance departs from the template's assumptions.

The spring-mass template (Andrada et al. 2013, sections 2.1.4 and 2.2) assumes that the
ground reaction force acts along the virtual leg (foot point → CoM), that the leg is a
linear spring (the force–length curve is one straight line, loaded and unloaded alike,
so it closes), and that the kinematic CoM and the force-integrated CoM are one point.
A wrong trial description shows as a departure from these: a misplaced segment CoM
tilts the virtual leg away from the force and moves the point the lines of action
meet; a wrong mass or bias bends the fused CoM away from the kinematic one. Each
function here measures one departure over a stance's samples; :func:`exceeded` compares
the measures with thresholds (the settings' ``[diagnostics]``). A real bird departs
from the template too (its GRF lines may meet above the CoM, a virtual pivot), so a
measure beyond its threshold is a warning, not a rejection.

Every function takes plain arrays in the lab frame (x forward, y up; m, N) and works in
the sagittal (x, y) plane, the template's plane.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from pipeline.method import events as events_stage


def _sagittal(values: np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype=float)[..., :2]


def grf_leg_angle_deg(grf: np.ndarray, com: np.ndarray, foot: np.ndarray) -> np.ndarray:
    """Signed angle from the virtual leg (foot → CoM) to the GRF, per sample, in degrees.

    Parameters
    ----------
    grf : ndarray, shape (n, 2) or (n, 3)
        Ground reaction force of the stance leg (N), lab frame.
    com, foot : ndarray, shape (n, 2) or (n, 3)
        CoM and the leg's foot point (m).

    Returns
    -------
    ndarray, shape (n,)
        Positive when the force is rotated counter-clockwise (in the x–y plane) from the
        leg, in (−180°, 180°]; 0 for a force along the leg as the template assumes.

    Examples
    --------
    >>> grf = np.array([[0.0, 1.0], [1.0, 1.0]])
    >>> com = np.array([[0.0, 0.1], [0.0, 0.1]])
    >>> foot = np.zeros((2, 2))
    >>> grf_leg_angle_deg(grf, com, foot).round(6)
    array([  0., -45.])
    """
    force = _sagittal(grf)
    leg = _sagittal(com) - _sagittal(foot)
    cross = leg[:, 0] * force[:, 1] - leg[:, 1] * force[:, 0]
    dot = np.sum(leg * force, axis=1)
    return np.degrees(np.arctan2(cross, dot))


@dataclass(frozen=True)
class GrfLegAngle:
    """The GRF–virtual-leg angle over single support: its RMS and its value at midstance (°)."""

    rms_deg: float
    midstance_deg: float


def grf_leg_angle_summary(
    time: np.ndarray,
    angle_deg: np.ndarray,
    single_support: np.ndarray,
    *,
    midstance_s: float,
) -> GrfLegAngle:
    """RMS of the angle over the single-support samples and its value at ``midstance_s``.

    The value at midstance is interpolated linearly in time; NaN when midstance lies
    outside the samples or single support is empty.
    """
    mask = np.asarray(single_support, dtype=bool) & np.isfinite(angle_deg)
    if not mask.any():
        return GrfLegAngle(float("nan"), float("nan"))
    rms = float(np.sqrt(np.mean(angle_deg[mask] ** 2)))
    t = np.asarray(time, dtype=float)[mask]
    if not np.isfinite(midstance_s) or midstance_s < t[0] or midstance_s > t[-1]:
        return GrfLegAngle(rms, float("nan"))
    return GrfLegAngle(rms, float(np.interp(midstance_s, t, angle_deg[mask])))


@dataclass(frozen=True)
class ForcePointOffset:
    """Where the GRF lines of action meet, relative to the kinematic CoM, in the trunk's frame (m).

    ``along_m`` is positive towards the head along the trunk axis, ``across_m``
    positive above it (the axis rotated by +90° in the x–y plane, upwards for a bird
    running towards +x). ``rms_distance_m`` is the lines' weighted RMS distance from
    the point: small when they really meet in one point.
    """

    along_m: float
    across_m: float
    rms_distance_m: float


def grf_meeting_point(
    grf: np.ndarray,
    cop: np.ndarray,
    com: np.ndarray,
    trunk_axis: np.ndarray,
    mask: np.ndarray,
) -> ForcePointOffset:
    """The point the GRF lines of action point to, in a CoM-centred, trunk-aligned frame.

    Each sample's line passes through the CoP along the GRF. In the frame that moves
    with the kinematic CoM and turns with the trunk, the point minimizing the
    force-weighted sum of squared distances to all lines has the closed form
    ``q = (Σ wᵢ Pᵢ)⁻¹ Σ wᵢ Pᵢ cᵢ`` with ``Pᵢ = I − uᵢuᵢᵀ`` (uᵢ the unit force, cᵢ the CoP,
    wᵢ = |Fᵢ|, so the low, noisy forces near TD and TO count little). In the template
    it is the CoM (q = 0); a virtual pivot point above the CoM gives ``across_m > 0``
    (Maus et al. 2010).

    Parameters
    ----------
    grf, cop, com : ndarray, shape (n, 2) or (n, 3)
        Force (N), its point of application and the kinematic CoM (m), lab frame.
    trunk_axis : ndarray, shape (n, 2) or (n, 3)
        Direction of the trunk (tail → head), any length.
    mask : ndarray of bool, shape (n,)
        The samples to use (single support of one leg; finite CoP).

    Returns
    -------
    ForcePointOffset
        NaN when fewer than two usable samples or the lines are parallel.
    """
    force = _sagittal(grf)
    axis = _sagittal(trunk_axis)
    axis_norm = np.linalg.norm(axis, axis=1)
    weight = np.linalg.norm(force, axis=1)
    rel = _sagittal(cop) - _sagittal(com)
    use = (
        np.asarray(mask, dtype=bool)
        & np.all(np.isfinite(rel), axis=1)
        & np.all(np.isfinite(force), axis=1)
        & (axis_norm > 0)
        & (weight > 0)
    )
    nan = float("nan")
    if use.sum() < 2:
        return ForcePointOffset(nan, nan, nan)
    e_along = axis[use] / axis_norm[use, None]
    e_across = np.column_stack([-e_along[:, 1], e_along[:, 0]])
    w = weight[use]

    def to_trunk(v: np.ndarray) -> np.ndarray:
        return np.column_stack([np.sum(v * e_along, 1), np.sum(v * e_across, 1)])

    c = to_trunk(rel[use])
    u = to_trunk(force[use]) / w[:, None]
    projector = np.eye(2)[None, :, :] - u[:, :, None] * u[:, None, :]
    a = np.einsum("i,ijk->jk", w, projector)
    b = np.einsum("i,ijk,ik->j", w, projector, c)
    if np.linalg.cond(a) > 1e12:
        return ForcePointOffset(nan, nan, nan)
    q = np.linalg.solve(a, b)
    distances = np.einsum("ijk,ik->ij", projector, q[None, :] - c)
    rms = float(np.sqrt(np.sum(w * np.sum(distances**2, 1)) / np.sum(w)))
    return ForcePointOffset(float(q[0]), float(q[1]), rms)


@dataclass(frozen=True)
class ForceLengthLoop:
    """The force–length curve of one stance against a linear spring.

    Attributes
    ----------
    length_change : float
        |l_TD − l_TO| / l0: an open loop (the template's leg returns to its length).
    spring_k_n_m, spring_rest_length_m : float
        Least-squares line ``F = k (l_rest − l)`` through the stance's samples.
    spring_residual : float
        RMS residual of that line relative to the peak force (0 for a linear spring).
    """

    length_change: float
    spring_k_n_m: float
    spring_rest_length_m: float
    spring_residual: float


def force_length_loop(length_m: np.ndarray, force_n: np.ndarray) -> ForceLengthLoop:
    """Loop closure and the linear-spring fit of a stance's leg force against leg length.

    Parameters
    ----------
    length_m : ndarray, shape (n,)
        Virtual-leg length over the stance, TD first and TO last (m).
    force_n : ndarray, shape (n,)
        Leg force over the same samples (N): the GRF's magnitude or its component along
        the leg.

    Returns
    -------
    ForceLengthLoop
        NaN where fewer than three finite samples or the length does not vary.

    Examples
    --------
    >>> l = 0.1 - 0.01 * np.sin(np.linspace(0, np.pi, 50))
    >>> loop = force_length_loop(l, 500.0 * (0.1 - l))
    >>> round(loop.spring_k_n_m, 6), round(loop.spring_residual, 12), round(loop.length_change, 12)
    (500.0, 0.0, 0.0)
    """
    length = np.asarray(length_m, dtype=float)
    force = np.asarray(force_n, dtype=float)
    ok = np.isfinite(length) & np.isfinite(force)
    nan = float("nan")
    if ok.sum() < 3 or np.ptp(length[ok]) == 0:
        return ForceLengthLoop(nan, nan, nan, nan)
    l_ok, f_ok = length[ok], force[ok]
    l0 = 0.5 * (l_ok[0] + l_ok[-1])
    change = abs(l_ok[0] - l_ok[-1]) / l0
    slope, intercept = np.polyfit(l_ok, f_ok, 1)
    residual = f_ok - (slope * l_ok + intercept)
    peak = np.max(np.abs(f_ok))
    k = -slope
    rest = intercept / k if k != 0 else nan
    return ForceLengthLoop(
        float(change), float(k), float(rest), float(np.sqrt(np.mean(residual**2)) / peak)
    )


def com_residual(fused: np.ndarray, kinematic: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """RMS and largest 3-D distance between the fused and the kinematic CoM over ``mask`` (m)."""
    diff = np.asarray(fused, dtype=float) - np.asarray(kinematic, dtype=float)
    distance = np.linalg.norm(diff, axis=1)
    use = np.asarray(mask, dtype=bool) & np.isfinite(distance)
    if not use.any():
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(distance[use] ** 2))), float(np.max(distance[use]))


def exceeded(values: Mapping[str, float], thresholds: Mapping[str, float]) -> list[str]:
    """The warnings for the measures beyond their thresholds, as ``"name = value > threshold"``.

    A measure is compared by its absolute value with the threshold of the same name
    (``values`` without a threshold, and NaN values, are not judged).

    Examples
    --------
    >>> exceeded({"grf_leg_angle_rms_deg": 12.0, "loop_length_change": 0.01},
    ...          {"grf_leg_angle_rms_deg": 8.0, "loop_length_change": 0.03})
    ['grf_leg_angle_rms_deg = 12 > 8']
    """
    warnings = []
    for name, value in values.items():
        limit = thresholds.get(name)
        if limit is None or not np.isfinite(value):
            continue
        if abs(value) > limit:
            warnings.append(f"{name} = {abs(value):.3g} > {limit:g}")
    return warnings


def trunk_axis(markers: list[np.ndarray]) -> np.ndarray:
    """The trunk's direction per sample: its markers' principal axis in the x–y plane, forward.

    Parameters
    ----------
    markers : list of ndarray, each shape (n, 3)
        The trunk markers (m). With fewer than two, or where they are not all finite,
        the lab's x axis (the direction of travel) stands in.

    Returns
    -------
    ndarray, shape (n, 2)
        Unit vectors, each with a non-negative x component (pointing forward).
    """
    if not markers:
        raise ValueError("no trunk markers")
    n = len(markers[0])
    axis = np.tile([1.0, 0.0], (n, 1))
    if len(markers) < 2:
        return axis
    points = np.stack([_sagittal(m) for m in markers], axis=1)  # (n, k, 2)
    ok = np.all(np.isfinite(points), axis=(1, 2))
    centred = points[ok] - points[ok].mean(axis=1, keepdims=True)
    scatter = np.einsum("nki,nkj->nij", centred, centred)
    _, vectors = np.linalg.eigh(scatter)
    principal = vectors[:, :, -1]
    principal *= np.where(principal[:, :1] < 0, -1.0, 1.0)
    axis[ok] = principal
    return axis


@dataclass(frozen=True)
class StanceDiagnostics:
    """The self-consistency measures of one stance, named as the columns of ``steps.csv``."""

    grf_leg_angle_rms_deg: float
    grf_leg_angle_midstance_deg: float
    grf_point_along_m: float
    grf_point_across_m: float
    grf_point_rms_distance_m: float
    loop_length_change: float
    spring_residual: float

    def as_row(self) -> dict[str, float]:
        """The measures as a dict, the stance's diagnostic columns in ``steps.csv``."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


def stance_diagnostics(
    time: np.ndarray,
    *,
    grf: np.ndarray,
    cop: np.ndarray,
    foot: np.ndarray,
    com: np.ndarray,
    trunk_direction: np.ndarray,
    stance: np.ndarray,
    single_support: np.ndarray,
    midstance_s: float,
) -> StanceDiagnostics:
    """Every per-stance measure of this module for one leg's stance.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    grf, cop, foot, com : ndarray, shape (n, 3)
        The leg's plate force (N) and CoP (m, NaN where invalid), its foot point and the
        (fused) CoM (m).
    trunk_direction : ndarray, shape (n, 2) or (n, 3)
        From :func:`trunk_axis`.
    stance, single_support : ndarray of bool, shape (n,)
        The leg's stance on its plate, and the samples where it is the only contact.
    midstance_s : float
        The stance's midstance (s).
    """
    angle = grf_leg_angle_deg(grf, com, foot)
    summary = grf_leg_angle_summary(time, angle, single_support, midstance_s=midstance_s)
    valid_cop = np.all(np.isfinite(_sagittal(cop)), axis=1)
    point = grf_meeting_point(grf, cop, com, trunk_direction, single_support & valid_cop)
    length = np.linalg.norm(_sagittal(com) - _sagittal(foot), axis=1)
    loop = force_length_loop(length[stance], np.linalg.norm(_sagittal(grf), axis=1)[stance])
    return StanceDiagnostics(
        grf_leg_angle_rms_deg=summary.rms_deg,
        grf_leg_angle_midstance_deg=summary.midstance_deg,
        grf_point_along_m=point.along_m,
        grf_point_across_m=point.across_m,
        grf_point_rms_distance_m=point.rms_distance_m,
        loop_length_change=loop.length_change,
        spring_residual=loop.spring_residual,
    )


@dataclass(frozen=True)
class TakeoffCheck:
    """A plate's force take-off against the stance toe's kinematic take-off (s).

    ``difference_s`` is kinematic − force; NaN where the toe has no ground contact.
    """

    kinematic_takeoff_s: float
    difference_s: float


def check_takeoff(
    contact: events_stage.Contact,
    time: np.ndarray,
    toe_height_m: np.ndarray,
    *,
    toe_contact_height_m: float,
    ground_height_m: float | None = None,
) -> TakeoffCheck:
    """The kinematic take-off of a plate stance: the end of the toe's ground contact during it.

    The toe contact that overlaps the force stance most gives it (NaN if that contact
    lasts to the end of the record); without any overlap, the toe contact end nearest the
    force take-off.

    The toe's ground contacts are those of :func:`pipeline.method.events.toe_ground_contacts`
    (the toe within ``toe_contact_height_m`` of its standing height), as for the
    touch-down check (:func:`pipeline.method.events.check_touchdown`). A force and a
    kinematic take-off far apart mean a wrong synchronization offset, a plate that
    carries another foot, or a landmark that is not the toe.
    """
    toe_contacts = events_stage.toe_ground_contacts(
        time,
        toe_height_m,
        toe_contact_height_m=toe_contact_height_m,
        ground_height_m=ground_height_m,
    )
    nan = float("nan")
    if not np.isfinite(contact.takeoff_s):
        return TakeoffCheck(nan, nan)
    start = contact.touchdown_s if np.isfinite(contact.touchdown_s) else -np.inf

    def overlap(c: events_stage.Contact) -> float:
        c_start = c.touchdown_s if np.isfinite(c.touchdown_s) else -np.inf
        c_end = c.takeoff_s if np.isfinite(c.takeoff_s) else np.inf
        return min(c_end, contact.takeoff_s) - max(c_start, start)

    # the toe contact the force stance overlaps most; one still on the ground at the end
    # of the record has no take-off (NaN), not the end of another contact
    overlapping = [c for c in toe_contacts if overlap(c) > 0]
    if overlapping:
        kinematic = max(overlapping, key=overlap).takeoff_s
    else:
        ends = np.array([c.takeoff_s for c in toe_contacts if np.isfinite(c.takeoff_s)])
        if ends.size == 0:
            return TakeoffCheck(nan, nan)
        kinematic = ends[np.argmin(np.abs(ends - contact.takeoff_s))]
    kinematic = float(kinematic)
    return TakeoffCheck(kinematic, kinematic - contact.takeoff_s)


def reconstruction_residual(
    residuals_m: Mapping[str, np.ndarray], mask: np.ndarray
) -> tuple[float, str]:
    """The landmark with the largest RMS DLT residual over ``mask``: that RMS (m) and its name.

    Parameters
    ----------
    residuals_m : mapping of str to ndarray, shape (n,)
        Each landmark's ray residual per frame (:mod:`pipeline.physics.xray.dlt`; m), NaN
        where not reconstructed or gap-filled.
    mask : ndarray of bool, shape (n,)
        The stance's samples.

    Returns
    -------
    (float, str)
        NaN and ``""`` when no landmark has a finite residual there (3-D exports).

    Examples
    --------
    >>> r = {"hip_l": np.full(4, 1e-4), "toe_tip_l": np.array([3e-4, 4e-4, np.nan, 0.0])}
    >>> rms, name = reconstruction_residual(r, np.ones(4, bool))
    >>> name, round(rms * 1e6, 1)
    ('toe_tip_l', 288.7)
    """
    worst, name = float("nan"), ""
    use = np.asarray(mask, dtype=bool)
    for landmark, values in sorted(residuals_m.items()):
        v = np.asarray(values, dtype=float)[use]
        v = v[np.isfinite(v)]
        if v.size == 0:
            continue
        rms = float(np.sqrt(np.mean(v**2)))
        if not rms <= worst:  # also replaces the initial NaN
            worst, name = rms, landmark
    return worst, name
