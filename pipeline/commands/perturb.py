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
from pathlib import Path

from pipeline.commands._point import point_policy
from pipeline.errors import UsageError
from pipeline.scan.cli_args import add_backend_arguments, check_scan_outputs
from pipeline.settings import Settings
from pipeline.validation import check_range, range_option

_POSITIVE = range_option(low=0.0, low_inclusive=False)
_FINITE = range_option()

HELP = "steps to fall after a step-down/step-up perturbation, one point or every periodic point of a map (Fig. 5)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Point or map, policy, order, height, outputs, and the scan engine's execution options."""
    point = parser.add_argument_group("one point")
    point.add_argument(
        "--k-hat", type=_POSITIVE, help="dimensionless stiffness k_hat (= leg rest length)"
    )
    point.add_argument(
        "--phi0", type=_FINITE, help="aperture angle at touch-down (deg; aperture policy)"
    )
    point.add_argument(
        "--alpha0", type=_FINITE, help="angle of attack at touch-down (deg; attack policy)"
    )
    point.add_argument("--energy", type=_POSITIVE, help="dimensionless system energy E_hat")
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
        type=range_option(low=0.0, high=1.0),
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
    parser.add_argument(
        "--force",
        action="store_true",
        help="with --map: replace an existing --out file that is not a groundrun scan",
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Run one point or a map; print the outcome; exit 0 (a fall is a result, not an error)."""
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
        check_scan_outputs(
            {"--out": args.out, "--summary-json": args.summary_json, "--animation": args.animation},
            {"--plots": args.plots, "--scan-dir": args.scan_dir},
            overwrite=args.force,
        )
    else:
        for flag in ("out", "summary_json", "plots"):
            if getattr(args, flag) is not None:
                raise UsageError(f"--{flag.replace('_', '-')} needs --map FILE")
        policy = _point_policy(args)
    # deferred: the runs load numba, which the CLI's other subcommands and --help do not need
    from pipeline.perturb.command import run_map, run_point

    if args.map is not None:
        return run_map(args, settings, height)
    return run_point(args, settings, height, policy)


def _point_policy(args) -> str:
    if args.k_hat is None or args.energy is None:
        raise UsageError("give --k-hat and --energy (and --phi0 or --alpha0), or --map FILE")
    return point_policy(args)
