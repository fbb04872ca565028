"""Trajectories over n steps: time courses of the CoM, the legs and their forces, with events.

:func:`simulate` chains steps (LTP to LTP) of either integration path and samples the
dense output on a time grid (or at given times); :meth:`Trajectory.to_si` converts to
a bird in SI units (:class:`pipeline.bslip.units.BirdScale`). The synthetic trials
drive a bird model with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.bslip import constants as C
from pipeline.bslip import fast, reference
from pipeline.bslip.model import ltp_speed
from pipeline.bslip.poincare import PATHS, resolve_policy, solver_option
from pipeline.validation import check_option


@dataclass(frozen=True)
class Trajectory:
    """Sampled BSLIP trajectory (dimensionless unless ``units == "SI"``).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times (dimensionless, or s).
    state : ndarray, shape (n, 4)
        (x, y, x', y') of the CoM (dimensionless, or m and m/s).
    contact : ndarray of bool, shape (n, 2)
        Whether leg 0 / leg 1 is on the ground. Leg 0 is the stance leg at the start.
    foot : ndarray, shape (n, 2, 2)
        Foot position (x, ground height) of each leg; NaN while the leg swings.
    force : ndarray, shape (n, 2, 2)
        Force vector (F_x, F_y) of each leg on the body (body weights, or N); zero in swing.
    leg_length : ndarray, shape (n, 2)
        CoM-to-foot distance of each leg in contact (NaN in swing).
    events : tuple of (str, float, int)
        (event name, time, leg) for touchdown, takeoff, liftoff, flight_touchdown, ltp.
    status, message : str
        "ok" if all requested steps completed, else the failing step's status.
    steps_completed : int
        Number of completed steps (LTP to LTP).
    k_hat : float
        Dimensionless stiffness (= rest length l̂0).
    units : str
        "dimensionless" or "SI".
    """

    t: np.ndarray
    state: np.ndarray
    contact: np.ndarray
    foot: np.ndarray
    force: np.ndarray
    leg_length: np.ndarray
    events: tuple
    status: str
    message: str
    steps_completed: int
    k_hat: float
    units: str = "dimensionless"

    @property
    def energy_hat(self) -> np.ndarray:
        """Ê(t) = ŷ + (x̂'² + ŷ'²)/2 + Σ_contact (l̂0 − l̂_i)²/2 (dimensionless trajectories only)."""
        if self.units != "dimensionless":
            raise ValueError("energy_hat is defined for dimensionless trajectories")
        spring = np.where(
            self.contact, (self.k_hat - np.nan_to_num(self.leg_length)) ** 2 / 2.0, 0.0
        )
        s = self.state
        return s[:, 1] + (s[:, 2] ** 2 + s[:, 3] ** 2) / 2.0 + spring.sum(axis=1)

    def to_si(self, scale) -> Trajectory:
        """The same trajectory for a bird with :class:`~pipeline.bslip.units.BirdScale` ``scale``.

        Times in s, positions in m, velocities in m/s, forces in N.
        """
        if self.units != "dimensionless":
            raise ValueError("trajectory is already in SI units")
        state = np.column_stack(
            [scale.length_m(self.state[:, :2]), scale.speed_m_s(self.state[:, 2:])]
        )
        events = tuple((name, float(scale.time_s(t)), leg) for name, t, leg in self.events)
        return Trajectory(
            t=scale.time_s(self.t),
            state=state,
            contact=self.contact.copy(),
            foot=scale.length_m(self.foot),
            force=scale.force_n(self.force),
            leg_length=scale.length_m(self.leg_length),
            events=events,
            status=self.status,
            message=self.message,
            steps_completed=self.steps_completed,
            k_hat=self.k_hat,
            units="SI",
        )

    def to_dict(self) -> dict:
        """JSON-ready dict of lists."""
        return {
            "units": self.units,
            "status": self.status,
            "message": self.message,
            "steps_completed": self.steps_completed,
            "k_hat": self.k_hat,
            "t": self.t.tolist(),
            "state": self.state.tolist(),
            "contact": self.contact.tolist(),
            "foot": np.where(np.isfinite(self.foot), self.foot, np.nan).tolist(),
            "force": self.force.tolist(),
            "events": [{"event": n, "t": t, "leg": leg} for n, t, leg in self.events],
        }


def _dense_eval_many(F, y_old, theta):
    """Vectorized DOP853 dense output: F (n, 7, 4), y_old (n, 4), theta (n,) → (n, 4)."""
    acc = np.zeros_like(y_old)
    th = theta[:, None]
    for i in range(7):
        acc = acc + F[:, 6 - i, :]
        acc = acc * (th if i % 2 == 0 else (1.0 - th))
    return acc + y_old


def simulate(
    initial_state,
    *,
    k_hat,
    policy="aperture",
    phi0_deg=None,
    alpha0_deg=None,
    n_steps=1,
    x_foot=0.0,
    foothold_heights=None,
    allow_flight=True,
    path="fast",
    sample_times=None,
    sample_dt=0.01,
    rtol=None,
    atol=None,
    max_step_time=None,
    max_steps=None,
    max_events=None,
    max_records=20000,
) -> Trajectory:
    """Simulate ``n_steps`` steps (LTP to LTP) from a single-support state.

    Parameters
    ----------
    initial_state : array_like, shape (4,)
        (x̂, ŷ, x̂', ŷ') on the stance leg (leg 0) whose foot is at (``x_foot``,
        ``foothold_heights[0]``); normally an LTP (ŷ' = 0).
    k_hat : float
        Dimensionless stiffness (= rest length l̂0).
    policy, phi0_deg, alpha0_deg :
        Swing-leg policy and its angle (degrees), as in :func:`pipeline.bslip.fixed_point.fixed_point`.
    n_steps : int
        Steps to simulate; stops early at the first failing step.
    foothold_heights : sequence of float, optional
        Ground height of foothold 0 (the initial stance foot), 1 (first touch-down), 2, ...
        (dimensionless); the last value repeats. Default flat ground (0).
    allow_flight : bool
        Whether flight phases may occur (else status flight_not_allowed).
    path : {"fast", "reference"}
    sample_times : array_like, optional
        Times at which to sample (dimensionless, from 0); default a grid of ``sample_dt``.
    rtol, atol, max_step_time, max_steps, max_events : optional
        Integrator options (defaults: ``[solver]`` settings).
    max_records : int
        Capacity of the fast path's step recording per step.

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> from pipeline.bslip.model import ltp_speed
    >>> s0 = [0.0, 4.0209118717, ltp_speed(0.0, 4.0209118717, 10.0, 5.3), 0.0]
    >>> tr = simulate(s0, k_hat=5.3, phi0_deg=65.0, n_steps=2)
    >>> tr.status, tr.steps_completed, [e[0] for e in tr.events][:3]
    ('ok', 2, ['touchdown', 'takeoff', 'ltp'])
    """
    check_option(path, PATHS, name="path")
    code, angle, _ = resolve_policy(policy, phi0_deg, alpha0_deg)
    heights = [0.0] if foothold_heights is None else [float(h) for h in foothold_heights]
    max_step_time = float(solver_option("max_step_time", max_step_time))
    max_events = int(solver_option("max_events", max_events))
    s = np.array(initial_state, dtype=float)
    foot_x = float(x_foot)
    foot_h = heights[0]
    stance_leg = 0
    t_offset = 0.0
    events = []
    segments = []  # (t_start, t_end, evaluator(t) -> (m, 4), cfg (7,), leg of A, leg of B)
    status = C.OK
    completed = 0
    for k in range(int(n_steps)):
        h_next = heights[min(k + 1, len(heights) - 1)]
        rel = s.copy()
        rel[0] -= foot_x
        if path == "fast":
            st, end, ev, segs = _fast_step(
                rel, foot_h, h_next, code, angle, k_hat, allow_flight, rtol, atol,
                max_step_time, max_steps, max_events, max_records,
            )  # fmt: skip
        else:
            st, end, ev, segs = _reference_step(
                rel, foot_h, h_next, code, angle, k_hat, allow_flight, rtol, atol,
                max_step_time, max_events,
            )  # fmt: skip
        # leg identity: A of a segment is the stance leg; a touch-down is by the other leg
        leg_of_foot = {0.0: stance_leg}
        current = stance_leg
        for kind, t_ev, _, aux in ev:
            if kind in (C.EV_TOUCHDOWN, C.EV_FLIGHT_TOUCHDOWN):
                leg_of_foot[float(aux[0])] = 1 - current
                events.append((C.EVENT_NAMES[kind], t_offset + t_ev, 1 - current))
                if kind == C.EV_FLIGHT_TOUCHDOWN:
                    current = 1 - current
            elif kind == C.EV_TAKEOFF:
                events.append((C.EVENT_NAMES[kind], t_offset + t_ev, current))
                current = 1 - current
            elif kind == C.EV_LIFTOFF:
                events.append((C.EVENT_NAMES[kind], t_offset + t_ev, current))
            elif kind == C.EV_LTP:
                events.append((C.EVENT_NAMES[kind], t_offset + t_ev, current))
        for t0, t1, fn, cfg in segs:
            cfg = np.array(cfg, dtype=float)
            leg_a = leg_of_foot.get(float(cfg[1]), -1) if cfg[0] > 0.5 else -1
            leg_b = leg_of_foot.get(float(cfg[4]), -1) if cfg[3] > 0.5 else -1
            cfg[1] += foot_x
            cfg[4] += foot_x
            segments.append((t_offset + t0, t_offset + t1, fn, cfg, leg_a, leg_b, foot_x, t_offset))
        if st != 0:
            status = C.STATUS_NAMES[st]
            t_offset += end[1]
            break
        completed += 1
        stance_leg = current
        s = np.array(end[0], dtype=float)
        s[0] += foot_x
        foot_x = foot_x + float(ev[-1][3][0])
        foot_h = float(ev[-1][3][1])
        t_offset += end[1]
    t_total = t_offset
    if sample_times is None:
        n = max(2, math.floor(t_total / sample_dt + 1e-9) + 1)
        times = np.arange(n) * sample_dt
        times = times[times <= t_total + 1e-12]
    else:
        times = np.asarray(sample_times, dtype=float)
    return _sample(times, segments, k_hat, events, status, completed)


def _fast_step(rel, foot_h, h_next, code, angle, k_hat, allow_flight, rtol, atol, t_max, max_steps, max_events, cap):  # fmt: skip
    rtol = float(solver_option("fast_rtol", rtol))
    atol = float(solver_option("fast_atol", atol))
    max_steps = int(solver_option("max_integrator_steps", max_steps))
    ev_kind = np.zeros(max_events, dtype=np.int64)
    ev_t = np.zeros(max_events)
    ev_state = np.zeros((max_events, 4))
    ev_aux = np.zeros((max_events, 2))
    rec_t0 = np.zeros(cap)
    rec_h = np.zeros(cap)
    rec_y0 = np.zeros((cap, 4))
    rec_F = np.zeros((cap, 7, 4))
    rec_cfg = np.zeros((cap, 8))
    out = np.empty(4)
    st, n_ev, t_end, n_rec = fast.step(
        rel, 0.0, float(foot_h), float(h_next), int(code), float(angle), float(k_hat),
        bool(allow_flight), fast.MODE_MAP, rtol, atol, t_max,
        float(solver_option("max_step_size", None)), max_steps, out, ev_kind, ev_t,
        ev_state, ev_aux, rec_t0, rec_h, rec_y0, rec_F, rec_cfg,
    )  # fmt: skip
    n_ev = min(n_ev, max_events)
    ev = [
        (int(ev_kind[i]), float(ev_t[i]), ev_state[i].copy(), ev_aux[i].copy()) for i in range(n_ev)
    ]
    # group the recorded steps into phases of one contact configuration
    segs = []
    n_rec = min(n_rec, cap)
    i = 0
    while i < n_rec:
        j = i
        while j + 1 < n_rec and np.array_equal(rec_cfg[j + 1, :7], rec_cfg[i, :7]):
            j += 1
        sl = slice(i, j + 1)
        t0s, hs, y0s, Fs = rec_t0[sl].copy(), rec_h[sl].copy(), rec_y0[sl].copy(), rec_F[sl].copy()
        t_end_seg = float(rec_cfg[j, 7])

        def evaluate(t, t0s=t0s, hs=hs, y0s=y0s, Fs=Fs):
            idx = np.clip(np.searchsorted(t0s, t, side="right") - 1, 0, len(t0s) - 1)
            return _dense_eval_many(Fs[idx], y0s[idx], (t - t0s[idx]) / hs[idx])

        segs.append((float(t0s[0]), t_end_seg, evaluate, rec_cfg[i, :7].copy()))
        i = j + 1
    return int(st), (out.copy(), float(t_end)), ev, segs


def _reference_step(rel, foot_h, h_next, code, angle, k_hat, allow_flight, rtol, atol, t_max, max_events):  # fmt: skip
    res = reference.step(
        rel, 0.0, foot_h, h_next, policy_code=code, angle=angle, l0=k_hat,
        allow_flight=allow_flight, mode=0, rtol=float(solver_option("reference_rtol", rtol)),
        atol=float(solver_option("reference_atol", atol)), t_max=t_max, max_events=max_events,
        h_max=float(solver_option("max_step_size", None)), dense=True,
    )  # fmt: skip
    segs = []
    for t0, t1, sol, cfg in res.segments:
        segs.append((t0, t1, (lambda t, sol=sol: np.asarray(sol(t)).T.reshape(-1, 4)), cfg))
    return int(res.status), (res.state, float(res.t_end)), res.events, segs


def _sample(times, segments, k_hat, events, status, completed) -> Trajectory:
    n = len(times)
    state = np.full((n, 4), np.nan)
    contact = np.zeros((n, 2), dtype=bool)
    foot = np.full((n, 2, 2), np.nan)
    force = np.zeros((n, 2, 2))
    length = np.full((n, 2), np.nan)
    for t0, t1, fn, cfg, leg_a, leg_b, foot_x, t_off in segments:
        last = segments[-1][1] == t1
        mask = (times >= t0) & ((times < t1) | (last & (times <= t1)))
        if not mask.any():
            continue
        s = fn(times[mask] - t_off)
        s = np.asarray(s, dtype=float).reshape(-1, 4).copy()
        s[:, 0] += foot_x
        state[mask] = s
        for leg, on, xf, hf in ((leg_a, cfg[0], cfg[1], cfg[2]), (leg_b, cfg[3], cfg[4], cfg[5])):
            if on < 0.5 or leg < 0:
                continue
            dx = s[:, 0] - xf
            dy = s[:, 1] - hf
            ll = np.hypot(dx, dy)
            c = k_hat / ll - 1.0
            contact[mask, leg] = True
            foot[mask, leg, 0] = xf
            foot[mask, leg, 1] = hf
            force[mask, leg, 0] = dx * c
            force[mask, leg, 1] = dy * c
            length[mask, leg] = ll
    return Trajectory(
        t=np.asarray(times, dtype=float),
        state=state,
        contact=contact,
        foot=foot,
        force=force,
        leg_length=length,
        events=tuple(events),
        status=status,
        message=C.STATUS_MESSAGES[status],
        steps_completed=completed,
        k_hat=float(k_hat),
    )


def simulate_fixed_point(result, *, n_steps=1, **options) -> Trajectory:
    """Simulate from the LTP of a :class:`~pipeline.bslip.fixed_point.FixedPointResult`."""
    if not result.ok:
        raise ValueError(f"fixed point has status {result.status!r}")
    speed = ltp_speed(result.x_rel_hat, result.y_hat, result.energy_hat, result.k_hat)
    return simulate(
        [result.x_rel_hat, result.y_hat, speed, 0.0],
        k_hat=result.k_hat,
        policy=result.policy,
        phi0_deg=result.phi0_deg,
        alpha0_deg=result.alpha0_deg,
        n_steps=n_steps,
        path=options.pop("path", result.path),
        **options,
    )
