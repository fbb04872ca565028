"""Stick-figure animation of one perturbation run (the paper's Fig. 3: mass, spring legs, ground step).

Frames are drawn with matplotlib (Agg) from the run's dense-output records
(:meth:`pipeline.perturb.experiment.RunRecord.sample`, no re-integration) and written
as a GIF with Pillow and, where the OpenCV build can encode it, as an MP4 with
``cv2.VideoWriter`` (codec ``mp4v``). Both are written atomically.
:func:`animate_map_point` reruns, records and animates the run from the central
periodic point of a perturbation scan.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.fileio import atomic_path
from pipeline.perturb import kernel as K
from pipeline.perturb.experiment import RunOptions, run_from_state
from pipeline.perturb.rules import Rules, height_label
from pipeline.scan import scan_metadata


def ground_profile(record, k_hat: float) -> tuple[np.ndarray, np.ndarray]:
    """Ground polyline (x̂, ŷ) under a run: level 0, each touched foothold at its height.

    A foothold's level reaches halfway to its neighbours' footholds (the step edges).

    Parameters
    ----------
    record : RunRecord
    k_hat : float
        Leg rest length (sets the margin before the first and after the last foothold).

    Returns
    -------
    x, y : ndarray, shape (m,)
    """
    touch = np.isin(record.event_kind, (K.EV_TOUCHDOWN, K.EV_FLIGHT_TOUCHDOWN))
    feet = np.concatenate([[0.0], record.event_aux[touch, 0]])
    heights = np.concatenate([[0.0], record.event_aux[touch, 1]])
    # an unloading touch-down that ended the run is logged but not a foothold
    edges = np.concatenate(
        [[feet[0] - 2 * k_hat], 0.5 * (feet[1:] + feet[:-1]), [feet[-1] + 3 * k_hat]]
    )
    x = np.repeat(edges, 2)[1:-1]
    y = np.repeat(heights, 2)
    return x, y


def _spring(x0, y0, x1, y1, *, coils=6, width=0.08):
    length = math.hypot(x1 - x0, y1 - y0)
    if length == 0:
        return np.array([x0, x1]), np.array([y0, y1])
    u = np.array([(x1 - x0) / length, (y1 - y0) / length])
    n = np.array([-u[1], u[0]])
    s = np.linspace(0.2, 0.8, 2 * coils + 1)
    offsets = np.zeros_like(s)
    offsets[1::2] = width * length
    offsets[2::2] = -width * length
    offsets[-1] = 0
    pts = np.outer(s * length, u) + np.outer(offsets, n)
    pts = np.vstack([np.zeros((1, 2)), pts, length * u[None, :]]) + np.array([x0, y0])
    return pts[:, 0], pts[:, 1]


def _swing_direction(t, state, contacts, record, policy, angle):
    # angle with the ground (forward side) of the swing leg under the policy, or None
    if contacts[0] > 0.5 and contacts[3] > 0.5:
        return None
    if policy == "attack":
        return angle
    if contacts[0] > 0.5:
        alpha = math.pi - math.atan2(state[1] - contacts[2], state[0] - contacts[1])
        return alpha - angle
    lift = np.flatnonzero((record.event_kind == K.EV_LIFTOFF) & (record.event_time <= t))
    if len(lift) == 0:
        return None
    i = lift[-1]
    alpha_to, omega = record.event_aux[i]
    return alpha_to + omega * (t - record.event_time[i]) - angle


def render_frames(
    result, *, fps: int, time_per_second: float, max_steps: int, size_px=(640, 360)
) -> list[np.ndarray]:
    """RGB frames of a recorded run.

    Parameters
    ----------
    result : PerturbationResult
        With ``record`` (run with ``record=True``).
    fps : int
        Frames per second of the video.
    time_per_second : float
        Dimensionless model time per second of video.
    max_steps : int
        Show the run up to the end of this step (or the fall).
    size_px : (int, int)

    Returns
    -------
    list of ndarray, shape (height, width, 3), uint8
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    record = result.record
    if record is None or len(record.rec_t0) == 0:
        raise ValueError("the run has no record; run it with record=True")
    steps_at = record.event_time[record.event_kind == K.EV_STEP]
    t_end = float(record.rec_cfg[-1, 7])
    if len(steps_at) >= max_steps:
        t_end = min(t_end, float(steps_at[max_steps - 1]))
    n_frames = max(2, math.ceil(t_end / time_per_second * fps) + 1)
    times = np.linspace(0.0, t_end, n_frames)
    states, contacts = record.sample(times)
    gx, gy = ground_profile(record, result.k_hat)
    l0 = result.k_hat
    angle = math.radians(result.angle_deg)
    dpi = 100
    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes([0.02, 0.08, 0.96, 0.84])
    frames = []
    span = 2.2 * l0
    for t, state, contact in zip(times, states, contacts, strict=True):
        ax.clear()
        ax.set_aspect("equal")
        ax.set_xlim(state[0] - span, state[0] + span)
        ax.set_ylim(-0.35 * l0, 1.25 * l0)
        ax.axis("off")
        ax.fill_between(gx, gy, -l0, color="0.85", step=None)
        ax.plot(gx, gy, color="0.3", lw=1.5)
        for on, xf, hf in (
            (contact[0], contact[1], contact[2]),
            (contact[3], contact[4], contact[5]),
        ):
            if on > 0.5:
                sx, sy = _spring(state[0], state[1], xf, hf)
                ax.plot(sx, sy, color="tab:blue", lw=1.6)
        direction = _swing_direction(t, state, contact, record, result.policy, angle)
        if direction is not None:
            fx = state[0] + l0 * math.cos(direction)
            fy = state[1] - l0 * math.sin(direction)
            ax.plot([state[0], fx], [state[1], fy], color="tab:orange", lw=1.2, ls="--")
        ax.plot([state[0]], [state[1]], "o", color="k", ms=12)
        done = int(np.searchsorted(steps_at, t, side="right"))
        angle_name = "φ0" if result.policy == "aperture" else "α0"
        ax.set_title(
            f"{result.order}, h = {height_label(result.height_fraction, result.rules.get('height_reference', 'leg_rest_length'))}   k̂ {result.k_hat:g}  {angle_name} {result.angle_deg:.1f}°  "
            f"Ê {result.energy_hat:g}   step {done}   t̂ {t:5.1f}",
            fontsize=8,
        )
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
        frames.append(rgba[:, :, :3].copy())
    return frames


def write_gif(frames: list[np.ndarray], destination: str | os.PathLike, *, fps: int) -> Path:
    """Write frames as an animated GIF (Pillow), atomically."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    with atomic_path(destination) as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=round(1000 / fps),
            loop=0,
        )
    return Path(destination)


def write_mp4(frames: list[np.ndarray], destination: str | os.PathLike, *, fps: int) -> Path | None:
    """Write frames as MP4 with OpenCV (``mp4v``); None where this OpenCV build cannot encode it."""
    import cv2

    destination = Path(destination)
    destination.parent.mkdir(parents=True, exist_ok=True)
    tmp = destination.with_name(f".{destination.stem}.tmp{destination.suffix}")
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (width, height))
    try:
        if not writer.isOpened():
            return None
        for frame in frames:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    if not tmp.is_file() or tmp.stat().st_size == 0:
        tmp.unlink(missing_ok=True)
        return None
    os.replace(tmp, destination)
    return destination


def animate(
    result, destination: str | os.PathLike, *, fps: int, time_per_second: float, max_steps: int
) -> dict:
    """Write the run's stick-figure animation as GIF (and MP4 beside it where possible).

    Parameters
    ----------
    result : PerturbationResult
        A recorded run.
    destination : path
        ``FILE.gif``; the MP4 goes to ``FILE.mp4``.
    fps, time_per_second, max_steps
        See :func:`render_frames`.

    Returns
    -------
    dict
        ``gif`` (path), ``mp4`` (path or None), ``frames`` (count).
    """
    frames = render_frames(result, fps=fps, time_per_second=time_per_second, max_steps=max_steps)
    gif = write_gif(frames, destination, fps=fps)
    mp4 = write_mp4(frames, Path(destination).with_suffix(".mp4"), fps=fps)
    return {"gif": str(gif), "mp4": None if mp4 is None else str(mp4), "frames": len(frames)}


def central_periodic_index(periodic: np.ndarray) -> tuple[int, ...] | None:
    """Grid index of the periodic point nearest the centre of the periodic domain.

    Distances are measured in fractions of each axis (so that the three axes weigh the
    same whatever their point counts); ties go to the first point in C order.

    Parameters
    ----------
    periodic : ndarray of bool, shape (n_k, n_angle, n_energy)

    Returns
    -------
    tuple of int, or None
        The index, or None where no point is periodic.

    Examples
    --------
    >>> mask = np.zeros((3, 3, 3), dtype=bool)
    >>> mask[0, 0, 0] = mask[2, 2, 2] = mask[1, 1, 2] = True
    >>> central_periodic_index(mask)
    (1, 1, 2)
    """
    if not periodic.any():
        return None
    index = np.argwhere(periodic)
    shape = np.array(periodic.shape, dtype=float)
    centre = index.mean(axis=0)
    distance = (((index - centre) / np.maximum(shape - 1, 1)) ** 2).sum(axis=1)
    return tuple(int(i) for i in index[np.argmin(distance)])


def animate_map_point(
    ds: Any,
    destination: str | os.PathLike,
    *,
    height_fraction: float,
    order: str,
    rules: Rules,
    options: RunOptions,
    fps: int,
    time_per_second: float,
    max_steps: int,
) -> dict:
    """Rerun and animate the perturbation from the central periodic point of a perturbation scan.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`pipeline.perturb.map_scan.perturbation_scan` (via ``load_scan``).
    destination : path
        ``FILE.gif`` (the MP4 beside it).
    height_fraction, order, rules, options
        The run, as :func:`pipeline.perturb.experiment.run_from_state`.
    fps, time_per_second, max_steps
        See :func:`render_frames`.

    Returns
    -------
    dict
        As :func:`animate`, plus ``point`` (k̂, the policy angle in deg, Ê and the order);
        ``{"gif": None, ...}`` with a ``note`` where the scan has no periodic point.
    """
    meta = scan_metadata(ds)
    grid = meta["grid"]
    dims = grid.dims
    pick = central_periodic_index(ds["periodic"].transpose(*dims).values.astype(bool))
    if pick is None:
        return {"gif": None, "mp4": None, "frames": 0, "note": "no periodic point"}
    k_hat, angle_deg, energy_hat = (float(ds[d].values[i]) for d, i in zip(dims, pick, strict=True))
    policy = meta["options"].get("policy") or grid.policy
    run_angle = float(ds["angle_run_deg"].transpose(*dims).values[pick])
    result = run_from_state(
        float(ds["x_rel_hat"].transpose(*dims).values[pick]),
        float(ds["y_hat"].transpose(*dims).values[pick]),
        k_hat=k_hat,
        energy_hat=energy_hat,
        policy=policy,
        angle_rad=math.radians(run_angle),
        order=order,
        height_fraction=height_fraction,
        rules=rules,
        options=options,
        record=True,
    )
    info = animate(
        result, destination, fps=fps, time_per_second=time_per_second, max_steps=max_steps
    )
    info["point"] = {
        "k_hat": k_hat,
        grid.angle_name: angle_deg,
        "energy_hat": energy_hat,
        "order": order,
    }
    return info
