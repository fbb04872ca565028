"""``groundrun boundary``: the periodic domain's boundaries on a (k̂, φ0) slice, traced by continuation."""

from __future__ import annotations

import argparse
import json

from pipeline.settings import Settings

HELP = (
    "trace the boundaries of the periodic domain (folds, stability changes, flight onset, "
    "touch-down limits) on a (k_hat, phi0) slice at fixed energy or GR: located on the grid lines, "
    "then continued as curves in both parameters; CSV + PNG/SVG"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Slice, grid, output and execution options."""
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--energy", type=float, help="dimensionless energy E_hat of the slice")
    group.add_argument(
        "--gr", type=float, help="grounded-running speed GR of the slice (instead of --energy)"
    )
    parser.add_argument("--n", type=int, default=24, help="grid lines per axis (default 24)")
    parser.add_argument(
        "--policy",
        choices=("aperture", "attack"),
        default="aperture",
        help="swing-leg policy; with attack the angle axis is alpha0 (--phi0-range then gives "
        "the alpha0 range, default 24 66)",
    )
    parser.add_argument("--k-range", type=float, nargs=2, default=(2.0, 10.0), metavar=("LOW", "HIGH"),
                        help="k_hat range (default 2 10)")  # fmt: skip
    parser.add_argument("--phi0-range", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                        help="phi0 (or alpha0) range in degrees (default 45 80; attack 24 66)")  # fmt: skip
    parser.add_argument(
        "--out", metavar="DIR", required=True, help="directory for the CSV and figures"
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes for the grid lines and the curves (default 1)",
    )
    parser.add_argument(
        "--no-curves",
        action="store_true",
        help="only the events located along the grid lines: skip the two-parameter continuation "
        "of each event into a curve (<stem>_curves.csv)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the grid checks as one JSON object"
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Trace the slice, write ``boundaries_E<energy>.csv/.png/.svg`` (+ ``_curves.csv``), print the checks."""
    from pipeline.errors import UsageError
    from pipeline.maps.boundary import coverage, trace_slice, write_boundaries
    from pipeline.maps.periodic import options_from_settings

    if args.n < 3:
        raise UsageError("--n must be at least 3")
    value = args.energy if args.gr is None else args.gr
    if not value > 0:
        raise UsageError(f"--{'energy' if args.gr is None else 'gr'} must be positive")
    if args.workers < 1:
        raise UsageError("--workers must be at least 1")
    from pathlib import Path

    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise UsageError(f"--out {args.out}: exists and is not a directory")
    angle_range = args.phi0_range or ((45.0, 80.0) if args.policy == "aperture" else (24.0, 66.0))
    sb = trace_slice(
        args.energy, gr=args.gr, n=args.n, k_range=tuple(args.k_range), phi0_range=tuple(angle_range),
        policy=args.policy,
        options=options_from_settings(settings), workers=args.workers,
    )  # fmt: skip
    traced = None
    curve_report = None
    if not args.no_curves:
        from pipeline.maps.curves import curve_checks, curves_table, trace_curves

        result = trace_curves(sb, workers=args.workers)
        traced = curves_table(
            result["curves"], policy=args.policy, energy_hat=args.energy, gr=args.gr
        )
        curve_report = {
            "curves": len(result["curves"]),
            "curves_by_kind": {k: int(v) for k, v in traced.groupby("kind")["curve"].nunique().items()},
            "failed_seeds": len(result["failed_seeds"]),
            **curve_checks(sb, result["curves"]),
        }  # fmt: skip
    paths = write_boundaries(sb, args.out, curves=traced)
    checks = coverage(sb)
    record = {
        "energy_hat": args.energy,
        "gr": args.gr,
        "policy": args.policy,
        "n": args.n,
        "points_by_kind": {k: int(v) for k, v in sb.points["kind"].value_counts().items()},
        **checks,
        "traced_curves": curve_report,
        "files": [str(p) for p in paths],
    }
    if args.json:
        print(json.dumps(record))
        return 0
    where = f"E_hat = {args.energy:g}" if args.gr is None else f"GR = {args.gr:g}"
    print(f"traced {checks['traced_points']} boundary points on the slice {where}")
    for kind, count in record["points_by_kind"].items():
        print(f"  {kind:<16} {count}")
    print(
        f"grid cells whose status or stability changes: {checks['changed_cells']}, "
        f"within one cell of a traced point: {checks['changed_cells_near_curve']}"
    )
    print(
        f"traced points between cells of different status: "
        f"{checks['traced_points_separating']} of {checks['traced_points']}"
    )
    if curve_report is not None:
        c = curve_report
        by_kind = ", ".join(f"{k} {v}" for k, v in c["curves_by_kind"].items())
        print(f"continued {c['curves']} curves in (k_hat, angle) ({by_kind}); {c['points']} points")
        print(
            f"  within one cell of a grid cell whose label changes: "
            f"{c['points_near_grid_boundary']} of {c['points']} "
            f"({c['points_lower_fixed_point']} on a lower fixed point, not in the grid's labels)"
        )
        print(
            f"  grid-line crossings matching the line's located event: {c['crossings_matched']} "
            f"of {c['crossings']} (max distance {c['crossing_error_cells']['max']:.2g} cell)"
        )
        if c["failed_seeds"]:
            print(f"  {c['failed_seeds']} located events did not start a curve")
    for path in paths:
        print(f"wrote {path}")
    return 0
