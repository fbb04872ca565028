"""``groundrun process``: trial folders to the steps, trials and failed tables and the per-trial series."""

from __future__ import annotations

import argparse

from pipeline.commands._execution import (
    add_execution_arguments,
    execution_from_args,
    print_trial_diagnostics,
)
from pipeline.settings import Settings

HELP = "process trial folders into steps.csv, trials.csv, failed.csv and per-trial Parquet series"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``TRIALS...`` (trial folders or folders of them), ``--out DIR``, ``--quiet``, ``--fits``."""
    parser.add_argument(
        "trials", nargs="+", metavar="TRIALS", help="a trial folder or a folder of trial folders"
    )
    parser.add_argument(
        "--out", required=True, metavar="DIR", help="output folder (created if needed)"
    )
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bar and no summary (errors and warnings are still printed, on stderr)",
    )
    parser.add_argument(
        "--lab",
        metavar="FILE",
        help="the lab description (lab.json) of trials that name none (default: lab.json in the trials folder)",
    )
    parser.add_argument(
        "--fits",
        action="store_true",
        help="also fit the BSLIP family to each stance of each accepted trial (fits.csv, fits/)",
    )
    add_execution_arguments(parser)
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into an output folder holding files of the results' names that groundrun did not write",
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Process every trial (DIR/manifest.json records the run); exit 1 if any trial failed (listed in DIR/failed.csv), else 0."""
    # deferred: `groundrun --help` does not load the readers, pandas and SciPy
    from pipeline.workflow.process_run import process_folders
    from pipeline.workflow.rerun import describe_previous_run

    recorded = process_folders(
        args.trials,
        settings=settings,
        out_dir=args.out,
        lab=args.lab,
        progress=not args.quiet,
        overwrite=args.force,
        fits=args.fits,
        **execution_from_args(args),
    )
    result = recorded.process
    if not args.quiet:
        accepted = int(result.trials["accepted"].sum()) if not result.trials.empty else 0
        print(
            f"{len(result.trials)} trial(s) processed ({accepted} accepted, {len(result.trials) - accepted} rejected), "
            f"{len(result.steps)} step(s), {len(result.failed)} failed -> {args.out}"
        )
        if recorded.manifest.get("previous_run"):
            print(describe_previous_run(recorded.manifest["previous_run"]))
    print_trial_diagnostics(result.trials, result.failed)  # on stderr, whatever --quiet
    return 1 if len(result.failed) else 0
