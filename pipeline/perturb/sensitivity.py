"""How much each open rule of the experiment moves the result (docs/perturbations.md).

:func:`rule_sensitivity` reruns the experiment from every periodic point of a map
with one rule changed at a time from the given baseline, and reports the shares of
runs in the summary bins for each variant, side by side.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from pipeline.perturb.map_scan import perturbation_options
from pipeline.perturb.rules import ORDERS, Rules
from pipeline.perturb.scan_eval import evaluate_chunk
from pipeline.perturb.summary import summarize_arrays
from pipeline.scan import load_scan, scan_metadata

#: One-rule-at-a-time variants from the defaults (name -> Rules overrides).
DEFAULT_VARIANTS: dict[str, dict[str, Any]] = {
    "defaults": {},
    "step_rule=ltp": {"step_rule": "ltp"},
    "allow_flight=false": {"allow_flight": False},
    "unloading_touchdown=ignore": {"unloading_touchdown": "ignore"},
    "leading_leg_unloads=swing": {"leading_leg_unloads": "swing"},
    "swing_foot_below_ground=wait": {"swing_foot_below_ground": "wait"},
    "displaced_footholds=2": {"displaced_footholds": 2},
    "displaced_footholds=5": {"displaced_footholds": 5},
    "displaced_footholds=50": {"displaced_footholds": 50},
    "first_displaced_foothold=3": {"first_displaced_foothold": 3},
    "height_reference=length_unit": {"height_reference": "length_unit"},
    "permissive (ignore, swing, wait)": {
        "unloading_touchdown": "ignore",
        "leading_leg_unloads": "swing",
        "swing_foot_below_ground": "wait",
    },
}


def rule_sensitivity(
    map_file: str | os.PathLike,
    *,
    settings: Any,
    variants: Mapping[str, Mapping[str, Any]] = DEFAULT_VARIANTS,
    orders: Sequence[str] = ORDERS,
    height_fraction: float | None = None,
    policy: str | None = None,
    run_options: Mapping[str, Any] | None = None,
) -> dict[str, dict[str, Any]]:
    """Summaries of the experiment over a map's periodic points for rule variants.

    Parameters
    ----------
    map_file : path
        A saved map (see :func:`pipeline.perturb.map_scan.perturbation_scan`).
    settings : pipeline.settings.Settings
        Baseline rules (``[perturb]``) and integration options.
    variants : mapping of name to rule overrides
        Each is applied to the baseline alone.
    orders, height_fraction, policy
        As :func:`pipeline.perturb.map_scan.perturbation_options`.
    run_options : mapping, optional
        Overrides of :class:`pipeline.perturb.experiment.RunOptions` fields (e.g. tolerances).

    Returns
    -------
    dict
        Variant name -> :func:`pipeline.perturb.summary.summarize_arrays` per order.
    """

    grid = scan_metadata(load_scan(map_file))["grid"]
    points = grid.points()
    base = perturbation_options(
        map_file, settings, orders=orders, height_fraction=height_fraction, policy=policy
    )
    if run_options:
        base["run_options"] = {**base["run_options"], **dict(run_options)}
    bins = [tuple(b) for b in settings["perturb"]["summary_bins"]]
    results = {}
    for name, overrides in variants.items():
        options = dict(base)
        options["rules"] = Rules(**{**base["rules"], **dict(overrides)}).to_dict()
        out = evaluate_chunk(points, policy=grid.policy, options=options)
        results[name] = {
            order: summarize_arrays(out, order, bins=bins, k_hat=points[:, 0])
            for order in base["orders"]
        }
    return results


def sensitivity_table(results: Mapping[str, Mapping[str, Any]]) -> str:
    """A Markdown table of :func:`rule_sensitivity` results (shares in %)."""
    lines = []
    first = next(iter(results.values()))
    orders = list(first)
    bin_names = list(first[orders[0]]["bins"])
    header = ["variant", "order", *bin_names, "flight %", "no touch-down %", "main fall reasons"]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "---|" * len(header))
    for name, per_order in results.items():
        for order, summary in per_order.items():
            shares = [f"{100 * summary['bins'][b]['share']:.1f}" for b in bin_names]
            reasons = sorted(summary["fall_reasons"].items(), key=lambda kv: -kv[1])[:3]
            reason_text = ", ".join(f"{k} {v}" for k, v in reasons)
            lines.append(
                "| "
                + " | ".join(
                    [
                        name,
                        order,
                        *shares,
                        f"{100 * summary['flight_share']:.1f}",
                        f"{100 * summary['never_touched_down_share']:.1f}",
                        reason_text,
                    ]
                )
                + " |"
            )
    return "\n".join(lines)
