"""Steps to fall after a step-down/step-up (or step-up/step-down) from a BSLIP fixed point.

The paper's large-perturbation experiment (Andrada et al. 2013, sec. 2.3.2 "steps to
fall", results sec. 3.2, Fig. 3C and Fig. 5): start at a symmetric fixed point's LTP,
displace the ground of the next foothold(s) by h = 0.1·l̂0 (down then back up, or up
then back down, so that the energy on level ground is the same before and after),
and count the steps until the model falls, stopping at 50. The open rules are
:class:`pipeline.perturb.rules.Rules`; the compiled run is
:func:`pipeline.perturb.kernel.run_perturbation_nb`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.bslip.fast import ltp_speed
from pipeline.bslip.fixed_point import fixed_point
from pipeline.bslip.options import SolverOptions
from pipeline.perturb import kernel as K
from pipeline.perturb.rules import (
    FALL_REASONS,
    ORDERS,
    Rules,
    foothold_heights,
    perturbation_height,
    rules_from_settings,
)
from pipeline.settings import default_settings
from pipeline.validation import check_option, check_range

POLICIES = ("aperture", "attack")


@dataclass(frozen=True)
class RunOptions:
    """Integration options of a run.

    Attributes
    ----------
    rtol, atol : float
        DOP853 tolerances (``[perturb] integrator_rtol/atol``; the paper used ode45 at 1e-9/1e-10).
    max_step_time : float
        Dimensionless time allowed per step (``[solver] max_step_time``).
    max_step_size : float
        Largest integrator step (``[solver] max_step_size``).
    max_integrator_steps : int
        Integrator step budget of one contact phase (``[solver] max_integrator_steps``).
    max_events : int
        Phase changes allowed within one step (``[solver] max_events``).

    A field not given takes the packaged settings' value.
    """

    rtol: float = field(default_factory=lambda: _packaged_run_options()["rtol"])
    atol: float = field(default_factory=lambda: _packaged_run_options()["atol"])
    max_step_time: float = field(default_factory=lambda: _packaged_run_options()["max_step_time"])
    max_step_size: float = field(default_factory=lambda: _packaged_run_options()["max_step_size"])
    max_integrator_steps: int = field(
        default_factory=lambda: _packaged_run_options()["max_integrator_steps"]
    )
    max_events: int = field(default_factory=lambda: _packaged_run_options()["max_events"])

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any]) -> RunOptions:
        """From a settings object (``settings["perturb"]`` and ``settings["solver"]``)."""
        perturb = settings["perturb"]
        solver = SolverOptions.from_settings(settings)
        return cls(
            rtol=float(perturb["integrator_rtol"]),
            atol=float(perturb["integrator_atol"]),
            max_step_time=float(solver.max_step_time),
            max_step_size=float(solver.max_step_size),
            max_integrator_steps=int(solver.max_integrator_steps),
            max_events=int(solver.max_events),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "rtol": self.rtol,
            "atol": self.atol,
            "max_step_time": self.max_step_time,
            "max_step_size": self.max_step_size,
            "max_integrator_steps": self.max_integrator_steps,
            "max_events": self.max_events,
        }


@functools.cache
def _packaged_run_options() -> dict[str, Any]:
    # every field passed, so no default is needed to build this one
    return RunOptions.from_settings(default_settings()).to_dict()


@dataclass(frozen=True)
class RunRecord:
    """Event log and integrator records of one run, for plots and the animation.

    Attributes
    ----------
    event_kind : ndarray of int, shape (n_events,)
        :data:`pipeline.perturb.kernel` ``EV_*`` codes.
    event_time : ndarray, shape (n_events,)
        Dimensionless time of each event.
    event_state : ndarray, shape (n_events, 4)
        (x̂, ŷ, x̂', ŷ') at each event.
    event_aux : ndarray, shape (n_events, 2)
        Touch-downs: the new foot (x̂, ground height); take-off: the new stance foot;
        LTP: the stance foot; lift-off: (α, dα/dt) of the stance leg; step: (steps, footholds).
    rec_t0, rec_h : ndarray, shape (n_rec,)
        Start and size of every accepted integrator step.
    rec_y0 : ndarray, shape (n_rec, 4)
        State at each record's start.
    rec_F : ndarray, shape (n_rec, 7, 4)
        DOP853 dense-output coefficients.
    rec_cfg : ndarray, shape (n_rec, 8)
        Contacts (A on, x_A, h_A, B on, x_B, h_B, l̂0) and the record's end time.
    """

    event_kind: np.ndarray
    event_time: np.ndarray
    event_state: np.ndarray
    event_aux: np.ndarray
    rec_t0: np.ndarray
    rec_h: np.ndarray
    rec_y0: np.ndarray
    rec_F: np.ndarray
    rec_cfg: np.ndarray

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """State and contact configuration at the given times (dense output, no re-integration).

        Parameters
        ----------
        times : ndarray, shape (n,)
            Dimensionless times inside the run.

        Returns
        -------
        states : ndarray, shape (n, 4)
            (x̂, ŷ, x̂', ŷ').
        contacts : ndarray, shape (n, 7)
            (A on, x_A, h_A, B on, x_B, h_B, l̂0) at each time.
        """
        times = np.asarray(times, dtype=float)
        index = np.clip(
            np.searchsorted(self.rec_t0, times, side="right") - 1, 0, len(self.rec_t0) - 1
        )
        theta = (times - self.rec_t0[index]) / self.rec_h[index]
        theta = np.clip(
            theta, 0.0, (self.rec_cfg[index, 7] - self.rec_t0[index]) / self.rec_h[index]
        )
        F = self.rec_F[index]  # (n, 7, 4)
        acc = np.zeros((len(times), 4))
        for i in range(7):
            acc = acc + F[:, 6 - i, :]
            acc = acc * (theta[:, None] if i % 2 == 0 else (1.0 - theta)[:, None])
        return acc + self.rec_y0[index], self.rec_cfg[index, :7]


@dataclass(frozen=True)
class PerturbationResult:
    """Outcome of one steps-to-fall run.

    Attributes
    ----------
    status : str
        "ok" when the run was made; otherwise the fixed-point search's failure status
        (then the counts are None).
    steps : int or None
        Steps completed (under ``rules.step_rule``), at most ``rules.max_steps``.
    fall_reason : str or None
        Why the run ended (:data:`pipeline.perturb.rules.FALL_REASONS`); None if it
        reached the cap.
    first_flight_step : int or None
        The step (1-based) in which the first flight phase began; None if none.
    first_flight_in_perturbation : bool
        The first flight began before the model touched down on the first level foothold
        after the displaced ones.
    flights : int
        Flight phases in the run.
    footholds : int
        Touch-downs made (0: the swing leg never reached the ground).
    time : float
        Dimensionless duration of the run.
    k_hat, energy_hat : float
    policy : str
    angle_deg : float
        φ0 (aperture) or α0 (attack), degrees.
    order : str
    height_fraction : float
        h / l̂0.
    y_hat, x_rel_hat : float
        The start (fixed point) state.
    rules, options : dict
    record : RunRecord or None
        Event log and trajectory records, when asked for.
    """

    status: str
    steps: int | None
    fall_reason: str | None
    first_flight_step: int | None
    first_flight_in_perturbation: bool
    flights: int
    footholds: int
    time: float
    k_hat: float
    energy_hat: float
    policy: str
    angle_deg: float
    order: str
    height_fraction: float
    y_hat: float
    x_rel_hat: float
    rules: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    record: RunRecord | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN as None, no record)."""
        angle_key = "phi0_deg" if self.policy == "aperture" else "alpha0_deg"
        out = {
            "status": self.status,
            "steps": self.steps,
            "fall_reason": self.fall_reason,
            "first_flight_step": self.first_flight_step,
            "first_flight_in_perturbation": self.first_flight_in_perturbation,
            "flights": self.flights,
            "footholds": self.footholds,
            "time": self.time,
            "k_hat": self.k_hat,
            "energy_hat": self.energy_hat,
            "policy": self.policy,
            angle_key: self.angle_deg,
            "order": self.order,
            "height_fraction": self.height_fraction,
            "y_hat": self.y_hat,
            "x_rel_hat": self.x_rel_hat,
            "rules": self.rules,
            "options": self.options,
        }
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in out.items()
        }


def _empty_logs():
    return (
        np.zeros(0, dtype=np.int64),
        np.zeros(0),
        np.zeros((0, 4)),
        np.zeros((0, 2)),
        np.zeros(0),
        np.zeros(0),
        np.zeros((0, 4)),
        np.zeros((0, 7, 4)),
        np.zeros((0, 8)),
    )


def _record_logs(max_steps: int, max_events: int):
    n_events = max_steps * (max_events + 3) + 8
    n_rec = max_steps * 400 + 400
    return (
        np.zeros(n_events, dtype=np.int64),
        np.zeros(n_events),
        np.zeros((n_events, 4)),
        np.zeros((n_events, 2)),
        np.zeros(n_rec),
        np.zeros(n_rec),
        np.zeros((n_rec, 4)),
        np.zeros((n_rec, 7, 4)),
        np.zeros((n_rec, 8)),
    )


def run_from_state(
    x_rel_hat: float,
    y_hat: float,
    *,
    k_hat: float,
    energy_hat: float,
    policy: str,
    angle_rad: float,
    order: str,
    height_fraction: float,
    rules: Rules,
    options: RunOptions,
    record: bool = False,
) -> PerturbationResult:
    """One steps-to-fall run from the LTP (x̂_rel, ŷ) on level ground (sec. 2.3.2).

    Parameters
    ----------
    x_rel_hat, y_hat : float
        Start at the LTP: CoM ahead of the stance foot by x̂_rel, height ŷ (dimensionless).
    k_hat, energy_hat : float
        Dimensionless stiffness (= leg rest length l̂0) and energy Ê; x̂' = GR from Ê.
    policy : {"aperture", "attack"}
    angle_rad : float
        φ0 or α0 (radians).
    order : {"down-up", "up-down"}
    height_fraction : float
        h / l̂0 (paper: 0.1), or h in length units if ``rules.height_reference`` is
        ``"length_unit"``; 0 runs the unperturbed orbit.
    rules : Rules
    options : RunOptions
    record : bool
        Keep the event log and the integrator records (for the animation).

    Returns
    -------
    PerturbationResult
    """

    check_option(policy, POLICIES, name="policy")
    check_option(order, ORDERS, name="order")
    check_range(height_fraction, name="height_fraction", low=0.0, high=1.0)
    heights = foothold_heights(perturbation_height(height_fraction, k_hat, rules), order, rules)
    speed = ltp_speed(x_rel_hat, y_hat, energy_hat, k_hat)
    state = np.array([x_rel_hat, y_hat, speed, 0.0])
    out = np.zeros(K.N_OUT, dtype=np.int64)
    logs = _record_logs(rules.max_steps, options.max_events) if record else _empty_logs()
    end_time = K.run_perturbation_nb(
        state, heights, 0 if policy == "aperture" else 1, float(angle_rad), float(k_hat),
        int(rules.max_steps), *rules.codes(), float(options.rtol), float(options.atol),
        float(options.max_step_time), float(options.max_step_size), int(options.max_integrator_steps), int(options.max_events),
        out, *logs,
    )  # fmt: skip
    reason = FALL_REASONS[out[K.OUT_REASON]]
    last_displaced = rules.first_displaced_foothold + rules.displaced_footholds - 1
    first_flight = int(out[K.OUT_FIRST_FLIGHT_STEP])
    in_perturbation = bool(
        first_flight > 0
        and height_fraction > 0
        and 0 < out[K.OUT_FIRST_FLIGHT_FOOTHOLD] <= last_displaced + 1
    )
    run_record = None
    if record:
        n_ev = min(int(out[K.OUT_EVENTS]), len(logs[0]))
        n_rec = int(out[K.OUT_RECORDS])
        run_record = RunRecord(
            logs[0][:n_ev].copy(), logs[1][:n_ev].copy(), logs[2][:n_ev].copy(), logs[3][:n_ev].copy(),
            logs[4][:n_rec].copy(), logs[5][:n_rec].copy(), logs[6][:n_rec].copy(),
            logs[7][:n_rec].copy(), logs[8][:n_rec].copy(),
        )  # fmt: skip
    return PerturbationResult(
        status="ok",
        steps=int(out[K.OUT_STEPS]),
        fall_reason=reason or None,
        first_flight_step=first_flight if first_flight > 0 else None,
        first_flight_in_perturbation=in_perturbation,
        flights=int(out[K.OUT_FLIGHTS]),
        footholds=int(out[K.OUT_FOOTHOLDS]),
        time=float(end_time),
        k_hat=float(k_hat),
        energy_hat=float(energy_hat),
        policy=policy,
        angle_deg=math.degrees(angle_rad),
        order=order,
        height_fraction=float(height_fraction),
        y_hat=float(y_hat),
        x_rel_hat=float(x_rel_hat),
        rules=rules.to_dict(),
        options=options.to_dict(),
        record=run_record,
    )


def steps_to_fall(
    k_hat: float,
    *,
    energy_hat: float,
    phi0_deg: float | None = None,
    alpha0_deg: float | None = None,
    policy: str = "aperture",
    order: str = "down-up",
    height_fraction: float = 0.1,
    rules: Rules | None = None,
    options: RunOptions | None = None,
    fixed_point_options: Mapping[str, Any] | None = None,
    record: bool = False,
) -> PerturbationResult:
    """Find the fixed point at (k̂, φ0 | α0, Ê) and run the steps-to-fall experiment from it.

    Parameters
    ----------
    k_hat : float
        Dimensionless stiffness = leg rest length l̂0.
    energy_hat : float
        Dimensionless energy Ê.
    phi0_deg, alpha0_deg : float
        Aperture angle (policy "aperture") or angle of attack (policy "attack"), degrees.
    policy : {"aperture", "attack"}
    order : {"down-up", "up-down"}
    height_fraction : float
        Level change h / l̂0 (paper: 0.1).
    rules : Rules, optional
        The experiment's open rules (default: the packaged ``[perturb]`` settings).
    options : RunOptions, optional
        Integration options (default: from the packaged settings).
    fixed_point_options : mapping, optional
        Keywords for :func:`pipeline.bslip.fixed_point.fixed_point` (``options``: a
        :class:`pipeline.bslip.options.SolverOptions`).
    record : bool
        Keep the trajectory (for the animation).

    Returns
    -------
    PerturbationResult
        ``status`` is the fixed point's status; counts are None where there is none.

    Examples
    --------
    >>> r = steps_to_fall(5.3, energy_hat=10.0, phi0_deg=65.0, height_fraction=0.0)
    >>> r.status, r.steps, r.fall_reason
    ('ok', 50, None)
    """

    check_option(policy, POLICIES, name="policy")
    if rules is None or options is None:
        defaults = default_settings()
        rules = rules or rules_from_settings(defaults["perturb"])
        options = options or RunOptions.from_settings(defaults)
    if policy == "aperture":
        if phi0_deg is None:
            check_range(None, name="phi0_deg")
        angle_deg = float(phi0_deg)
        angle = {"phi0_deg": angle_deg}
    else:
        if alpha0_deg is None:
            check_range(None, name="alpha0_deg")
        angle_deg = float(alpha0_deg)
        angle = {"alpha0_deg": angle_deg}
    fp = fixed_point(
        k_hat, energy_hat=energy_hat, policy=policy, **angle, **dict(fixed_point_options or {})
    )
    if not fp.ok:
        return PerturbationResult(
            status=fp.status, steps=None, fall_reason=None, first_flight_step=None,
            first_flight_in_perturbation=False, flights=0, footholds=0, time=math.nan,
            k_hat=float(k_hat), energy_hat=float(energy_hat), policy=policy, angle_deg=angle_deg,
            order=order, height_fraction=float(height_fraction), y_hat=math.nan, x_rel_hat=math.nan,
            rules=rules.to_dict(), options=options.to_dict(),
        )  # fmt: skip
    return run_from_state(
        fp.x_rel_hat,
        fp.y_hat,
        k_hat=k_hat,
        energy_hat=energy_hat,
        policy=policy,
        angle_rad=math.radians(angle_deg),
        order=order,
        height_fraction=height_fraction,
        rules=rules,
        options=options,
        record=record,
    )
