"""Poincaré map of the BSLIP family on the section (x̂_rel, ŷ, x̂', m) at the LTP.

With energy injected by lengthening and removed by damping, the energy is no longer a
parameter of the section: the forward speed x̂' is a state. The fourth coordinate m is the
stance leg's memory (its touch-down angle, angle law; its time since touch-down, time law;
:mod:`pipeline.bslip.family.model`); with ε = η = 0 it does not act.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.bslip import constants as C
from pipeline.bslip.family import fast as F
from pipeline.bslip.family import reference as R
from pipeline.bslip.family.model import FamilyParams

#: Tolerances of the two paths (the conservative solver's, docs/bslip.md): the fast path
#: one decade tighter in rtol, both capped at step 0.1 so that no event crosses zero twice
#: inside one step unseen.
FAST_RTOL = 1e-11
REFERENCE_RTOL = 1e-10
ATOL = 1e-12
T_MAX = 30.0
H_MAX = 0.1
MAX_STEPS = 20_000  # a grounded step takes ~20–60 accepted steps
MAX_EVENTS = 16

#: The grounded-running sequence of one step.
GROUNDED_SEQUENCE = (C.EV_TOUCHDOWN, C.EV_TAKEOFF, C.EV_LTP)


def policy_angle(policy: str, angle_deg: float) -> tuple[int, float]:
    """(policy code, angle in rad) of ``policy`` ``"aperture"`` (φ0) or ``"attack"`` (α0)."""
    if policy not in C.POLICY_CODES:
        raise ValueError(f"policy must be one of {C.POLICIES}, not {policy!r}")
    return C.POLICY_CODES[policy], math.radians(angle_deg)


@dataclass
class FamilyMapResult:
    """One application of the map.

    ``status`` (name, :data:`pipeline.bslip.constants.STATUS_NAMES`), ``z`` the next section
    state (x̂_rel, ŷ, x̂', m) (NaN unless ok), ``events`` (kinds), ``event_times``,
    ``event_states`` (x̂, ŷ, x̂', ŷ', W_act, W_damp) at each event,
    ``work_actuator``, ``work_damper`` (≤ 0), ``released`` (spring energy left with the
    leg at take-off), ``energy_start`` and ``energy_end`` (Ê at the two LTPs).
    """

    status: str
    z: np.ndarray
    events: tuple
    event_times: tuple
    event_states: tuple
    work_actuator: float
    work_damper: float
    released: float
    energy_start: float
    energy_end: float

    @property
    def grounded_running(self) -> bool:
        """The step was LTP → TD → TO → LTP: no flight, one double support."""
        return self.status == C.OK and tuple(self.events) == GROUNDED_SEQUENCE

    @property
    def energy_balance_error(self) -> float:
        """Ê_end − Ê_start − (W_act + W_damp − released): zero up to the integration error."""
        return (
            self.energy_end
            - self.energy_start
            - (self.work_actuator + self.work_damper - self.released)
        )


class FastMap:
    """The compiled map with preallocated buffers: ``FastMap(params, policy, angle_deg)(z)``."""

    def __init__(self, params: FamilyParams, policy: str, angle_deg: float, *, rtol=FAST_RTOL):
        self.params = params
        self.p = params.vector()
        self.policy_code, self.angle = policy_angle(policy, angle_deg)
        self.rtol = rtol
        self.out = np.empty(4)
        self.account = np.empty(F.N_ACCOUNT)
        self.ev_kind = np.zeros(MAX_EVENTS, dtype=np.int64)
        self.ev_t = np.zeros(MAX_EVENTS)
        self.ev_state = np.zeros((MAX_EVENTS, F.N_STATE))

    def raw(self, z) -> tuple[int, int]:
        """Status code and number of events; next state in ``self.out``."""
        return F.poincare_map_nb(
            np.asarray(z, dtype=float), self.p, self.policy_code, self.angle, self.rtol, ATOL,
            T_MAX, H_MAX, MAX_STEPS, self.out, self.account, self.ev_kind, self.ev_t,
            self.ev_state,
        )  # fmt: skip

    def __call__(self, z) -> FamilyMapResult:
        status, n_ev = self.raw(z)
        n = min(n_ev, MAX_EVENTS)
        e_end = math.nan
        if status == F.OK:
            e_end = _ltp_energy(self.out, self.p)
        return FamilyMapResult(
            status=C.STATUS_NAMES[status],
            z=self.out.copy(),
            events=tuple(int(k) for k in self.ev_kind[:n]),
            event_times=tuple(float(t) for t in self.ev_t[:n]),
            event_states=tuple(self.ev_state[i].copy() for i in range(n)),
            work_actuator=float(self.account[0]),
            work_damper=float(self.account[1]),
            released=float(self.account[2]),
            energy_start=float(self.account[3]),
            energy_end=e_end,
        )


def _ltp_energy(z, p) -> float:
    """Ê at a section state z (single support, ŷ' = 0, stance foot at 0)."""
    s = np.array([z[0], z[1], z[2], 0.0, 0.0, 0.0])
    c = np.zeros(8)
    F.set_stance(s, p, c, z[3])
    return float(F.energy(0.0, s, p, c))


def ltp_energy(z, params: FamilyParams) -> float:
    """Ê = ŷ + x̂'²/2 + κ (λ − l̂)²/2 at the section state ``z`` (an LTP)."""
    return _ltp_energy(np.asarray(z, dtype=float), params.vector())


def reference_map(
    z, params: FamilyParams, policy: str, angle_deg: float, *, rtol=REFERENCE_RTOL, dense=False
) -> tuple[FamilyMapResult, R.ReferenceStep]:
    """The map on the scipy reference path; returns the result and the raw step."""
    code, angle = policy_angle(policy, angle_deg)
    st = R.step(
        z, params, policy_code=code, angle=angle, rtol=rtol, atol=ATOL, t_max=T_MAX,
        h_max=H_MAX, max_events=MAX_EVENTS, dense=dense,
    )  # fmt: skip
    e_end = ltp_energy(st.z_next, params) if st.status == F.OK else math.nan
    res = FamilyMapResult(
        status=C.STATUS_NAMES[st.status],
        z=st.z_next.copy(),
        events=tuple(e[0] for e in st.events),
        event_times=tuple(float(e[1]) for e in st.events),
        event_states=tuple(np.asarray(e[2]).copy() for e in st.events),
        work_actuator=float(st.account[0]),
        work_damper=float(st.account[1]),
        released=float(st.account[2]),
        energy_start=float(st.account[3]),
        energy_end=e_end,
    )
    return res, st


def poincare_map(
    z, params: FamilyParams, *, policy: str = "aperture", angle_deg: float, path: str = "fast"
) -> FamilyMapResult:
    """P(z) of the family from the section state z = (x̂_rel, ŷ, x̂', m).

    Parameters
    ----------
    z : array_like, shape (4,)
        x̂_rel (CoM relative to the stance foot), ŷ, x̂' at an LTP, and m (rad or time).
    params : FamilyParams
    policy : str
        ``"aperture"`` (``angle_deg`` = φ0) or ``"attack"`` (``angle_deg`` = α0).
    path : str
        ``"fast"`` (numba) or ``"reference"`` (scipy).
    """
    if path == "fast":
        return FastMap(params, policy, angle_deg)(z)
    if path == "reference":
        return reference_map(z, params, policy, angle_deg)[0]
    raise ValueError(f"path must be 'fast' or 'reference', not {path!r}")
