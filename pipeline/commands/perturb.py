"""``groundrun perturb``: steps to fall after a step-down/step-up from a BSLIP fixed point.

One point (``--k-hat --phi0 | --alpha0 --energy``) prints the run's outcome; with
``--map FILE`` the experiment runs from every periodic point of a saved map on the
scan engine (local pool or Dask, chunked, resumable), and writes a dataset
(``--out``), a summary in the paper's bins (``--summary-json``), Fig. 5A/5B
(``--plots``) and a stick-figure animation (``--animation``). The rules are the
``[perturb]`` settings (docs/perturbations.md).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from collections.abc import Iterator
from pathlib import Path

from pipeline.settings import Settings

HELP = "steps to fall after a step-down/step-up perturbation, one point or every periodic point of a map (Fig. 5)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Point or map, policy, order, height, outputs, and the scan engine's execution options."""
    from pipeline.scan.cli_args import add_backend_arguments

    point = parser.add_argument_group("one point")
    point.add_argument(
        "--k-hat", type=float, help="dimensionless stiffness k_hat (= leg rest length)"
    )
    point.add_argument(
        "--phi0", type=float, help="aperture angle at touch-down (deg; aperture policy)"
    )
    point.add_argument(
        "--alpha0", type=float, help="angle of attack at touch-down (deg; attack policy)"
    )
    point.add_argument("--energy", type=float, help="dimensionless system energy E_hat")
    parser.add_argument(
        "--policy",
        choices=("aperture", "attack"),
        default=None,
        help="swing-leg policy (point: default aperture, or attack when only --alpha0 is given; "
        "map: default the map's; attack on an aperture map uses alpha0 = each orbit's touch-down angle)",
    )
    parser.add_argument(
        "--order",
        choices=("down-up", "up-down", "both"),
        default=None,
        help="ground first lowered (hole) or first raised (bump); default down-up for a point, both for a map",
    )
    parser.add_argument(
        "--height",
        type=float,
        default=None,
        metavar="FRACTION_OF_L0",
        help="level change h / l0_hat, or h in length units with --height-reference "
        "length_unit (default: settings perturb.height_fraction = 0.1)",
    )
    parser.add_argument(
        "--height-reference",
        choices=("leg_rest_length", "length_unit"),
        default=None,
        help="what --height is a fraction of: the leg rest length l0_hat = k_hat, or the "
        "dimensionless length unit g/omega0^2 (default: settings perturb.height_reference)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object (point) or the summary (map)"
    )
    scan = parser.add_argument_group("map (every periodic point of a saved map)")
    scan.add_argument(
        "--map", metavar="FILE.nc", default=None, help="a map saved by 'groundrun map'"
    )
    scan.add_argument(
        "--out",
        metavar="FILE.nc",
        default=None,
        help="the perturbation dataset to write (with --map)",
    )
    scan.add_argument(
        "--summary-json", metavar="FILE", default=None, help="write the summary in the paper's bins"
    )
    scan.add_argument(
        "--plots", metavar="DIR", default=None, help="write Fig. 5A/5B (PNG and SVG) into DIR"
    )
    parser.add_argument(
        "--animation",
        metavar="FILE.gif",
        default=None,
        help="stick-figure animation of the run (map: of the periodic point nearest the domain's centre); "
        "an MP4 beside it where OpenCV can encode it",
    )
    add_backend_arguments(parser)


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Run one point or a map; print the outcome; exit 0 (a fall is a result, not an error)."""
    from pipeline.errors import UsageError
    from pipeline.validation import check_range

    if args.height_reference is not None:
        settings = settings.with_overrides(
            {"perturb": {"height_reference": args.height_reference}}, source="--height-reference"
        )
    height = settings["perturb"]["height_fraction"] if args.height is None else args.height
    check_range(height, name="--height", low=0.0, high=1.0)
    if args.animation is not None and Path(args.animation).suffix.lower() != ".gif":
        raise UsageError(f"--animation needs a .gif file name; got {args.animation}")
    if args.map is not None:
        if any(v is not None for v in (args.k_hat, args.phi0, args.alpha0, args.energy)):
            raise UsageError(
                "--map runs every periodic point of the map; drop --k-hat/--phi0/--alpha0/--energy"
            )
        if args.out is None:
            raise UsageError("--map needs --out FILE.nc for the perturbation dataset")
        return _run_map(args, settings, height)
    for flag in ("out", "summary_json", "plots"):
        if getattr(args, flag) is not None:
            raise UsageError(f"--{flag.replace('_', '-')} needs --map FILE")
    return _run_point(args, settings, height)


def _point_policy(args) -> str:
    from pipeline.errors import UsageError

    policy = args.policy or (
        "attack" if args.alpha0 is not None and args.phi0 is None else "aperture"
    )
    if args.k_hat is None or args.energy is None:
        raise UsageError("give --k-hat and --energy (and --phi0 or --alpha0), or --map FILE")
    if policy == "aperture" and args.phi0 is None:
        raise UsageError("the aperture policy needs --phi0 DEG")
    if policy == "attack" and args.alpha0 is None:
        raise UsageError("the attack policy needs --alpha0 DEG")
    return policy


def _animate(result, destination, settings) -> dict:
    from pipeline.perturb.animation import animate

    perturb = settings["perturb"]
    return animate(
        result,
        destination,
        fps=perturb["animation_fps"],
        time_per_second=perturb["animation_time_per_second"],
        max_steps=perturb["animation_steps"],
    )


def _run_point(args, settings: Settings, height: float) -> int:
    from pipeline.bslip import SolverOptions
    from pipeline.errors import UsageError
    from pipeline.perturb.experiment import RunOptions, steps_to_fall
    from pipeline.perturb.rules import height_label, rules_from_settings

    policy = _point_policy(args)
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
        record["animation"] = _animate(result, args.animation, settings)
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


def _run_map(args, settings: Settings, height: float) -> int:
    from pipeline.fileio import write_json_atomic
    from pipeline.perturb.map_scan import perturbation_scan
    from pipeline.perturb.rules import ORDERS
    from pipeline.perturb.summary import format_summary, summarize_dataset
    from pipeline.scan import load_scan
    from pipeline.scan.cli_args import backend_from_args

    orders = ORDERS if args.order in (None, "both") else (args.order,)
    backend = backend_from_args(args)
    with _sigterm_as_interrupt():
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
        from pipeline.perturb.plots import plot_figure5

        summary["plots"] = plot_figure5(ds, args.plots, max_steps=settings["perturb"]["max_steps"])
    if args.animation is not None:
        summary["animation"] = _animate_map_point(ds, args, settings, height, orders[0])
    if args.summary_json is not None:
        write_json_atomic(args.summary_json, _json_ready(summary))
    if args.json:
        print(json.dumps(_json_ready(summary), allow_nan=False))
    else:
        print(format_summary(summary))
    if not args.quiet:
        print(
            f"groundrun perturb: {report.n_chunks} chunks ({report.n_computed} computed, {report.n_reused} reused) "
            f"-> {report.out}",
            file=sys.stderr,
        )
    return 0


def _animate_map_point(ds, args, settings, height, order) -> dict:
    import numpy as np

    from pipeline.perturb.experiment import RunOptions, run_from_state
    from pipeline.perturb.rules import rules_from_settings
    from pipeline.scan import scan_metadata

    meta = scan_metadata(ds)
    grid = meta["grid"]
    dims = grid.dims
    periodic = ds["periodic"].transpose(*dims).values.astype(bool)
    if not periodic.any():
        return {"gif": None, "mp4": None, "frames": 0, "note": "no periodic point"}
    index = np.argwhere(periodic)
    shape = np.array(grid.shape, dtype=float)
    centre = index.mean(axis=0)
    # nearest to the centre of the periodic domain, in axis fractions
    pick = tuple(index[np.argmin((((index - centre) / np.maximum(shape - 1, 1)) ** 2).sum(axis=1))])
    k_hat, angle_deg, energy_hat = (float(ds[d].values[i]) for d, i in zip(dims, pick, strict=True))
    policy = meta["options"].get("policy") or grid.policy
    run_angle = float(ds["angle_run_deg"].transpose(*dims).values[pick])
    result = run_from_state(
        float(ds["x_rel_hat"].transpose(*dims).values[pick]),
        float(ds["y_hat"].transpose(*dims).values[pick]),
        k_hat=k_hat,
        energy_hat=energy_hat,
        policy=policy,
        angle_rad=math.radians(run_angle),
        order=order,
        height_fraction=height,
        rules=rules_from_settings(settings["perturb"]),
        options=RunOptions.from_settings(settings),
        record=True,
    )
    info = _animate(result, args.animation, settings)
    info["point"] = {
        "k_hat": k_hat,
        grid.angle_name: angle_deg,
        "energy_hat": energy_hat,
        "order": order,
    }
    return info


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    # SIGTERM (a batch system's time limit) stops like Ctrl-C: finished chunks stay for a resume
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _json_ready(obj):
    if isinstance(obj, dict):
        return {str(k): _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_ready(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
