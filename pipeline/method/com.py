"""Centre of mass: kinematic (segment model) and force-based, fused (paper section 2.1.4).

Kinematic CoM
    Each segment of the segment-parameter table is two landmark roles, a mass
    fraction and the position of its CoM as a fraction of the way from the
    proximal to the distal landmark; a segment with only a proximal landmark is a
    point mass there; the role ``trunk`` is the centroid of the trunk markers. The
    CoM is the mass-weighted mean of the segment CoMs (Nyakatura et al. 2012, as the
    paper). The table is read by :mod:`pipeline.io.segment_table`.

Force CoM
    ``a(t) = sum(GRF(t)) / m - g * e_y`` (lab y up) integrated twice from the
    kinematic initial position ``s0`` with an initial velocity ``v0`` chosen to
    minimise ``sum |s_force(t) - s_kin(t)|**2`` over the window (Daley et al.
    2006). With ``D(t)`` the double integral of ``a`` from zero initial conditions
    and ``tau = t - t0``, ``s_force = s0 + v0 * tau + D``, so per axis this is a
    linear least-squares problem with the closed form
    ``v0 = sum(tau * (s_kin - s0 - D)) / sum(tau**2)`` (or, with ``s0`` fitted too,
    the ordinary straight-line fit of ``s_kin - D`` on ``tau``).

The window
    The integration is valid only while every ground contact is on a plate (the
    GRF of a foot off the plates is not measured). Outside the window the fused
    CoM is the kinematic CoM shifted by the fused-minus-kinematic offset at the
    nearer window edge (its velocity: the derivative of that shifted trajectory),
    so that quantities needed just outside it (plate 1's TD, plate 2's TO) are
    continuous with the fused trajectory.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from scipy import integrate

from pipeline.errors import DataError
from pipeline.io.segment_table import SegmentTable


def landmark_position(landmarks: dict[str, np.ndarray], role: str) -> np.ndarray:
    """Position (n, 3) of a landmark role; ``trunk`` may be several markers (their centroid).

    Accepted layouts for the trunk: a channel ``trunk`` of shape (n, 3) or (n, k, 3),
    or channels ``trunk_1``, ``trunk_2``, ... (any suffix after ``trunk_``).
    """
    if role in landmarks:
        values = np.asarray(landmarks[role], dtype=float)
        return values.mean(axis=1) if values.ndim == 3 else values
    pattern = re.compile(rf"^{re.escape(role)}_?\w+$")
    parts = [
        np.asarray(v, dtype=float)
        for k, v in landmarks.items()
        if pattern.match(k) and not k.startswith(("residual_", "gap_filled_"))
    ]
    if not parts:
        raise KeyError(role)
    return np.mean(parts, axis=0)


def kinematic_com(landmarks: dict[str, np.ndarray], table: SegmentTable) -> np.ndarray:
    """Mass-weighted mean of the segment CoMs (paper section 2.1.4, Fig. 1A).

    Parameters
    ----------
    landmarks : dict of str to ndarray, each (n, 3)
        Landmark positions by role (m, lab frame).
    table : SegmentTable
        Segment masses and CoM positions as fractions.

    Returns
    -------
    ndarray, shape (n, 3)
        Kinematic CoM (m); NaN where a needed landmark is NaN.

    Raises
    ------
    DataError
        If a role of the table is missing from ``landmarks``.

    Examples
    --------
    >>> from pipeline.io.segment_table import Segment
    >>> t = SegmentTable((Segment("a", "p", "d", 0.5, 0.5), Segment("b", "q", None, 0.5, 0.0)), "demo")
    >>> lm = {"p": np.zeros((1, 3)), "d": np.array([[2.0, 0, 0]]), "q": np.array([[0, 4.0, 0]])}
    >>> kinematic_com(lm, t).tolist()
    [[0.5, 2.0, 0.0]]
    """
    total = None
    for segment in table.segments:
        try:
            proximal = landmark_position(landmarks, segment.proximal_role)
            distal = (
                landmark_position(landmarks, segment.distal_role)
                if segment.distal_role
                else proximal
            )
        except KeyError as missing:
            raise DataError(
                table.source,
                f"landmark role {missing.args[0]!r} not in the kinematics",
                where=f"segment {segment.name!r}",
            ) from None
        centre = proximal + segment.com_fraction * (distal - proximal)
        total = (
            segment.mass_fraction * centre
            if total is None
            else total + segment.mass_fraction * centre
        )
    return total


def com_acceleration(
    total_force_n: np.ndarray, mass_kg: float, *, gravity_m_s2: float
) -> np.ndarray:
    """CoM acceleration ``sum(GRF) / m - g e_y`` (m/s², shape (n, 3); lab y up)."""
    acceleration = np.asarray(total_force_n, dtype=float) / mass_kg
    acceleration[:, 1] -= gravity_m_s2
    return acceleration


def double_integral(time: np.ndarray, acceleration: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and position change from zero initial conditions (trapezoid rule).

    Both are exact for piecewise-linear acceleration between samples: the velocity
    by the trapezoid rule, the position by the trapezoid rule on the velocity plus
    the per-interval curvature term ``-(a[i+1] - a[i]) dt**2 / 12``.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    acceleration : ndarray, shape (n, k)
        Acceleration (m/s²).

    Returns
    -------
    velocity_change, displacement : ndarray, shape (n, k)
        ``int a dt`` (m/s) and ``int int a dt dt`` (m), both zero at ``time[0]``.

    Examples
    --------
    >>> t = np.linspace(0, 2, 5)
    >>> v, s = double_integral(t, np.full((5, 1), 3.0))
    >>> float(s[-1, 0])  # 3 * 2**2 / 2
    6.0
    """
    time = np.asarray(time, dtype=float)
    velocity = integrate.cumulative_trapezoid(acceleration, time, axis=0, initial=0.0)
    dt = np.diff(time)[:, None]
    increments = (
        0.5 * (velocity[:-1] + velocity[1:]) * dt
        - (acceleration[1:] - acceleration[:-1]) * dt**2 / 12.0
    )
    position = np.concatenate([np.zeros((1, acceleration.shape[1])), np.cumsum(increments, axis=0)])
    return velocity, position


@dataclass(frozen=True)
class InitialConditionFit:
    """Least-squares initial conditions of the force CoM.

    Attributes
    ----------
    s0 : ndarray, shape (k,)
        Initial position (m), from the kinematics or fitted.
    v0 : ndarray, shape (k,)
        Fitted initial velocity (m/s).
    residual_rms_m : ndarray, shape (k,)
        RMS of ``s_force - s_kin`` per axis over the fitted samples (m).
    n_samples : int
        Samples used (finite kinematic CoM).
    """

    s0: np.ndarray
    v0: np.ndarray
    residual_rms_m: np.ndarray
    n_samples: int


def fit_initial_conditions(
    time: np.ndarray,
    displacement: np.ndarray,
    kinematic: np.ndarray,
    *,
    s0: np.ndarray | None = None,
    fit_initial_position: bool = False,
) -> InitialConditionFit:
    """Closed-form least-squares ``v0`` (and optionally ``s0``) per axis (Daley et al. 2006).

    Minimises ``sum_t |s0 + v0 (t - t0) + D(t) - s_kin(t)|**2``.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Window sample times (s); ``t0 = time[0]``.
    displacement : ndarray, shape (n, k)
        ``D(t)``, double integral of the acceleration from zero (m).
    kinematic : ndarray, shape (n, k)
        Kinematic CoM (m); NaN samples are left out.
    s0 : ndarray, shape (k,), optional
        Initial position; default the kinematic CoM at ``time[0]``.
    fit_initial_position : bool
        Fit ``s0`` as well (then ``s0`` is ignored).

    Returns
    -------
    InitialConditionFit
    """
    tau = np.asarray(time, dtype=float) - float(time[0])
    target = np.asarray(kinematic, dtype=float) - displacement
    valid = np.all(np.isfinite(target), axis=1)
    tau_v, target_v = tau[valid], target[valid]
    if fit_initial_position:
        if valid.sum() < 2:
            raise ValueError("fitting s0 and v0 needs at least two finite kinematic samples")
        design = np.column_stack([np.ones_like(tau_v), tau_v])
        coefficients, *_ = np.linalg.lstsq(design, target_v, rcond=None)
        s0_fit, v0 = coefficients[0], coefficients[1]
    else:
        s0_fit = np.asarray(kinematic[0] if s0 is None else s0, dtype=float)
        if not np.all(np.isfinite(s0_fit)):
            raise ValueError("the kinematic CoM is not finite at the window's start")
        denominator = np.sum(tau_v**2)
        if denominator == 0:
            raise ValueError("fitting v0 needs kinematic samples after the window's start")
        v0 = np.sum(tau_v[:, None] * (target_v - s0_fit), axis=0) / denominator
    residual = s0_fit + v0 * tau_v[:, None] - target_v
    return InitialConditionFit(s0_fit, v0, np.sqrt(np.mean(residual**2, axis=0)), int(valid.sum()))


@dataclass(frozen=True)
class ComFusion:
    """Kinematic and fused CoM of one trial.

    Attributes
    ----------
    kinematic : ndarray, shape (n, 3)
        Kinematic CoM (m).
    fused : ndarray, shape (n, 3)
        Force CoM in the window, shifted kinematic CoM outside (m).
    velocity : ndarray, shape (n, 3)
        CoM velocity (m/s): integrated in the window, differentiated outside.
    window : tuple of int
        ``(first, last)`` sample index of the integration window (inclusive).
    fit : InitialConditionFit
        The ``s0``/``v0`` fit and its residual.
    rms_distance_m : float
        RMS 3-D distance between fused and kinematic CoM over the window (m).
    mean_vertical_force_bw : float
        Mean of the summed vertical GRF over the window / body weight.
    offsets_m : tuple of ndarray
        Fused-minus-kinematic offset at the window's first and last sample (m).
    """

    kinematic: np.ndarray
    fused: np.ndarray
    velocity: np.ndarray
    window: tuple[int, int]
    fit: InitialConditionFit
    rms_distance_m: float
    mean_vertical_force_bw: float
    offsets_m: tuple[np.ndarray, np.ndarray]


def fuse_com(
    time: np.ndarray,
    total_force_n: np.ndarray,
    kinematic: np.ndarray,
    *,
    mass_kg: float,
    window: tuple[int, int],
    gravity_m_s2: float,
    fit_initial_position: bool = False,
) -> ComFusion:
    """Force CoM by double integration with least-squares initial velocity (section 2.1.4).

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    total_force_n : ndarray, shape (n, 3)
        Sum of all plates' GRF (N, lab frame); NaN-free in the window.
    kinematic : ndarray, shape (n, 3)
        Kinematic CoM (m).
    mass_kg : float
        Body mass (kg).
    window : tuple of int
        First and last sample (inclusive) where all contacts are on plates.
    gravity_m_s2 : float
        Gravitational acceleration (m/s²).
    fit_initial_position : bool
        Fit ``s0`` by least squares too, instead of taking it from the kinematics.

    Returns
    -------
    ComFusion
    """
    time = np.asarray(time, dtype=float)
    kinematic = np.asarray(kinematic, dtype=float)
    first, last = int(window[0]), int(window[1])
    if not 0 <= first < last < time.size:
        raise ValueError(f"window {window} is not inside the {time.size} samples")
    inside = slice(first, last + 1)
    force = np.asarray(total_force_n, dtype=float)[inside]
    if not np.all(np.isfinite(force)):
        raise ValueError("the summed GRF is not finite inside the integration window")
    acceleration = com_acceleration(force, mass_kg, gravity_m_s2=gravity_m_s2)
    velocity_change, displacement = double_integral(time[inside], acceleration)
    fit = fit_initial_conditions(
        time[inside], displacement, kinematic[inside], fit_initial_position=fit_initial_position
    )
    tau = (time[inside] - time[first])[:, None]
    fused_window = fit.s0 + fit.v0 * tau + displacement
    velocity_window = fit.v0 + velocity_change
    offset_start = fused_window[0] - kinematic[first]
    offset_end = fused_window[-1] - kinematic[last]
    fused = np.empty_like(kinematic)
    fused[:first] = kinematic[:first] + offset_start
    fused[inside] = fused_window
    fused[last + 1 :] = kinematic[last + 1 :] + offset_end
    velocity = np.gradient(fused, time, axis=0)
    velocity[inside] = velocity_window
    distance = np.linalg.norm(fused_window - kinematic[inside], axis=1)
    rms = float(np.sqrt(np.nanmean(distance**2)))
    mean_fy_bw = float(np.mean(force[:, 1]) / (mass_kg * gravity_m_s2))
    return ComFusion(
        kinematic, fused, velocity, (first, last), fit, rms, mean_fy_bw, (offset_start, offset_end)
    )


def unloaded_force_rms(total_force_n: np.ndarray, unloaded: np.ndarray) -> float:
    """RMS magnitude of the summed GRF where no plate is loaded (N): the bias left after subtraction.

    NaN if there is no unloaded sample.
    """
    unloaded = np.asarray(unloaded, dtype=bool)
    if not unloaded.any():
        return math.nan
    force = np.asarray(total_force_n, dtype=float)[unloaded]
    return float(np.sqrt(np.nanmean(np.sum(force**2, axis=1))))
