"""The BSLIP family: leg lengthening, stiffness change and a leg damper over stance.

Dimensionless as the conservative model (Andrada, Rode & Blickhan 2013, sec. 2.2): time
T = 1/ω0, length L = g/ω0², force in body weights, ω0 = √(k/m) with k the stiffness at
touch-down, so the rest length at touch-down is l̂0 = k̂. Each leg i in contact pushes the
CoM along the unit vector e_i = (x̂ − x̂_Fi, ŷ)/l̂_i with

    F̂_i = κ(σ_i) (λ(σ_i) − l̂_i) − ĉ l̂_i',      λ(σ) = k̂ (1 + ε σ),   κ(σ) = 1 + η σ,

σ_i ∈ [0, 1] the leg's stance progress, ĉ = c/(m ω0) the dimensionless damping of a
damper parallel to the spring (c in N s/m), ε the lengthening of the rest length from
touch-down to take-off and η the relative change of stiffness. Two progress laws:

- ``angle`` (default): σ = clip((α − α_TD)/(π − 2 α_TD), 0, 1), α the leg angle with the
  ground on the forward side (90° at midstance), α_TD its value at this leg's touch-down:
  σ runs from 0 at touch-down to 1 at the mirror angle π − α_TD (take-off of a symmetric
  stance).
- ``time``: σ = clip((t̂ − t̂_TD)/τ̂_c, 0, 1), τ̂_c a nominal contact time.

Take-off is where the leg force falls to zero (the ground cannot pull); with ĉ = 0 and
ε = η = 0 that is l̂ = k̂, the conservative model's take-off, and the family is the
conservative BSLIP exactly. Energy: Ê = ŷ + (x̂'² + ŷ'²)/2 + Σ_i κ_i (λ_i − l̂_i)²/2; its rate
is the actuator power κ (λ − l̂) λ' + κ' (λ − l̂)²/2 minus the damper's ĉ l̂'² (summed over
the legs in contact); at a take-off with damping the spring still holds κ (λ − l̂)²/2,
which leaves with the massless leg (the *release* loss).

The leg is memoryless except for its touch-down angle (angle law) or touch-down time
(time law): that memory of the stance leg is the fourth coordinate of the Poincaré
section, see :mod:`pipeline.bslip.family.fast`.

The force law is written once, here, on scalars and compiled (numba); the compiled path
:mod:`pipeline.bslip.family.fast` inlines it, the SciPy path
:mod:`pipeline.bslip.family.reference` calls it from Python.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass

from numba import njit

#: Progress laws of the rest length and stiffness (codes of the compiled kernels).
PROFILE_ANGLE = 0
PROFILE_TIME = 1
PROFILES = {"angle": PROFILE_ANGLE, "time": PROFILE_TIME}

#: Layout of the parameter vector ``p`` of the kernels.
P_K_HAT, P_EPS, P_ETA, P_C_HAT, P_PROFILE, P_TAU = range(6)
N_PARAMS = 6


@dataclass(frozen=True)
class FamilyParams:
    """Parameters of one member of the BSLIP family (all dimensionless).

    Parameters
    ----------
    k_hat : float
        Dimensionless stiffness at touch-down, = rest length at touch-down l̂0.
    epsilon : float
        Rest-length lengthening over stance: λ goes from k̂ at TD to (1 + ε) k̂ at σ = 1.
    eta : float
        Relative stiffness change over stance: κ goes from 1 at TD to 1 + η at σ = 1.
    c_hat : float
        Leg damping c/(m ω0) (a damper parallel to the leg spring).
    profile : str
        ``"angle"`` or ``"time"`` progress law (module docstring).
    tau_hat : float
        Nominal contact time τ̂_c of the ``time`` law (unused by ``angle``).
    """

    k_hat: float
    epsilon: float = 0.0
    eta: float = 0.0
    c_hat: float = 0.0
    profile: str = "angle"
    tau_hat: float = 2.0

    def __post_init__(self):
        if self.profile not in PROFILES:
            raise ValueError(f"profile must be one of {sorted(PROFILES)}, not {self.profile!r}")

    @property
    def conservative(self) -> bool:
        """True when the member is the conservative BSLIP (ε = η = ĉ = 0)."""
        return self.epsilon == 0.0 and self.eta == 0.0 and self.c_hat == 0.0

    def vector(self):
        """The kernels' parameter vector ``p`` (float64, length :data:`N_PARAMS`)."""
        import numpy as np

        p = np.empty(N_PARAMS)
        p[P_K_HAT] = self.k_hat
        p[P_EPS] = self.epsilon
        p[P_ETA] = self.eta
        p[P_C_HAT] = self.c_hat
        p[P_PROFILE] = PROFILES[self.profile]
        p[P_TAU] = self.tau_hat
        return p

    def replace(self, **changes) -> FamilyParams:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)


def leg_angle(x, y, x_foot):
    """Leg angle α with the ground on the forward side (rad), 90° at midstance."""
    return math.pi - math.atan2(y, x - x_foot)


@njit(cache=True)
def progress(t, x, y, u, v, x_foot, t_td, alpha_td, ended, profile, tau):
    """Stance progress σ and its rate dσ/dt̂ of a leg (flat ground, foot at height 0).

    Parameters
    ----------
    t, x, y, u, v : float
        Time and CoM state (x̂, ŷ, x̂', ŷ').
    x_foot, t_td, alpha_td : float
        The leg's foot, touch-down time and touch-down angle (rad).
    ended : bool
        The profile has ended (σ reached 1 at an event): σ = 1. Until then σ is not clipped
        at 1, so that the right-hand side stays smooth up to the event where it ends (an
        integrator step across the kink would be rejected down to rounding size).
    profile : int
        :data:`PROFILE_ANGLE` or :data:`PROFILE_TIME`.
    tau : float
        τ̂_c of the time law.

    Returns
    -------
    sigma, sigma_rate : float
    """
    if ended:
        return 1.0, 0.0
    if profile == PROFILE_TIME:
        s = (t - t_td) / tau
        rate = 1.0 / tau
    else:
        dx = x - x_foot
        span = math.pi - 2.0 * alpha_td
        alpha = math.pi - math.atan2(y, dx)
        s = (alpha - alpha_td) / span
        rate = (y * u - dx * v) / (dx * dx + y * y) / span
    if s <= 0.0:
        return 0.0, 0.0
    return s, rate


@njit(cache=True)
def progress_end(t, x, y, x_foot, t_td, alpha_td, profile, tau):
    """Unclipped progress minus 1: rises through 0 where the leg's profile ends (σ = 1).

    The rest length and stiffness have a kink there; the integrators stop and restart at it
    so that no step straddles the kink (which costs DOP853 rejected steps and accuracy).
    """
    if profile == PROFILE_TIME:
        return (t - t_td) / tau - 1.0
    alpha = math.pi - math.atan2(y, x - x_foot)
    return (alpha - alpha_td) / (math.pi - 2.0 * alpha_td) - 1.0


@njit(cache=True)
def leg_terms(t, x, y, u, v, x_foot, t_td, alpha_td, ended, k_hat, eps, eta, c_hat, profile, tau):
    """Force and power of one stance leg.

    Returns
    -------
    force : float
        F̂ (body weights; positive pushes the CoM away from the foot).
    ex, ey : float
        Unit vector from the foot to the CoM.
    p_act : float
        Actuator power κ (λ − l̂) λ' + κ' (λ − l̂)²/2.
    p_damp : float
        Damper power −ĉ l̂'² (<= 0).
    spring : float
        Spring energy κ (λ − l̂)²/2.
    """
    dx = x - x_foot
    length = math.sqrt(dx * dx + y * y)
    ex = dx / length
    ey = y / length
    rate = ex * u + ey * v
    s, s_rate = progress(t, x, y, u, v, x_foot, t_td, alpha_td, ended, profile, tau)
    kappa = 1.0 + eta * s
    rest = k_hat * (1.0 + eps * s)
    comp = rest - length
    force = kappa * comp - c_hat * rate
    p_act = kappa * comp * (k_hat * eps * s_rate) + 0.5 * eta * s_rate * comp * comp
    p_damp = -c_hat * rate * rate
    spring = 0.5 * kappa * comp * comp
    return force, ex, ey, p_act, p_damp, spring
