"""Force-plate signals of a synthetic trial: exact loads → sensor volts with calibration and noise.

Two 8 × 9 cm plates on ATI Nano17 sensors sampled at 1 kHz through LabVIEW (paper section
2.1.3). Each plate's sensor reads the load the foot applies to the plate (the negative of
the ground reaction on the bird) about the sensor origin, a height h below the surface
centre, in the sensor frame (x forward, y to the bird's left, z up: the default rotation of
``data_schemas/trial.schema.json``), torques in N·mm as ATI calibrations give them. The
sign convention is :mod:`pipeline.physics.forceplate`'s, which reads these files back.

Volts: V = C⁻¹ (F/T + noise + drift) + V_bias, so that the pipeline's F/T = C (V − V_bias)
recovers the loads; C is a dense, fixed 6 × 6 calibration per plate (ATI-like cross-talk).
The noise defaults are the test conditions (docs/synthetic_trials.md): σ = 2 mN per force
channel, σ = 0.02 N·mm per torque channel (2 mN at a 10 mm lever), a linear drift reaching
5 mN (0.05 N·mm) at the end of the record with a random sign per channel, and a constant
bias offset on every channel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Default sensor rotation (sensor axes -> lab axes, columns): x forward, y left (−z), z up.
SENSOR_ROTATION = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: Plate surface (m): length along lab x, width along lab z (section 2.1.3).
PLATE_SIZE_M = (0.09, 0.08)
#: Gap between the two in-line plates (m).
PLATE_GAP_M = 0.002
#: Depth of the sensor origin below the surface (m).
SENSOR_OFFSET_H_M = 0.005
#: Nominal sensitivities of the calibration (N/V for forces, N·mm/V for torques).
_NOMINAL_GAIN = np.array([3.0, 3.0, 4.2, 25.0, 25.0, 25.0])


def calibration_matrix(plate_id: int) -> np.ndarray:
    """The fixed 6 × 6 calibration C of synthetic plate ``plate_id`` (N/V and N·mm/V rows).

    Dense, with a few per cent cross-talk between channels, as ATI matrices have; the same
    for every trial (the lab's plates do not change between trials).

    Examples
    --------
    >>> C = calibration_matrix(1)
    >>> C.shape, bool(np.all(np.abs(np.diag(C)) > 2.0))
    ((6, 6), True)
    """
    rng = np.random.default_rng(7100 + int(plate_id))
    mixing = np.eye(6) + 0.04 * rng.standard_normal((6, 6))
    return np.round(_NOMINAL_GAIN[:, None] * mixing, 6)


@dataclass(frozen=True)
class PlateGeometry:
    """Where one synthetic plate sits.

    Attributes
    ----------
    plate_id : int
    origin_m : ndarray, shape (3,)
        Lab position of the plate-surface centre (m).
    rotation : ndarray, shape (3, 3)
        Sensor axes -> lab axes.
    sensor_offset_h_m : float
    size_m : tuple of float
    """

    plate_id: int
    origin_m: np.ndarray
    rotation: np.ndarray = field(default_factory=SENSOR_ROTATION.copy)
    sensor_offset_h_m: float = SENSOR_OFFSET_H_M
    size_m: tuple = PLATE_SIZE_M

    def contains(self, point_m: np.ndarray, *, margin_m: float = 0.0) -> bool:
        """Whether a lab point's (x, z) lies on the surface, at least ``margin_m`` inside its edges."""
        dx = abs(point_m[0] - self.origin_m[0])
        dz = abs(point_m[2] - self.origin_m[2])
        return bool(dx <= self.size_m[0] / 2 - margin_m and dz <= self.size_m[1] / 2 - margin_m)


def sensor_loads(
    grf_lab_n: np.ndarray, point_lab_m: np.ndarray, plate: PlateGeometry
) -> np.ndarray:
    """Sensor-frame load (n, 6) the foot applies: Fx, Fy, Fz (N), Mx, My, Mz (N·mm) about the sensor origin.

    Parameters
    ----------
    grf_lab_n : ndarray, shape (n, 3)
        Ground reaction on the bird (N, lab frame).
    point_lab_m : ndarray, shape (n, 3) or (3,)
        Point of application (the CoP, on the surface; m, lab frame).
    plate : PlateGeometry

    Examples
    --------
    >>> p = PlateGeometry(1, np.zeros(3))
    >>> loads = sensor_loads(np.array([[0.0, 2.0, 0.0]]), np.array([0.01, 0.0, 0.0]), p)
    >>> (np.round(loads, 9) + 0.0).tolist()  # 2 N down at x = 10 mm: My = -x·Fz = 20 N·mm
    [[0.0, 0.0, -2.0, 0.0, 20.0, 0.0]]
    """
    rotation = plate.rotation
    sensor_origin = np.asarray(plate.origin_m) - plate.sensor_offset_h_m * rotation[:, 2]
    applied = -np.asarray(grf_lab_n, dtype=float) @ rotation  # lab -> sensor: R^T f
    lever = (np.broadcast_to(point_lab_m, applied.shape) - sensor_origin) @ rotation
    moment = np.cross(lever, applied) * 1000.0
    return np.hstack([applied, moment])


def volts_from_loads(loads: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """V = C⁻¹ · F/T for loads (n, 6) (N and N·mm) and calibration C (6, 6)."""
    return np.linalg.solve(matrix, np.asarray(loads, dtype=float).T).T


def measurement_errors(
    rng: np.random.Generator,
    n_samples: int,
    *,
    force_noise_sd_n: float,
    torque_noise_sd_n_mm: float,
    force_drift_n: float,
    torque_drift_n_mm: float,
) -> np.ndarray:
    """Noise plus linear drift (n, 6) in load units (N, N·mm); drift 0 at the start, full at the end."""
    sd = np.array([force_noise_sd_n] * 3 + [torque_noise_sd_n_mm] * 3)
    noise = rng.standard_normal((n_samples, 6)) * sd
    signs = rng.choice([-1.0, 1.0], size=6)
    drift_end = signs * np.array([force_drift_n] * 3 + [torque_drift_n_mm] * 3)
    ramp = np.linspace(0.0, 1.0, n_samples)[:, None]
    return noise + ramp * drift_end


def trigger_signal(n_samples: int, rise_index: int, *, high_v: float = 5.0) -> np.ndarray:
    """TTL post-trigger: 0 V, then a one-sample rise that crosses half its height at ``rise_index``.

    The edge's 50 % crossing (what :func:`pipeline.physics.sync.first_rising_edge` interpolates at a
    2.5 V level) falls exactly on sample ``rise_index``, the force sample of kinematic frame 1,
    so the recovered stream offset is a whole number of samples.

    Examples
    --------
    >>> trigger_signal(5, 2).tolist()
    [0.0, 0.0, 2.5, 5.0, 5.0]
    """
    out = np.zeros(n_samples)
    out[rise_index] = 0.5 * high_v
    out[rise_index + 1 :] = high_v
    return out
