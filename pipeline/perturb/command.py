"""The steps-to-fall runs of ``groundrun perturb``, below its argument parsing.

``pipeline/commands/perturb.py`` checks the options and calls :func:`run_point` (one
parameter point: find its fixed point, run, print the outcome) or :func:`run_map`
(every periodic point of a saved map on the scan engine, then the summary in the
paper's bins, Fig. 5 and the animation). The ``[perturb]`` and ``[solver]`` settings
become the keyword arguments of :mod:`pipeline.perturb.experiment` here.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from pipeline.bslip.options import SolverOptions
from pipeline.errors import UsageError
from pipeline.fileio import write_json_atomic
from pipeline.perturb.animation import animate, animate_map_point
from pipeline.perturb.experiment import RunOptions, steps_to_fall
from pipeline.perturb.map_scan import perturbation_scan
from pipeline.perturb.plots import plot_figure5
from pipeline.perturb.rules import ORDERS, height_label, rules_from_settings
from pipeline.perturb.summary import format_summary, summarize_dataset
from pipeline.scan import load_scan
from pipeline.scan.cli_args import backend_from_args, sigterm_as_interrupt
from pipeline.settings import Settings


def animation_options(settings: Settings) -> dict[str, Any]:
    """``fps``, ``time_per_second`` and ``max_steps`` of the animation (``[perturb] animation_*``)."""
    perturb = settings["perturb"]
    return {
        "fps": perturb["animation_fps"],
        "time_per_second": perturb["animation_time_per_second"],
        "max_steps": perturb["animation_steps"],
    }


def run_point(args: argparse.Namespace, settings: Settings, height: float, policy: str) -> int:
    """One point: the fixed point, the run from it, the outcome printed (table or JSON); exit 0."""
    order = args.order or "down-up"
    if order == "both":
        raise UsageError("--order both is for --map; give down-up or up-down")
    result = steps_to_fall(
        args.k_hat,
        energy_hat=args.energy,
        phi0_deg=args.phi0 if policy == "aperture" else None,
        alpha0_deg=args.alpha0 if policy == "attack" else None,
        policy=policy,
        order=order,
        height_fraction=height,
        rules=rules_from_settings(settings["perturb"]),
        options=RunOptions.from_settings(settings),
        fixed_point_options={"options": SolverOptions.from_settings(settings)},
        record=args.animation is not None,
    )
    record = result.to_dict()
    if args.animation is not None and result.status == "ok":
        record["animation"] = animate(result, args.animation, **animation_options(settings))
    if args.json:
        print(json.dumps(record, allow_nan=False))
        return 0
    rows = [
        ("status", record["status"]),
        ("policy", record["policy"]),
        ("order", record["order"]),
        ("height", height_label(record["height_fraction"], record["rules"]["height_reference"])),
        ("steps", record["steps"]),
        ("fall_reason", record["fall_reason"] or "none (reached the cap)"),
        ("first_flight_step", record["first_flight_step"]),
        ("flights", record["flights"]),
        ("footholds", record["footholds"]),
    ]
    if "animation" in record:
        rows.append(("animation", record["animation"]["gif"]))
    width = max(len(name) for name, _ in rows)
    print("\n".join(f"{name:<{width}}  {value}" for name, value in rows))
    return 0


def run_map(args: argparse.Namespace, settings: Settings, height: float) -> int:
    """Every periodic point of ``args.map``: the scan, its summary, plots and animation; exit 0."""
    orders = ORDERS if args.order in (None, "both") else (args.order,)
    backend = backend_from_args(args)
    with sigterm_as_interrupt():
        report = perturbation_scan(
            args.map,
            out=args.out,
            settings=settings,
            orders=orders,
            height_fraction=height,
            policy=args.policy,
            **backend,
        )
    ds = load_scan(report.out)
    bins = [tuple(b) for b in settings["perturb"]["summary_bins"]]
    summary = summarize_dataset(ds, bins=bins)
    summary["dataset"] = str(report.out)
    if args.plots is not None:
        summary["plots"] = plot_figure5(ds, args.plots, max_steps=settings["perturb"]["max_steps"])
    if args.animation is not None:
        summary["animation"] = animate_map_point(
            ds,
            args.animation,
            height_fraction=height,
            order=orders[0],
            rules=rules_from_settings(settings["perturb"]),
            options=RunOptions.from_settings(settings),
            **animation_options(settings),
        )
    if args.summary_json is not None:
        write_json_atomic(args.summary_json, json_ready(summary))
    if args.json:
        print(json.dumps(json_ready(summary), allow_nan=False))
    else:
        print(format_summary(summary))
    if not args.quiet:
        print(
            f"groundrun perturb: {report.n_chunks} chunks ({report.n_computed} computed, {report.n_reused} reused) "
            f"-> {report.out}",
            file=sys.stderr,
        )
    return 0


def json_ready(obj: Any) -> Any:
    """``obj`` with string keys and non-finite floats as None (for strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
