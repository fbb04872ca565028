"""Status strings, policy codes, event kinds and physical constants of the BSLIP solver.

Solver failures are statuses on result objects, never exceptions (see
``docs/bslip.md``). The compiled kernels return small integers; :data:`STATUS_NAMES`
maps them to the strings users see. Every status below is reached by a
constructed case in ``tests/bslip``.
"""

from __future__ import annotations

#: Standard gravity used for every SI conversion (m/s²).
from pipeline.constants import GRAVITY_M_S2  # noqa: F401 (re-exported)

# --- swing-leg policies -------------------------------------------------------------
#: Fixed aperture angle φ0 between the stance leg and the swing leg (the quails' policy).
POLICY_APERTURE = "aperture"
#: Fixed angle of attack α0 of the swing leg with the ground (the literature's policy).
POLICY_ATTACK = "attack"
POLICIES = (POLICY_APERTURE, POLICY_ATTACK)
POLICY_CODES = {POLICY_APERTURE: 0, POLICY_ATTACK: 1}

# --- statuses -----------------------------------------------------------------------
OK = "ok"
#: The CoM reached the ground (ŷ <= foothold height) or the forward speed reversed (x̂' <= 0).
FALL = "fall"
#: A flight phase (both legs unloaded) began where none was allowed.
FLIGHT_NOT_ALLOWED = "flight_not_allowed"
#: The swing leg did not touch down within ``max_step_time`` (dimensionless time).
NO_TOUCHDOWN = "no_touchdown"
#: Touch-down cannot happen: at the LTP the swing foot is already on the far side of
#: the ground (fixed aperture: below it; fixed attack: above it, so it can never rise
#: through ground level while the CoM rises).
TOUCHDOWN_IMPOSSIBLE = "touchdown_impossible"
#: At touch-down the new leg would lengthen at once, i.e. the spring would pull.
TENSION_AT_TOUCHDOWN = "tension_at_touchdown"
#: The integrator failed (step size underflow, step budget exhausted, non-finite state).
INTEGRATION_FAILURE = "integration_failure"
#: No single-support lower turning point within ``max_step_time`` or ``max_events``.
NO_LTP = "no_ltp"
#: The leading leg reached its rest length (unloaded) during double support.
LEADING_LEG_UNLOADED = "leading_leg_unloaded"
#: Symmetric residual only: take-off or an LTP came before the CoM passed the midpoint
#: between the feet in double support.
NO_MIDPOINT = "no_midpoint"
#: The start state cannot start a step: negative kinetic energy at the LTP, a stance leg
#: longer than its rest length, ŷ at or below the ground, or x̂' <= 0. (A state with
#: ŷ' = 0 but vertical force below body weight is allowed: the map stays defined for
#: Newton's iterates; the fixed-point acceptance checks ψ > 1.)
INADMISSIBLE_STATE = "inadmissible_state"
#: Fixed-point search: Newton-Raphson did not converge from any of the seeds.
NEWTON_DIVERGED = "newton_diverged"
#: Fixed-point search: Newton converged, but no orbit was pure grounded running
#: (LTP -> TD while rising -> double support -> TO -> LTP, no flight, ψ > 1, closure <= 1e-8).
NOT_GROUNDED_RUNNING = "not_grounded_running"
#: Fixed-point search: 2Ê - 2k̂ + 1 <= 0, so no LTP height satisfies conditions I and II.
NO_ADMISSIBLE_LTP = "no_admissible_ltp"
#: Fixed point at a given GR: no energy in the searched range gives a fixed point with that GR.
GR_NOT_REACHED = "gr_not_reached"

# Integer codes returned by the compiled kernels (and the reference path, for parity).
STATUS_NAMES = (
    OK,
    FALL,
    FLIGHT_NOT_ALLOWED,
    NO_TOUCHDOWN,
    TOUCHDOWN_IMPOSSIBLE,
    TENSION_AT_TOUCHDOWN,
    INTEGRATION_FAILURE,
    NO_LTP,
    LEADING_LEG_UNLOADED,
    NO_MIDPOINT,
    INADMISSIBLE_STATE,
)
STATUS_CODES = {name: code for code, name in enumerate(STATUS_NAMES)}

STATUS_MESSAGES = {
    OK: "step completed",
    FALL: "the CoM reached the ground or the forward speed reversed",
    FLIGHT_NOT_ALLOWED: "the stance leg reached its rest length in single support (flight) but flight is not allowed",
    NO_TOUCHDOWN: "the swing leg did not touch down within max_step_time",
    TOUCHDOWN_IMPOSSIBLE: "the touch-down condition cannot be met from this state (swing foot on the wrong side of the ground)",
    TENSION_AT_TOUCHDOWN: "at touch-down the new leg would lengthen at once (spring in tension)",
    INTEGRATION_FAILURE: "the integrator failed (step too small, step budget exhausted or non-finite state)",
    NO_LTP: "no single-support lower turning point within max_step_time or max_events",
    LEADING_LEG_UNLOADED: "the leading leg reached its rest length during double support",
    NO_MIDPOINT: "take-off or an LTP came before the CoM passed the midpoint between the feet",
    INADMISSIBLE_STATE: "the start state cannot start a step (kinetic energy < 0, leg longer than rest length, CoM at the ground, or no forward speed)",
    NEWTON_DIVERGED: "Newton-Raphson did not converge from any seed",
    NOT_GROUNDED_RUNNING: "Newton converged, but no orbit was pure grounded running",
    NO_ADMISSIBLE_LTP: "no LTP height satisfies psi > 1 and positive kinetic energy (2E - 2k + 1 <= 0)",
    GR_NOT_REACHED: "no energy in the searched range gives a fixed point with this GR",
}

# --- events ---------------------------------------------------------------------------
EV_TOUCHDOWN = 1  # swing leg touches down from single support -> double support
EV_TAKEOFF = 2  # hind leg reaches rest length in double support -> single support
EV_LIFTOFF = 3  # single-support leg reaches rest length -> flight
EV_FLIGHT_TOUCHDOWN = 4  # leading foot reaches the ground in flight -> single support
EV_LTP = 5  # single-support lower turning point (ŷ' crosses 0 upwards): end of a step
EV_MIDPOINT = 6  # CoM passes the midpoint between the feet in double support
EVENT_NAMES = {
    EV_TOUCHDOWN: "touchdown",
    EV_TAKEOFF: "takeoff",
    EV_LIFTOFF: "liftoff",
    EV_FLIGHT_TOUCHDOWN: "flight_touchdown",
    EV_LTP: "ltp",
    EV_MIDPOINT: "midpoint",
}

# --- phases ---------------------------------------------------------------------------
PHASE_FLIGHT = 0
PHASE_SINGLE = 1
PHASE_DOUBLE = 2

# --- stability types --------------------------------------------------------------------
STABLE_NODE = "stable_node"
STABLE_SPIRAL = "stable_spiral"
SADDLE = "saddle"
UNSTABLE_SPIRAL = "unstable_spiral"
UNSTABLE_NODE = "unstable_node"
STABILITY_TYPES = (STABLE_NODE, STABLE_SPIRAL, SADDLE, UNSTABLE_SPIRAL, UNSTABLE_NODE)
