"""``groundrun validate TRIAL_DIR...``: check trial folders without processing them."""

from __future__ import annotations

import argparse

from pipeline.settings import Settings

HELP = "check trial folders (trial.json, force and x-ray files, sync) and list every problem"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``TRIAL_DIR...``: trial folders, or folders of trial folders."""
    parser.add_argument(
        "trial_dirs",
        nargs="+",
        metavar="TRIAL_DIR",
        help="a trial folder or a folder of trial folders",
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Print every problem, one line each; an OK line per clean trial. Exit 1 if any problem."""
    # deferred: `groundrun --help` does not load the readers, pandas and SciPy
    from pipeline.workflow.validate import validate_roots

    failed = False
    for report in validate_roots(args.trial_dirs, settings):
        if report.root_error is not None:
            print(f"error: {report.root_error}")
            failed = True
            continue
        for problem in report.problems:
            print(f"error: {problem}")
        for note in report.notes:
            print(f"note: {report.path}: {note}")
        if report.problems:
            failed = True
            print(f"FAILED {report.path}: {len(report.problems)} problem(s)")
        else:
            print(f"OK {report.path}")
    return 1 if failed else 0
