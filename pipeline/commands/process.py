"""``groundrun process TRIALS... --out DIR``: trial folders to the steps, trials and failed tables."""

from __future__ import annotations

import argparse
import sys

HELP = "process trial folders into steps.csv, trials.csv, failed.csv and per-trial Parquet series"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``TRIALS...`` (trial folders or folders of them), ``--out DIR``, ``--quiet``."""
    parser.add_argument(
        "trials", nargs="+", metavar="TRIALS", help="a trial folder or a folder of trial folders"
    )
    parser.add_argument(
        "--out", required=True, metavar="DIR", help="output folder (created if needed)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    from pipeline.commands._execution import add_execution_arguments

    add_execution_arguments(parser)


def run(args: argparse.Namespace, settings) -> int:
    """Process every trial; exit 1 if any trial failed (listed in DIR/failed.csv), else 0."""
    from pipeline.commands._execution import execution_from_args
    from pipeline.errors import DataError
    from pipeline.trial import find_trials
    from pipeline.workflow.batch import process_trials

    trial_dirs = []
    unreadable = []
    for root in args.trials:
        try:
            trial_dirs.extend(find_trials(root))
        except DataError as exc:
            unreadable.append((root, str(exc)))
    result = process_trials(
        trial_dirs,
        settings=settings,
        out_dir=args.out,
        progress=not args.quiet,
        **execution_from_args(args),
    )
    if unreadable:
        import pandas as pd

        from pipeline.fileio import write_csv_atomic

        extra = pd.DataFrame(
            [{"trial_dir": str(r), "trial_id": "", "error": e} for r, e in unreadable]
        )
        result.failed = pd.concat([result.failed, extra], ignore_index=True)
        write_csv_atomic(f"{args.out}/failed.csv", result.failed)
    if not args.quiet:
        accepted = int(result.trials["accepted"].sum()) if not result.trials.empty else 0
        print(
            f"{len(result.trials)} trial(s) processed ({accepted} accepted, {len(result.trials) - accepted} rejected), "
            f"{len(result.steps)} step(s), {len(result.failed)} failed -> {args.out}"
        )
        for _, row in result.failed.iterrows():
            print(f"failed: {row['error']}", file=sys.stderr)
    return 1 if len(result.failed) else 0
