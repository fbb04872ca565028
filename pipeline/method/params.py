"""Template parameters of one stance: l0, k, k_hat, psi, GR (paper section 2.1.4, 2.2).

For each stance (one plate's contact):

- ``l_TD``, ``l_TO``: virtual-leg length (CoM to foot point) at TD and TO;
  ``l0 = (l_TD + l_TO) / 2`` (the model's leg is symmetric about TD and TO);
- midstance: the CoM's lowest point while this leg is the only one on the
  ground (single support), the model's lower turning point (LTP); its time is
  refined by a parabola through the lowest sample and its neighbours;
- ``delta_l = l0 - l_mid``, ``k = |GRF_mid| / delta_l`` (N/m), ``omega0 = sqrt(k/m)``,
  ``k_hat = omega0**2 l0 / g`` (= the dimensionless rest length ``l0_hat``),
  ``GR = v omega0 / g`` with ``v`` the horizontal CoM speed at the LTP, and
  ``psi = |GRF_mid| / BW`` (= ``k (l0 - l_mid) / (m g)``, the leg compression).

Where the CoM's lowest point in single support is at an edge of the single-support
interval (walking: the CoM is highest at midstance, so there is no LTP), the
quantities are still computed at that lowest point, as defined, and ``status``
flags it. A stance without single support, or whose leg does not shorten
(``delta_l <= 0``), gets NaN for the spring quantities and a ``status`` saying
why; it is never dropped.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from pipeline.method.legs import interpolate_rows, leg_length

STATUS_OK = "ok"
STATUS_EDGE = "CoM lowest at an edge of single support (no LTP there)"
STATUS_NO_SINGLE_SUPPORT = "no single support in this stance"
STATUS_NO_SHORTENING = "leg does not shorten at midstance (delta_l <= 0)"


@dataclass(frozen=True)
class Midstance:
    """The CoM's lowest point in single support of one stance.

    Attributes
    ----------
    time_s : float
        Refined time of the lowest point (s); NaN if there is no single support.
    interior : bool
        False when the lowest point is at an edge of the single-support interval
        (no LTP there: the CoM is still falling or already rising).
    """

    time_s: float
    interior: bool


def lowest_point(time: np.ndarray, height: np.ndarray, mask: np.ndarray) -> Midstance:
    """Lowest turning point of ``height`` inside ``mask``, refined by a parabola through three samples.

    The LTP is a local minimum: the lowest *interior* local minimum of the masked
    samples is taken (a sample lower than its predecessor and not higher than its
    successor, both inside the mask). Only when there is none (the CoM falls or rises
    throughout: walking) is the lowest masked sample returned, flagged
    ``interior=False``. Preferring the turning point keeps a single-support mask that
    runs on past the next foot's touch-down (whose kinematic detection can be a few ms
    late) from moving midstance to the stance's end, where the CoM may already be
    lower again.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    height : ndarray, shape (n,)
        CoM height (m).
    mask : ndarray of bool, shape (n,)
        Samples in single support of this stance.

    Examples
    --------
    >>> t = np.linspace(0, 1, 11)
    >>> round(lowest_point(t, (t - 0.437) ** 2, np.ones(11, bool)).time_s, 6)
    0.437

    A mask running on into the next fall: the turning point, not the lower end.

    >>> y = np.array([1.0, 0.5, 0.2, 0.4, 0.3, 0.1, 0.0, -0.1, -0.2, -0.3, -0.4])
    >>> m = lowest_point(t, y, np.ones(11, bool)); (round(m.time_s, 3), m.interior)
    (0.21, True)
    """
    mask = np.asarray(mask, dtype=bool) & np.isfinite(height)
    if not mask.any():
        return Midstance(math.nan, False)
    candidates = np.flatnonzero(mask)
    inner = candidates[(candidates > 0) & (candidates < time.size - 1)]
    inner = inner[mask[inner - 1] & mask[inner + 1]]
    turning = inner[(height[inner - 1] > height[inner]) & (height[inner] <= height[inner + 1])]
    if turning.size == 0:
        i = int(candidates[np.argmin(height[candidates])])
        return Midstance(float(time[i]), False)
    i = int(turning[np.argmin(height[turning])])
    y0, y1, y2 = height[i - 1], height[i], height[i + 1]
    curvature = y0 - 2.0 * y1 + y2
    shift = 0.0 if curvature <= 0 else 0.5 * (y0 - y2) / curvature
    h = time[i + 1] - time[i] if shift > 0 else time[i] - time[i - 1]
    return Midstance(float(time[i] + shift * h), True)


@dataclass(frozen=True)
class StanceParameters:
    """Template parameters of one stance (SI units; dimensionless named as such)."""

    plate: int
    leg: str
    touchdown_s: float
    takeoff_s: float
    contact_time_s: float
    midstance_s: float
    l_td_m: float
    l_to_m: float
    l0_m: float
    l_mid_m: float
    delta_l_m: float
    grf_mid_n: float
    k_n_per_m: float
    omega0_rad_s: float
    k_hat: float
    psi: float
    gr: float
    ltp_speed_m_s: float
    speed_m_s: float
    status: str

    def as_row(self) -> dict:
        return asdict(self)


def stance_parameters(
    time: np.ndarray,
    *,
    plate: int,
    leg: str,
    touchdown_s: float,
    takeoff_s: float,
    com: np.ndarray,
    com_velocity: np.ndarray,
    foot: np.ndarray,
    grf: np.ndarray,
    single_support: np.ndarray,
    mass_kg: float,
    gravity_m_s2: float,
    plane: str = "sagittal",
) -> StanceParameters:
    """Spring-mass parameters of one stance (paper section 2.1.4).

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s).
    plate : int
        Plate id.
    leg : str
        ``"left"`` or ``"right"``.
    touchdown_s, takeoff_s : float
        The stance's TD and TO (s).
    com : ndarray, shape (n, 3)
        (Fused) CoM position (m).
    com_velocity : ndarray, shape (n, 3)
        CoM velocity (m/s).
    foot : ndarray, shape (n, 3)
        Foot point of this leg: CoP where valid, toe tip elsewhere (m).
    grf : ndarray, shape (n, 3)
        This plate's ground reaction force (N).
    single_support : ndarray of bool, shape (n,)
        Samples where this plate is the only contact.
    mass_kg : float
        Body mass (kg).
    gravity_m_s2 : float
        Gravitational acceleration (m/s²).
    plane : str
        ``"sagittal"`` or ``"3d"`` leg lengths.

    Returns
    -------
    StanceParameters
    """
    time = np.asarray(time, dtype=float)
    com = np.asarray(com, dtype=float)
    length = leg_length(com, foot, plane=plane)

    def at(values: np.ndarray, t: float):
        return interpolate_rows(time, values, t)

    l_td = float(at(length, touchdown_s))
    l_to = float(at(length, takeoff_s))
    l0 = 0.5 * (l_td + l_to)
    in_stance = (time >= touchdown_s) & (time <= takeoff_s)
    mid = lowest_point(time, com[:, 1], in_stance & np.asarray(single_support, dtype=bool))
    status = STATUS_OK
    if math.isnan(mid.time_s):
        status = STATUS_NO_SINGLE_SUPPORT
    elif not mid.interior:
        status = STATUS_EDGE
    l_mid = float(at(length, mid.time_s)) if math.isfinite(mid.time_s) else math.nan
    grf_mid = float(np.linalg.norm(at(grf, mid.time_s))) if math.isfinite(mid.time_s) else math.nan
    ltp_speed = (
        float(abs(at(com_velocity, mid.time_s)[0])) if math.isfinite(mid.time_s) else math.nan
    )
    delta_l = l0 - l_mid
    if status != STATUS_NO_SINGLE_SUPPORT and not delta_l > 0:
        status = STATUS_NO_SHORTENING
    if status in (STATUS_OK, STATUS_EDGE):
        k = grf_mid / delta_l
        omega0 = math.sqrt(k / mass_kg)
        k_hat = omega0**2 * l0 / gravity_m_s2
        gr = ltp_speed * omega0 / gravity_m_s2
    else:
        k = omega0 = k_hat = gr = math.nan
    psi = grf_mid / (mass_kg * gravity_m_s2)
    start, stop = at(com, touchdown_s), at(com, takeoff_s)
    speed = float((stop[0] - start[0]) / (takeoff_s - touchdown_s))
    return StanceParameters(
        plate=int(plate),
        leg=str(leg),
        touchdown_s=float(touchdown_s),
        takeoff_s=float(takeoff_s),
        contact_time_s=float(takeoff_s - touchdown_s),
        midstance_s=mid.time_s,
        l_td_m=l_td,
        l_to_m=l_to,
        l0_m=l0,
        l_mid_m=l_mid,
        delta_l_m=delta_l,
        grf_mid_n=grf_mid,
        k_n_per_m=k,
        omega0_rad_s=omega0,
        k_hat=k_hat,
        psi=psi,
        gr=gr,
        ltp_speed_m_s=ltp_speed,
        speed_m_s=speed,
        status=status,
    )
