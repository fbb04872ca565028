"""The rules of the steps-to-fall experiment that the paper leaves open, made explicit.

Andrada et al. (2013), sections 2.3.2 and 3.2, start the BSLIP at a fixed point,
lower (or raise) the ground by 10 % of the leg rest length, later restore it, and
count the steps until a fall (at most 50). Several choices decide the count and
are not in the paper; each is a key of ``[perturb]`` in
``pipeline/default_settings.toml`` and a field of :class:`Rules`
(``docs/perturbations.md`` measures how much each one moves the result):

``first_displaced_foothold``, ``displaced_footholds``
    Which footholds are displaced. Footholds are numbered by touch-down from the
    start (1 = the first touch-down after the fixed point's LTP). Footholds
    ``first .. first + n - 1`` are at ``−h`` (order ``down-up``) or ``+h``
    (``up-down``), every other one at 0: ``n = 1`` is one foothold in a hole or
    on a bump, larger ``n`` a level change lasting ``n`` footholds.
``step_rule``
    What counts as a step: ``"ltp"`` — a single-support lower turning point reached
    after a new foothold was taken (the Poincaré map's step); ``"support_transfer"``
    — every time a new leg becomes the only stance leg (hind-leg take-off, or a
    touch-down from flight).
``allow_flight``
    Whether a flight phase may happen (the paper: yes, policy kept in flight);
    ``False`` ends a run at its first lift-off (reason ``flight_not_allowed``).
``unloading_touchdown``
    A new leg that would unload at once (spring in tension at touch-down):
    ``"fall"`` ends the run (reason ``tension_at_touchdown``); ``"ignore"`` lets the
    swing foot pass (no contact) and touch down the next time it reaches the ground.
``leading_leg_unloads``
    The front leg reaching its rest length first in double support: ``"fall"`` ends
    the run (reason ``leading_leg_unloaded``); ``"swing"`` lifts it off, the hind leg
    stays the stance leg and the lifted leg swings again under the policy.
``swing_foot_below_ground``
    A swing foot already on the far side of the next foothold's ground when single
    support begins (fixed aperture: at or below the ground after take-off or a flight
    touch-down; fixed attack, whose mathematical touch-down needs the foot rising
    through ground level: at or above it when the CoM starts rising, i.e. at the
    single-support LTP): ``"fall"`` ends the run (reason ``touchdown_impossible``);
    ``"wait"`` carries on, touching down only if the foot comes back to the near
    side and crosses the ground again.
``height_reference``
    What the level change ``height_fraction`` is a fraction of: ``"leg_rest_length"``
    — h = fraction · l̂0 = fraction · k̂ (the paper's words, "10 % leg rest length");
    ``"length_unit"`` — h = fraction in the model's dimensionless length unit
    L = g/ω0² (h = 0.1 is 0.1/k̂ of the leg, 1–5 % over 2 ≤ k̂ ≤ 10), the reading of a
    code that wrote "10 % of the leg" with the leg's length taken as 1.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from pipeline.validation import check_option, check_range

#: The two perturbation orders (ground first lowered, or first raised).
ORDERS = ("down-up", "up-down")

STEP_RULES = ("ltp", "support_transfer")
UNLOADING_TOUCHDOWN = ("fall", "ignore")
LEADING_LEG_UNLOADS = ("fall", "swing")
SWING_FOOT_BELOW_GROUND = ("fall", "wait")
HEIGHT_REFERENCES = ("leg_rest_length", "length_unit")

# Fall reasons: index = the kernel's integer code. "" = reached the step cap.
FALL_REASONS = (
    "",
    "ground",
    "backward",
    "no_touchdown",
    "touchdown_impossible",
    "tension_at_touchdown",
    "leading_leg_unloaded",
    "flight_not_allowed",
    "no_ltp",
    "integration_failure",
    "inadmissible_start",
)
FALL_REASON_CODES = {name: code for code, name in enumerate(FALL_REASONS)}

FALL_REASON_MESSAGES = {
    "": "reached the step cap without falling",
    "ground": "the CoM reached the ground (y_hat at or below a stance foothold, or the next foothold in flight)",
    "backward": "the forward speed reversed (x_hat' <= 0)",
    "no_touchdown": "the swing leg did not touch down within max_step_time of the last step",
    "touchdown_impossible": "the swing foot was on the far side of the ground when single support began",
    "tension_at_touchdown": "the new leg would have unloaded at once (spring in tension at touch-down)",
    "leading_leg_unloaded": "the front leg reached its rest length first in double support",
    "flight_not_allowed": "a flight phase began and allow_flight is false",
    "no_ltp": "no step was completed within max_step_time (or the event budget of a step was spent)",
    "integration_failure": "the integrator failed (step too small, step budget spent or non-finite state)",
    "inadmissible_start": "the start state is not an admissible single-support state",
}


@dataclass(frozen=True)
class Rules:
    """The experiment's open rules (see the module docstring); defaults = ``[perturb]`` defaults.

    Attributes
    ----------
    max_steps : int
        Step cap (paper: 50).
    first_displaced_foothold : int
        Touch-down number (1-based) of the first displaced foothold.
    displaced_footholds : int
        How many consecutive footholds are displaced (1 = a hole or a bump).
    step_rule : {"ltp", "support_transfer"}
    allow_flight : bool
    unloading_touchdown : {"fall", "ignore"}
    leading_leg_unloads : {"fall", "swing"}
    swing_foot_below_ground : {"fall", "wait"}
    height_reference : {"leg_rest_length", "length_unit"}
        The level change is ``height_fraction`` · l̂0, or ``height_fraction`` length units.
    """

    max_steps: int = 50
    first_displaced_foothold: int = 1
    displaced_footholds: int = 1
    step_rule: str = "support_transfer"
    allow_flight: bool = True
    unloading_touchdown: str = "fall"
    leading_leg_unloads: str = "fall"
    swing_foot_below_ground: str = "fall"
    height_reference: str = "leg_rest_length"

    def __post_init__(self):
        source = "perturbation rules"
        for name, low in (
            ("max_steps", 1),
            ("first_displaced_foothold", 1),
            ("displaced_footholds", 0),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                check_range(float("nan"), name=name, low=low, source=source)
            check_range(value, name=name, low=low, high=100000, source=source)
        check_option(self.step_rule, STEP_RULES, name="step_rule", source=source)
        check_option(self.allow_flight, (True, False), name="allow_flight", source=source)
        check_option(
            self.unloading_touchdown, UNLOADING_TOUCHDOWN, name="unloading_touchdown", source=source
        )
        check_option(
            self.leading_leg_unloads, LEADING_LEG_UNLOADS, name="leading_leg_unloads", source=source
        )
        check_option(
            self.swing_foot_below_ground,
            SWING_FOOT_BELOW_GROUND,
            name="swing_foot_below_ground",
            source=source,
        )
        check_option(
            self.height_reference, HEIGHT_REFERENCES, name="height_reference", source=source
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the rules."""
        return asdict(self)

    def codes(self) -> tuple[int, int, int, int, int]:
        """Integer codes for the kernel: (step_rule, allow_flight, unloading, leading, below_ground)."""
        return (
            STEP_RULES.index(self.step_rule),
            int(self.allow_flight),
            UNLOADING_TOUCHDOWN.index(self.unloading_touchdown),
            LEADING_LEG_UNLOADS.index(self.leading_leg_unloads),
            SWING_FOOT_BELOW_GROUND.index(self.swing_foot_below_ground),
        )


#: ``[perturb]`` keys that are fields of :class:`Rules`.
RULE_KEYS = tuple(Rules.__dataclass_fields__)


def rules_from_settings(section: Mapping[str, Any], **overrides: Any) -> Rules:
    """:class:`Rules` from the ``[perturb]`` settings section, with keyword overrides.

    Parameters
    ----------
    section : mapping
        ``settings["perturb"]``.
    **overrides
        Rule fields to replace.

    Returns
    -------
    Rules

    Examples
    --------
    >>> rules_from_settings({"max_steps": 20, "step_rule": "ltp"}, displaced_footholds=3).displaced_footholds
    3
    """
    values = {key: section[key] for key in RULE_KEYS if key in section}
    values.update(overrides)
    return Rules(**values)


def perturbation_height(height_fraction: float, k_hat: float, rules: Rules) -> float:
    """Size h of the level change (dimensionless length) under ``rules.height_reference``.

    Parameters
    ----------
    height_fraction : float
        ``[perturb] height_fraction`` (paper: 0.1).
    k_hat : float
        Dimensionless stiffness = leg rest length l̂0 (sec. 2.2).
    rules : Rules

    Returns
    -------
    float
        h = height_fraction · k̂ (``"leg_rest_length"``) or height_fraction (``"length_unit"``).

    Examples
    --------
    >>> perturbation_height(0.1, 5.0, Rules()), perturbation_height(0.1, 5.0, Rules(height_reference="length_unit"))
    (0.5, 0.1)
    """
    check_range(height_fraction, name="height_fraction", low=0.0)
    if rules.height_reference == "leg_rest_length":
        return float(height_fraction) * float(k_hat)
    return float(height_fraction)


def height_label(height_fraction: float, height_reference: str = "leg_rest_length") -> str:
    """The level change as text for titles and reports: ``"0.1·l̂0"`` or ``"0.1 L"``.

    Examples
    --------
    >>> height_label(0.1), height_label(0.1, "length_unit")
    ('0.1·l̂0', '0.1 L')
    """
    if height_reference == "length_unit":
        return f"{height_fraction:g} L"
    return f"{height_fraction:g}·l̂0"


def foothold_heights(height: float, order: str, rules: Rules) -> np.ndarray:
    """Ground height of every foothold up to the last displaced one (dimensionless).

    Parameters
    ----------
    height : float
        Size of the level change h (dimensionless length; the paper's 0.1·l̂0 = 0.1·k̂).
    order : {"down-up", "up-down"}
        Ground first lowered (hole, step-down then step-up) or first raised (bump).
    rules : Rules
        ``first_displaced_foothold`` and ``displaced_footholds``.

    Returns
    -------
    ndarray, shape (first + n - 1,)
        Element ``i`` is the ground height of foothold ``i + 1``; footholds beyond the
        array are at 0 (level ground).

    Examples
    --------
    >>> foothold_heights(0.5, "down-up", Rules(first_displaced_foothold=2, displaced_footholds=2))
    array([ 0. , -0.5, -0.5])
    """
    check_option(order, ORDERS, name="order")
    check_range(height, name="height", low=0.0)
    sign = -1.0 if order == "down-up" else 1.0
    first = rules.first_displaced_foothold
    heights = np.zeros(first - 1 + rules.displaced_footholds)
    heights[first - 1 :] = sign * height
    return heights


def order_suffix(order: str) -> str:
    """Variable-name suffix of an order: ``"down-up"`` → ``"down_up"``."""
    return order.replace("-", "_")
