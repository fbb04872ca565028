"""The Poincaré map at the lower turning point and the symmetric-orbit residual (paper sec. 2.3.2).

P maps the LTP state (x̂_rel, ŷ) of step i to that of step i+1 at constant energy Ê
(x̂' = GR from the energy, ŷ' = 0). Both integration paths are offered: ``path="fast"``
(compiled, :mod:`pipeline.bslip.fast`) and ``path="reference"`` (scipy,
:mod:`pipeline.bslip.reference`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from pipeline.bslip import constants as C
from pipeline.bslip import fast, reference
from pipeline.bslip.model import ltp_speed
from pipeline.bslip.options import SolverOptions
from pipeline.errors import DataError
from pipeline.validation import check_option

PATHS = ("fast", "reference")


def solver_option(name, value):
    """``value`` if given, else the packaged default ``[solver].name`` (:class:`SolverOptions`)."""
    return getattr(SolverOptions.default(), name) if value is None else value


def resolve_policy(policy, phi0_deg=None, alpha0_deg=None):
    """(policy code, angle in rad, angle in deg) from the user's policy and angle.

    Fixed aperture needs ``phi0_deg`` (aperture between the legs), fixed attack needs
    ``alpha0_deg`` (acute angle of the new leg with the ground at touch-down).
    """
    check_option(policy, C.POLICIES, name="policy")
    if policy == C.POLICY_APERTURE:
        if phi0_deg is None:
            raise DataError(
                "argument", "the aperture policy needs phi0_deg", where="key 'phi0_deg'"
            )
        deg = float(phi0_deg)
        name = "phi0_deg"
    else:
        if alpha0_deg is None:
            raise DataError(
                "argument", "the attack policy needs alpha0_deg", where="key 'alpha0_deg'"
            )
        deg = float(alpha0_deg)
        name = "alpha0_deg"
    if not (0.0 < deg < 180.0):
        raise DataError(
            "argument", f"must be in (0, 180) degrees; got {deg!r}", where=f"key {name!r}"
        )
    return C.POLICY_CODES[policy], math.radians(deg), deg


@dataclass(frozen=True)
class MapResult:
    """One Poincaré-map evaluation.

    Attributes
    ----------
    status, message : str
        "ok" or the failure status (:mod:`pipeline.bslip.constants`), and its explanation.
    x_rel_hat, y_hat : float
        Next LTP state (NaN unless ok); x̂_rel relative to the new stance foot.
    events : tuple of (str, float, tuple)
        (event name, time, state (x̂, ŷ, x̂', ŷ')) in order; the step started at t = 0,
        foot at x̂ = 0.
    grounded_running : bool
        The step was LTP → touch-down while rising → double support → take-off → LTP.
    path : str
        "fast" or "reference".
    """

    status: str
    message: str
    x_rel_hat: float
    y_hat: float
    events: tuple
    grounded_running: bool
    path: str

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        out = asdict(self)
        out["events"] = [
            {"event": name, "t": t, "state": list(state)} for name, t, state in self.events
        ]
        return out


def _event_tuple(kinds, times, states):
    return tuple(
        (C.EVENT_NAMES[int(k)], float(t), tuple(float(v) for v in s))
        for k, t, s in zip(kinds, times, states)
    )


def is_grounded_running_sequence(kinds, td_vy) -> bool:
    """Whether an event sequence is exactly TD (CoM rising) → TO → LTP."""
    return list(kinds) == [C.EV_TOUCHDOWN, C.EV_TAKEOFF, C.EV_LTP] and td_vy > 0.0


def map_raw(x_rel, y, *, energy_hat, k_hat, policy_code, angle, allow_flight=True, path="fast", rtol=None, atol=None, max_step_time=None, max_steps=None, max_events=None, max_step_size=None):  # fmt: skip
    """Low-level map: (status code, (x̂_rel, ŷ) next, event kinds, times, states) for either path."""
    max_step_time = solver_option("max_step_time", max_step_time)
    h_max = float(solver_option("max_step_size", max_step_size))
    max_events = solver_option("max_events", max_events)
    if path == "fast":
        rtol = solver_option("fast_rtol", rtol)
        atol = solver_option("fast_atol", atol)
        max_steps = solver_option("max_integrator_steps", max_steps)
        ev_kind = np.zeros(max_events, dtype=np.int64)
        ev_t = np.zeros(max_events)
        ev_state = np.zeros((max_events, 4))
        ev_aux = np.zeros((max_events, 2))
        out = np.empty(2)
        status, n_ev = fast.poincare_map_nb(
            float(x_rel), float(y), float(energy_hat), int(policy_code), float(angle),
            float(k_hat), bool(allow_flight), float(rtol), float(atol), float(max_step_time),
            h_max, int(max_steps), out, ev_kind, ev_t,
            ev_state, ev_aux,
        )  # fmt: skip
        n = min(n_ev, max_events)
        return int(status), (out[0], out[1]), ev_kind[:n], ev_t[:n], ev_state[:n]
    check_option(path, PATHS, name="path")
    rtol = solver_option("reference_rtol", rtol)
    atol = solver_option("reference_atol", atol)
    speed = ltp_speed(x_rel, y, energy_hat, k_hat)
    if not math.isfinite(speed):
        return C.STATUS_CODES[C.INADMISSIBLE_STATE], (math.nan, math.nan), [], [], []
    res = reference.step(
        [x_rel, y, speed, 0.0], 0.0, 0.0, 0.0, policy_code=policy_code, angle=angle, l0=k_hat,
        allow_flight=allow_flight, mode=0, rtol=rtol, atol=atol, t_max=max_step_time,
        max_events=max_events, h_max=h_max,
    )  # fmt: skip
    kinds = [e[0] for e in res.events]
    times = [e[1] for e in res.events]
    states = [e[2] for e in res.events]
    nxt = (math.nan, math.nan)
    if res.status == 0:
        nxt = (res.state[0] - res.events[-1][3][0], res.state[1])
    return int(res.status), nxt, kinds, times, states


def poincare_map(
    x_rel_hat,
    y_hat,
    *,
    k_hat,
    energy_hat,
    policy="aperture",
    phi0_deg=None,
    alpha0_deg=None,
    allow_flight=True,
    path="fast",
    rtol=None,
    atol=None,
    max_step_time=None,
    max_steps=None,
    max_events=None,
    max_step_size=None,
) -> MapResult:
    """Poincaré map P: LTP state (x̂_rel, ŷ) → next single-support LTP state (paper sec. 2.3.2).

    Parameters
    ----------
    x_rel_hat, y_hat : float
        LTP state: CoM x relative to the stance foot, CoM height (dimensionless, flat ground).
    k_hat : float
        Dimensionless stiffness k̂ = leg rest length l̂0.
    energy_hat : float
        Dimensionless energy Ê; fixes x̂' = GR at the LTP (ŷ' = 0).
    policy : {"aperture", "attack"}
        Swing-leg policy; give ``phi0_deg`` (aperture) or ``alpha0_deg`` (attack).
    allow_flight : bool
        Whether flight phases may occur (Newton's iterates need them; default True).
    path : {"fast", "reference"}
        Compiled path or scipy reference.
    rtol, atol, max_step_time, max_steps, max_events, max_step_size : optional
        Integrator tolerances, time bound, budgets and largest step (defaults: ``[solver]``
        settings).

    Returns
    -------
    MapResult

    Examples
    --------
    >>> r = poincare_map(0.0, 4.0209, k_hat=5.3, energy_hat=10.0, phi0_deg=65.0)
    >>> r.status, r.grounded_running
    ('ok', True)
    """
    code, angle, _ = resolve_policy(policy, phi0_deg, alpha0_deg)
    status, nxt, kinds, times, states = map_raw(
        x_rel_hat, y_hat, energy_hat=energy_hat, k_hat=k_hat, policy_code=code, angle=angle,
        allow_flight=allow_flight, path=path, rtol=rtol, atol=atol, max_step_time=max_step_time,
        max_steps=max_steps, max_events=max_events, max_step_size=max_step_size,
    )  # fmt: skip
    name = C.STATUS_NAMES[status]
    gr = status == 0 and is_grounded_running_sequence(kinds, states[0][3] if len(states) else -1.0)
    return MapResult(
        status=name,
        message=C.STATUS_MESSAGES[name],
        x_rel_hat=float(nxt[0]),
        y_hat=float(nxt[1]),
        events=_event_tuple(kinds, times, states),
        grounded_running=bool(gr),
        path=path,
    )


@dataclass(frozen=True)
class ResidualResult:
    """Symmetric-orbit residual r(ŷ) = ŷ' at the double-support midpoint.

    ``status`` "ok" means the midpoint was reached; ``rising`` whether the CoM rose at
    touch-down (required for grounded running). ``residual`` is NaN unless ok.
    """

    status: str
    message: str
    residual: float
    rising: bool
    path: str

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)


def symmetric_residual(
    y_hat,
    *,
    k_hat,
    energy_hat,
    policy="aperture",
    phi0_deg=None,
    alpha0_deg=None,
    path="fast",
    rtol=None,
    atol=None,
    max_step_time=None,
    max_steps=None,
) -> ResidualResult:
    """r(ŷ) = ŷ' when the CoM passes the midpoint between the feet in double support.

    Starts at the LTP (x̂_rel = 0, ŷ). By time-reversal and mirror symmetry of the
    equations, a step from (0, ŷ) is a symmetric fixed point of P exactly when
    r(ŷ) = 0, provided the sequence up to there is LTP → TD (rising) → double support.
    Cheaper than P (half a step) and one-dimensional: the map scans root-find on it.

    Examples
    --------
    >>> r = symmetric_residual(4.0209, k_hat=5.3, energy_hat=10.0, phi0_deg=65.0)
    >>> r.status, r.rising, abs(r.residual) < 1e-3
    ('ok', True, True)
    """
    code, angle, _ = resolve_policy(policy, phi0_deg, alpha0_deg)
    max_step_time = solver_option("max_step_time", max_step_time)
    if path == "fast":
        rtol = solver_option("fast_rtol", rtol)
        atol = solver_option("fast_atol", atol)
        max_steps = solver_option("max_integrator_steps", max_steps)
        n = 8
        status, value, rising = fast.symmetric_residual_nb(
            float(y_hat), float(energy_hat), code, angle, float(k_hat), float(rtol), float(atol),
            float(max_step_time), float(solver_option("max_step_size", None)), int(max_steps),
            np.zeros(n, dtype=np.int64), np.zeros(n),
            np.zeros((n, 4)), np.zeros((n, 2)),
        )  # fmt: skip
    else:
        check_option(path, PATHS, name="path")
        rtol = solver_option("reference_rtol", rtol)
        atol = solver_option("reference_atol", atol)
        speed = ltp_speed(0.0, y_hat, energy_hat, k_hat)
        if not math.isfinite(speed):
            status, value, rising = C.STATUS_CODES[C.INADMISSIBLE_STATE], math.nan, False
        else:
            res = reference.step(
                [0.0, y_hat, speed, 0.0], 0.0, 0.0, 0.0, policy_code=code, angle=angle,
                l0=k_hat, allow_flight=False, mode=1, rtol=rtol, atol=atol,
                t_max=max_step_time, h_max=solver_option("max_step_size", None),
            )  # fmt: skip
            status = res.status
            value = res.state[3] if status == 0 else math.nan
            rising = bool(
                status == 0 and res.events[0][0] == C.EV_TOUCHDOWN and res.events[0][2][3] > 0
            )
    name = C.STATUS_NAMES[int(status)]
    return ResidualResult(
        status=name,
        message=C.STATUS_MESSAGES[name],
        residual=float(value),
        rising=bool(rising),
        path=path,
    )
