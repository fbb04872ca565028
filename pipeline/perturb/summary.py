"""Summary of a steps-to-fall scan in the paper's bins, beside the paper's figures (sec. 3.2).

Shares are over the runs made, i.e. over the map's periodic points. The paper
(fixed aperture, step-down/step-up of 0.1·l̂0): 87 % reach 50 steps, 6 % 25–49,
5 % 15–24, 2 % 1–14; flight phases in 52 % of runs (mostly at higher k̂ and ψ),
two fifths of them during the perturbation. Fixed angle of attack: step-up/step-down
never reaches the touch-down condition; in 60 % of step-down/step-up runs the swing
leg never reaches the ground, most of the rest fall after 2–3 steps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from pipeline.perturb.rules import height_label, order_suffix
from pipeline.scan import scan_metadata

#: The paper's figures (Andrada et al. 2013, sec. 3.2 and Fig. 5 caption).
PAPER = {
    "aperture": {
        "height_fraction": 0.1,
        "bins": {"50": 0.87, "25-49": 0.06, "15-24": 0.05, "1-14": 0.02},
        "flight_share": 0.52,
        "flight_in_perturbation_share_of_flights": 0.4,
        "note": "step-down/step-up; 'similar results' for step-up/step-down",
    },
    "attack": {
        "height_fraction": 0.1,
        "never_touched_down_share": {"up-down": 1.0, "down-up": 0.6},
        "note": "most of the remaining runs fall after 2-3 steps; 0.05 % exceed 10 steps",
    },
}


def bin_name(low: int, high: int) -> str:
    """``"50"`` for (50, 50), ``"25-49"`` for (25, 49)."""
    return f"{low}" if low == high else f"{low}-{high}"


def summarize_arrays(
    values: Mapping[str, np.ndarray],
    order: str,
    *,
    bins: Sequence[tuple[int, int]],
    k_hat: np.ndarray | None = None,
) -> dict[str, Any]:
    """Summary of one order's runs from the evaluator's variables (flat arrays).

    Parameters
    ----------
    values : mapping of str to ndarray (n,)
        Output of :func:`pipeline.perturb.scan_eval.evaluate_chunk` (or the dataset's
        variables flattened): ``periodic``, ``psi``, ``steps_<order>``, ...
    order : {"down-up", "up-down"}
    bins : sequence of (int, int)
        Inclusive step ranges.
    k_hat : ndarray (n,), optional
        k̂ of each point (for the flight / no-flight means).

    Returns
    -------
    dict
        ``n_runs``, ``bins`` ({name: {"count", "share"}}), ``unbinned``, ``flight_share``,
        ``flight_in_perturbation_share_of_flights``, ``never_touched_down_share``,
        ``fall_reasons`` (counts), ``steps_median``, ``share_at_most_3_steps``, and mean k̂ and
        ψ of runs with and without flight.

    Examples
    --------
    >>> v = {"periodic": np.array([True, True, False]), "psi": np.array([1.2, 1.4, np.nan]),
    ...      "steps_down_up": np.array([50, 3, -1]), "fall_reason_down_up": np.array(["", "ground", "not_run"]),
    ...      "first_flight_step_down_up": np.array([-1, 2, -1]),
    ...      "first_flight_in_perturbation_down_up": np.array([False, True, False]),
    ...      "footholds_down_up": np.array([50, 3, 0])}
    >>> s = summarize_arrays(v, "down-up", bins=[(50, 50), (1, 14)])
    >>> s["bins"]["50"]["share"], s["flight_share"], s["fall_reasons"]
    (0.5, 0.5, {'ground': 1})
    """
    s = order_suffix(order)
    run = np.asarray(values["periodic"], dtype=bool)
    steps = np.asarray(values[f"steps_{s}"])[run]
    reasons = np.asarray(values[f"fall_reason_{s}"]).astype(str)[run]
    flight_step = np.asarray(values[f"first_flight_step_{s}"])[run]
    in_perturbation = np.asarray(values[f"first_flight_in_perturbation_{s}"], dtype=bool)[run]
    footholds = np.asarray(values[f"footholds_{s}"])[run]
    psi = np.asarray(values["psi"], dtype=float)[run]
    n = int(run.sum())

    def share(count):
        return float(count) / n if n else float("nan")

    out_bins = {}
    binned = np.zeros(n, dtype=bool)
    for low, high in bins:
        inside = (steps >= low) & (steps <= high)
        binned |= inside
        out_bins[bin_name(low, high)] = {"count": int(inside.sum()), "share": share(inside.sum())}
    flew = flight_step > 0
    fall_names, fall_counts = np.unique(reasons[reasons != ""], return_counts=True)
    out = {
        "order": order,
        "n_runs": n,
        "bins": out_bins,
        "unbinned": int((~binned).sum()),
        "flight_share": share(flew.sum()),
        "flight_in_perturbation_share_of_flights": (
            float(in_perturbation.sum()) / int(flew.sum()) if flew.any() else float("nan")
        ),
        "never_touched_down_share": share((footholds == 0).sum()),
        "fall_reasons": {str(k): int(v) for k, v in zip(fall_names, fall_counts, strict=True)},
        "steps_median": float(np.median(steps)) if n else float("nan"),
        "share_at_most_3_steps": share((steps <= 3).sum()),
        "psi_mean_with_flight": float(np.nanmean(psi[flew]))
        if flew.any() and np.isfinite(psi[flew]).any()
        else None,
        "psi_mean_without_flight": (
            float(np.nanmean(psi[~flew]))
            if (~flew).any() and np.isfinite(psi[~flew]).any()
            else None
        ),
    }
    if k_hat is not None:
        k = np.asarray(k_hat, dtype=float)[run]
        out["k_hat_mean_with_flight"] = float(k[flew].mean()) if flew.any() else None
        out["k_hat_mean_without_flight"] = float(k[~flew].mean()) if (~flew).any() else None
    return out


def summarize_dataset(ds: Any, *, bins: Sequence[tuple[int, int]]) -> dict[str, Any]:
    """Summary of a perturbation scan dataset (from :func:`pipeline.scan.load_scan`).

    Parameters
    ----------
    ds : xarray.Dataset
        Written by :func:`pipeline.perturb.map_scan.perturbation_scan`.
    bins : sequence of (int, int)
        Inclusive step ranges (``[perturb] summary_bins``).

    Returns
    -------
    dict
        ``n_points``, ``n_periodic``, ``policy``, ``height_fraction``, ``rules``, one
        summary per order (``orders``), and ``paper`` (the paper's figures).
    """

    meta = scan_metadata(ds)
    options = meta["options"]
    grid = meta["grid"]
    dims = grid.dims
    flat = {name: ds[name].transpose(*dims).values.ravel() for name in ds.data_vars}
    k_hat = np.broadcast_to(ds["k_hat"].values[:, None, None], grid.shape).ravel()
    policy = options.get("policy") or grid.policy
    return {
        "n_points": int(grid.n_points),
        "n_periodic": int(np.asarray(flat["periodic"], dtype=bool).sum()),
        "map_policy": grid.policy,
        "policy": policy,
        "height_fraction": options["height_fraction"],
        "map_file": options["map_file"],
        "rules": options["rules"],
        "run_options": options["run_options"],
        "orders": {
            order: summarize_arrays(flat, order, bins=bins, k_hat=k_hat)
            for order in options["orders"]
        },
        "paper": PAPER[policy],
    }


def format_summary(summary: Mapping[str, Any]) -> str:
    """Readable text of :func:`summarize_dataset` (shares in %, the paper beside fixed aperture)."""
    lines = [
        f"policy {summary['policy']} (map: {summary['map_policy']}), h = {height_label(summary['height_fraction'], summary['rules'].get('height_reference', 'leg_rest_length'))}, "
        f"{summary['n_periodic']} periodic of {summary['n_points']} points"
    ]
    paper = summary["paper"]
    for order, s in summary["orders"].items():
        lines.append(f"  {order}: {s['n_runs']} runs")
        for name, b in s["bins"].items():
            ref = paper.get("bins", {}).get(name)
            ref_text = (
                f"   (paper {100 * ref:.0f} %)"
                if ref is not None and summary["policy"] == "aperture"
                else ""
            )
            lines.append(
                f"    {name:>6} steps: {100 * b['share']:5.1f} %  ({b['count']}){ref_text}"
            )
        lines.append(f"    flight phases: {100 * s['flight_share']:.1f} % of runs")
        during = s["flight_in_perturbation_share_of_flights"]
        during_text = f"{100 * during:.1f} % of those" if during == during else "n/a (no flight)"
        lines.append(f"    first flight during the perturbation: {during_text}")
        lines.append(
            f"    swing leg never touched down: {100 * s['never_touched_down_share']:.1f} %"
        )
        lines.append(f"    fall reasons: {s['fall_reasons']}")
    return "\n".join(lines)
