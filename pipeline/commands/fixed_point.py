"""``groundrun fixed-point``: one symmetric grounded-running fixed point of the BSLIP and its stability."""

from __future__ import annotations

import argparse
import json

from pipeline.errors import UsageError
from pipeline.settings import Settings

HELP = "find the grounded-running fixed point(s) of the BSLIP at (k_hat, phi0|alpha0, energy or GR)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options: parameters, policy, integration path, output format."""
    parser.add_argument(
        "--k-hat",
        type=float,
        required=True,
        help="dimensionless stiffness k_hat (= leg rest length)",
    )
    parser.add_argument(
        "--phi0",
        type=float,
        help="aperture angle between the legs at touch-down (deg; aperture policy)",
    )
    parser.add_argument(
        "--alpha0",
        type=float,
        help="angle of attack with the ground at touch-down (deg; attack policy)",
    )
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--energy", type=float, help="dimensionless system energy E_hat")
    group.add_argument("--gr", type=float, help="grounded-running speed GR (solve for the energy)")
    parser.add_argument(
        "--policy",
        choices=("aperture", "attack"),
        default=None,
        help="swing-leg policy (default: aperture, or attack when only --alpha0 is given)",
    )
    parser.add_argument(
        "--path",
        choices=("fast", "reference"),
        default="fast",
        help="compiled solver (default) or the scipy reference",
    )
    parser.add_argument(
        "--search",
        choices=("paper", "exhaustive", "both"),
        default="both",
        help="the paper's ten Newton seeds, the exhaustive symmetric search, or both: the seeds "
        "first, then the exhaustive search where they find nothing (default both)",
    )
    parser.add_argument(
        "--all",
        action="store_true",
        help="report every fixed point at this parameter point (all seeds and every symmetric root)",
    )
    parser.add_argument(
        "--derivatives",
        choices=("exact", "finite-difference"),
        default=None,
        help="Newton's Jacobian and DP from the variational equations (default on the fast path) "
        "or by finite differences (the reference path's only choice)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object instead of a table"
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Compute the fixed point and print it; exit 0 also when no fixed point exists (see status)."""
    # deferred: pipeline.bslip loads numba, which the CLI's other subcommands and --help do not need
    from pipeline.bslip import SolverOptions, fixed_point, fixed_point_at_gr, fixed_points

    policy = args.policy or (
        "attack" if args.alpha0 is not None and args.phi0 is None else "aperture"
    )
    if policy == "aperture" and args.phi0 is None:
        raise UsageError("the aperture policy needs --phi0 DEG")
    if policy == "attack" and args.alpha0 is None:
        raise UsageError("the attack policy needs --alpha0 DEG")
    solver_options = SolverOptions.from_settings(settings)
    angle = {"phi0_deg": args.phi0} if policy == "aperture" else {"alpha0_deg": args.alpha0}
    derivatives = None if args.derivatives is None else args.derivatives.replace("-", "_")
    if derivatives == "exact" and args.path != "fast":
        raise UsageError("--derivatives exact needs --path fast")
    options = {"options": solver_options, "search": args.search, "derivatives": derivatives}
    if args.all:
        if args.gr is not None:
            raise UsageError(
                "--all needs --energy (at fixed GR each fixed point has its own energy)"
            )
        found = fixed_points(args.k_hat, energy_hat=args.energy, policy=policy, path=args.path, **angle, **options)  # fmt: skip
        record = found.to_dict()
        if args.json:
            print(json.dumps(record, allow_nan=False))
            return 0
        if not found.points:
            print(f"status  {found.status}\nexhaustive_status  {found.exhaustive_status}")
        for number, point in enumerate(found.points, start=1):
            if number > 1:
                print()
            print(f"fixed point {number} of {len(found.points)}")
            print(_table(point.to_dict()))
        return 0
    if args.gr is not None:
        result = fixed_point_at_gr(
            args.k_hat, gr=args.gr, policy=policy, path=args.path, **angle, **options
        )
    else:
        result = fixed_point(
            args.k_hat, energy_hat=args.energy, policy=policy, path=args.path, **angle, **options
        )
    record = result.to_dict()
    if args.json:
        print(json.dumps(record, allow_nan=False))
        return 0
    print(_table(record))
    return 0


def _table(record: dict) -> str:
    rows = [
        ("status", record["status"]),
        ("policy", record["policy"]),
        ("k_hat", record["k_hat"]),
        (
            "phi0_deg" if "phi0_deg" in record else "alpha0_deg",
            record.get("phi0_deg", record.get("alpha0_deg")),
        ),
        ("energy_hat", record["energy_hat"]),
    ]
    if record["status"] == "ok":
        eig = ", ".join(f"{re:+.6f}{im:+.6f}j" for re, im in record["eigenvalues"])
        rows += [
            ("y_hat", record["y_hat"]),
            ("x_rel_hat", record["x_rel_hat"]),
            ("psi", record["psi"]),
            ("gr", record["gr"]),
            ("period", record["period"]),
            ("contact_time", record["contact_time"]),
            ("double_support_time", record["double_support_time"]),
            ("td_angle_deg", record["td_angle_deg"]),
            ("eigenvalues", eig),
            ("abs_lambda", record["abs_lambda"]),
            ("stability", record["stability"]),
            ("closure", record["closure"]),
            ("found_by", record["found_by"]),
            ("derivatives", record["derivatives"]),
        ]
    else:
        rows.append(("message", record["message"]))
        if record.get("exhaustive_status"):
            rows.append(("exhaustive_status", record["exhaustive_status"]))
        for item in record["rejected"]:
            rows.append(("rejected seed", f"y_hat {item['seed_y_hat']:.6f}: {item['reason']}"))
    rows.append(("path", record["path"]))
    width = max(len(name) for name, _ in rows)
    lines = []
    for name, value in rows:
        text = f"{value:.10g}" if isinstance(value, float) else str(value)
        lines.append(f"{name:<{width}}  {text}")
    return "\n".join(lines)
