"""Force-plate physics: volts → forces and torques, bias and drift, centre of pressure, lab frame.

The paper's plates (section 2.1.3) are 8 × 9 cm carbon-fibre plates, each on
an ATI Nano17 six-axis sensor sampled at 1 kHz; the CoP is resolved to < 1 mm
above 300 mN.

Sign convention (pinned here, tested with a synthetic point load)
-----------------------------------------------------------------
* Sensor frame: right-handed, z the surface normal pointing up (towards the
  bird); the plate surface lies at z = +h above the sensor origin, its centre
  at (cx, cy, h).
* The calibrated sensor output ``(F, M)`` is the load the foot *applies to the
  plate* (ATI's convention: the load on the tool side), ``M`` about the sensor
  origin. A foot pushing down gives ``Fz < 0``.
* The centre of pressure ``(x, y, h)`` of that load (section 2.1.3, with the
  sensor a height h below the surface) follows from ``M = r × F + Tz·ẑ``::

      x = (h·Fx − My) / Fz,   y = (Mx + h·Fy) / Fz,   Tz = Mz − x·Fy + y·Fx

  (the formula is unchanged if both F and M change sign). It is valid only
  where the vertical ground reaction exceeds ``forceplate.cop_min_fz_n``.
* What leaves this module is the *ground reaction on the bird*: ``−F``, its
  moment about the plate-surface centre, the CoP, and the free moment the
  plate exerts on the foot about the surface normal (``−Tz``), all rotated into
  the lab frame (x travel, y up, z lateral).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.io.c3d import MOMENT_TO_NM, C3DPlatform
from pipeline.timeseries import TimeSeries

FORCE_COMPONENTS = ("Fx", "Fy", "Fz")
LOAD_COMPONENTS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


def window_mean(
    values: np.ndarray, time: np.ndarray, window_s: tuple[float, float], *, source: str, where: str
) -> np.ndarray:
    """Mean of ``values`` (n, k) over ``window_s[0] <= t <= window_s[1]``: shape (k,).

    Raises
    ------
    DataError
        If the window holds fewer than two samples of the record.
    """
    start, stop = window_s
    first = np.searchsorted(time, start, side="left")
    last = np.searchsorted(time, stop, side="right")
    if last - first < 2:
        raise DataError(
            source,
            f"window [{start:g}, {stop:g}] s holds {max(last - first, 0)} sample(s) of the record ({time[0]:g}..{time[-1]:g} s)",
            where=where,
        )
    return values[first:last].mean(axis=0)


def bias_signal(
    volts: np.ndarray,
    time: np.ndarray,
    *,
    bias_window_s: tuple[float, float] | None,
    drift_window_s: tuple[float, float] | None = None,
    remove_drift: bool = False,
    source: str = "force file",
    where: str = "key 'bias_window_s'",
) -> tuple[np.ndarray, dict[str, Any]]:
    """The unloaded offset to subtract: constant, or linear in time when removing drift.

    Parameters
    ----------
    volts : ndarray, shape (n, k)
        Raw channels.
    time : ndarray, shape (n,)
        Sample times (s, force clock).
    bias_window_s : (start, stop) or None
        Unloaded interval whose mean is the bias; None: no bias removal.
    drift_window_s : (start, stop), optional
        Unloaded interval at the end; default the last ``stop − start`` seconds.
    remove_drift : bool
        Interpolate linearly between the two windows' means (by their centre times).

    Returns
    -------
    bias : ndarray, shape (k,) or (n, k)
        Constant bias, or per-sample bias when removing drift.
    info : dict
        ``bias`` (k,), and ``drift_per_s`` (k,) when removing drift.
    """
    k = volts.shape[1]
    if bias_window_s is None:
        return np.zeros(k), {"bias": np.zeros(k).tolist(), "bias_window_s": None}
    start_mean = window_mean(volts, time, bias_window_s, source=source, where=where)
    info: dict[str, Any] = {"bias": start_mean.tolist(), "bias_window_s": list(bias_window_s)}
    if not remove_drift:
        return start_mean, info
    if drift_window_s is None:
        length = bias_window_s[1] - bias_window_s[0]
        drift_window_s = (time[-1] - length, time[-1])
    end_mean = window_mean(
        volts, time, drift_window_s, source=source, where=where.replace("bias", "drift")
    )
    centre_start = 0.5 * (bias_window_s[0] + bias_window_s[1])
    centre_end = 0.5 * (drift_window_s[0] + drift_window_s[1])
    if centre_end <= centre_start:
        raise DataError(
            source,
            "the drift window must come after the bias window",
            where=where.replace("bias", "drift"),
        )
    slope = (end_mean - start_mean) / (centre_end - centre_start)
    info.update(drift_window_s=list(drift_window_s), drift_per_s=slope.tolist())
    return start_mean + (time - centre_start)[:, None] * slope, info


def calibrate(volts: np.ndarray, matrix: np.ndarray, bias: np.ndarray | float = 0.0) -> np.ndarray:
    """F/T = C·(V − V_bias): sensor loads from voltages.

    Parameters
    ----------
    volts : ndarray, shape (n, 6)
        Gauge voltages in the calibration's channel order.
    matrix : ndarray, shape (6, 6)
        Calibration C: N per V in the force rows, N·m per V in the torque rows.
    bias : ndarray, shape (6,) or (n, 6), or float
        Unloaded voltages.

    Returns
    -------
    ndarray, shape (n, 6)
        Fx, Fy, Fz (N), Mx, My, Mz (N·m) applied to the plate, sensor frame.

    Examples
    --------
    >>> calibrate(np.array([[1.0, 0, 0, 0, 0, 2.0]]), np.eye(6) * 3.0, bias=np.array([0.5, 0, 0, 0, 0, 0]))
    array([[1.5, 0. , 0. , 0. , 0. , 6. ]])
    """
    return (np.asarray(volts, dtype=float) - bias) @ np.asarray(matrix, dtype=float).T


def sensor_cop(
    force: np.ndarray, moment: np.ndarray, *, h: float, min_fz_n: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre of pressure and free moment of the applied load, sensor frame.

    Parameters
    ----------
    force, moment : ndarray, shape (n, 3)
        Load applied to the plate (N) and its moment about the sensor origin (N·m).
    h : float
        Sensor origin's depth below the surface (m).
    min_fz_n : float
        The CoP is NaN unless the vertical ground reaction ``−Fz`` exceeds this (N).

    Returns
    -------
    cop : ndarray, shape (n, 3)
        ``(x, y, h)`` relative to the sensor origin (m); NaN where unloaded.
    free_moment : ndarray, shape (n,)
        ``Tz = Mz − x·Fy + y·Fx`` of the applied load (N·m); NaN where unloaded.
    valid : ndarray of bool, shape (n,)

    Examples
    --------
    A 2 N push straight down at (10 mm, −5 mm) on a surface 5 mm above the sensor:

    >>> r = np.array([0.010, -0.005, 0.005]); f = np.array([0.0, 0.0, -2.0])
    >>> cop, tz, ok = sensor_cop(f[None], np.cross(r, f)[None], h=0.005, min_fz_n=0.3)
    >>> np.round(cop[0], 6).tolist(), float(np.round(tz[0], 12))
    ([0.01, -0.005, 0.005], 0.0)
    """
    fx, fy, fz = force[:, 0], force[:, 1], force[:, 2]
    mx, my, mz = moment[:, 0], moment[:, 1], moment[:, 2]
    valid = -fz > min_fz_n
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(valid, (h * fx - my) / fz, np.nan)
        y = np.where(valid, (mx + h * fy) / fz, np.nan)
    free = mz - x * fy + y * fx
    cop = np.column_stack([x, y, np.where(valid, h, np.nan)])
    return cop, free, valid


def plate_loads_to_lab(
    loads: np.ndarray,
    *,
    rotation: np.ndarray,
    origin_m: np.ndarray,
    sensor_offset_h_m: float,
    surface_centre_xy_m: np.ndarray | None = None,
    min_fz_n: float,
) -> dict[str, np.ndarray]:
    """Sensor-frame applied loads → ground reaction on the bird in the lab frame.

    Parameters
    ----------
    loads : ndarray, shape (n, 6)
        Fx, Fy, Fz (N), Mx, My, Mz (N·m about the sensor origin) applied to the plate.
    rotation : ndarray, shape (3, 3)
        Sensor axes → lab axes.
    origin_m : ndarray, shape (3,)
        Lab position of the plate-surface centre (m).
    sensor_offset_h_m : float
        Depth h of the sensor origin below the surface (m).
    surface_centre_xy_m : ndarray, shape (2,), optional
        Surface centre in sensor x, y (m); default (0, 0).
    min_fz_n : float
        CoP validity threshold on the vertical ground reaction (N).

    Returns
    -------
    dict
        ``force`` (n, 3) N, ground reaction on the bird; ``moment`` (n, 3) N·m of
        it about the surface centre; ``cop`` (n, 3) m (NaN where unloaded);
        ``free_moment`` (n,) N·m about the surface normal (NaN where unloaded);
        ``cop_valid`` (n,) bool. All in the lab frame.
    """
    rotation = np.asarray(rotation, dtype=float)
    centre = np.array([0.0, 0.0, sensor_offset_h_m])
    if surface_centre_xy_m is not None:
        centre[:2] = surface_centre_xy_m
    applied_force = loads[:, :3]
    applied_moment = loads[:, 3:6]
    cop_sensor, applied_free, valid = sensor_cop(
        applied_force, applied_moment, h=sensor_offset_h_m, min_fz_n=min_fz_n
    )
    reaction_force = -applied_force
    # Moment of the reaction about the surface centre: M_c = M_o − c × F.
    reaction_moment = -(applied_moment - np.cross(centre, applied_force))
    return {
        "force": reaction_force @ rotation.T,
        "moment": reaction_moment @ rotation.T,
        "cop": (cop_sensor - centre) @ rotation.T + np.asarray(origin_m, dtype=float),
        "free_moment": -applied_free,
        "cop_valid": valid,
    }


def cop_from_surface_moment(
    force: np.ndarray,
    moment: np.ndarray,
    *,
    origin_m: np.ndarray,
    normal: np.ndarray,
    min_fz_n: float,
) -> tuple[np.ndarray, np.ndarray]:
    """CoP and free moment from a lab-frame reaction and its moment about the surface centre.

    An independent path to :func:`plate_loads_to_lab` (used after resampling):
    with ``M = r × F + T·n`` and ``r ⟂ n``, ``n × M = r (n·F)``, so
    ``r = (n × M)/(n·F)`` and ``T = (M − r × F)·n``.

    Parameters
    ----------
    force, moment : ndarray, shape (n, 3)
        Ground reaction on the bird (N) and its moment about the surface centre (N·m), lab frame.
    origin_m : ndarray, shape (3,)
        Lab position of the surface centre (m).
    normal : ndarray, shape (3,)
        Unit surface normal (pointing up), lab frame.
    min_fz_n : float
        NaN where the normal component of the reaction is not above this (N).

    Returns
    -------
    cop : ndarray, shape (n, 3)
    free_moment : ndarray, shape (n,)
    """
    normal = np.asarray(normal, dtype=float)
    normal_force = force @ normal
    valid = normal_force > min_fz_n
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.cross(normal, moment) / normal_force[:, None]
    r[~valid] = np.nan
    free = (moment - np.cross(r, force)) @ normal
    return r + np.asarray(origin_m, dtype=float), free


def lab_grf_loads(
    force: np.ndarray,
    point_m: np.ndarray,
    torque: np.ndarray,
    *,
    origin_m: np.ndarray,
    min_fz_n: float,
) -> dict[str, np.ndarray]:
    """Loads of a plate exported as the ground reaction in the lab frame (OpenSim ``.mot`` style).

    Parameters
    ----------
    force : ndarray, shape (n, 3)
        Reaction on the bird (N), lab frame (y up).
    point_m : ndarray, shape (n, 3)
        Its point of application, the CoP (m).
    torque : ndarray, shape (n, 3)
        Torque about that point (N·m), zeros where the export has none.
    origin_m : ndarray, shape (3,)
        Plate-surface centre (m): the moment is taken about it.
    min_fz_n : float
        CoP validity threshold on the vertical reaction (N).

    Returns
    -------
    dict
        As :func:`plate_loads_to_lab`: ``force``, ``moment``, ``cop`` and
        ``free_moment`` (NaN where the vertical reaction is not above
        ``min_fz_n``), ``normal`` and ``origin``.
    """
    normal = np.array([0.0, 1.0, 0.0])
    valid = force @ normal > min_fz_n
    moment = np.cross(point_m - origin_m, force) + torque
    cop = np.where(valid[:, None], point_m, np.nan)
    free = np.where(valid, torque @ normal, np.nan)
    return {
        "force": force,
        "moment": moment,
        "cop": cop,
        "free_moment": free,
        "normal": normal,
        "origin": origin_m,
    }


def c3d_platform_forces(
    analogs: TimeSeries, platform: C3DPlatform, *, min_fz_n: float
) -> dict[str, np.ndarray]:
    """Ground reaction, moment about the surface centre, CoP and free moment of a TYPE-2/4 plate.

    Parameters
    ----------
    analogs : TimeSeries
        From :func:`pipeline.io.c3d.read_c3d`.
    platform : C3DPlatform
        TYPE 2 or 4.
    min_fz_n : float
        CoP validity threshold on the vertical reaction (N).

    Returns
    -------
    dict
        As :func:`plate_loads_to_lab`, in the C3D's
        global frame (m, N, N·m).

    Raises
    ------
    DataError
        Plate types other than 2 and 4, or moment units that are not N·mm / N·m.
    """
    source = analogs.info.get("file", "c3d")
    if platform.type not in (2, 4):
        raise DataError(
            source,
            f"plate {platform.number} is TYPE-{platform.type}; only TYPE-2 and TYPE-4 are converted",
            where="parameter 'FORCE_PLATFORM:TYPE'",
        )
    raw = np.column_stack([analogs[name] for name in platform.channels])
    loads = raw @ platform.cal_matrix.T if platform.type == 4 else raw.copy()
    unit = analogs.unit(platform.channels[3]).lower().replace(" ", "")
    if platform.type == 4 and unit in ("v", "mv", "volts"):
        # The CAL_MATRIX turns gauge voltages into N and N·mm (as ezc3d and BTK read it).
        unit = "nmm"
    if unit not in MOMENT_TO_NM:
        raise DataError(
            source,
            f"moment unit {unit!r} is not N·mm or N·m",
            where=f"channel {platform.channels[3]!r}",
        )
    loads[:, 3:] *= MOMENT_TO_NM[unit]
    # C3D plate axes have z pointing into the plate and the channels give the
    # reaction on the subject (ezc3d: global = R · plate). Re-express in our
    # sensor convention (z up, load applied to the plate): rotate by 180° about
    # x, then negate.
    flip = np.diag([1.0, -1.0, -1.0])
    applied = -np.hstack([loads[:, :3] @ flip, loads[:, 3:] @ flip])
    centre_sensor = flip @ platform.origin_m
    return plate_loads_to_lab(
        applied,
        rotation=platform.rotation @ flip,
        origin_m=platform.centre_m,
        sensor_offset_h_m=float(centre_sensor[2]),
        surface_centre_xy_m=centre_sensor[:2],
        min_fz_n=min_fz_n,
    )
