"""``groundrun validate``: check trial folders, or folders of them, without processing them."""

from __future__ import annotations

import argparse
import sys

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
    parser.add_argument(
        "--lab",
        metavar="FILE",
        help="the lab description (lab.json) of trials that name none (default: lab.json in the trials folder)",
    )
    parser.add_argument(
        "--show",
        action="store_true",
        help="print each trial's resolved description, every key with the file and key it came from",
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Print every problem, one line each; an OK line per clean trial. Exit 1 if any problem.

    Errors, warnings and notes (checks skipped) go to stderr, one line each; the OK and
    FAILED verdicts and the summary line to stdout.
    """
    # deferred: `groundrun --help` does not load the readers, pandas and SciPy
    from pipeline.workflow.validate import validate_roots

    if args.show:
        return _show(args)
    n_ok = n_failed = n_problems = n_unreadable = 0
    for report in validate_roots(args.trial_dirs, settings, lab=args.lab):
        if report.root_error is not None:
            print(f"error: {report.root_error}", file=sys.stderr)
            n_unreadable += 1
            continue
        for problem in report.problems:
            print(f"error: {problem}", file=sys.stderr)
        # diagnostics (errors, warnings, checks skipped) on stderr, the verdicts on stdout
        for warning in report.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        for note in report.notes:
            print(f"note: {report.path}: {note}", file=sys.stderr)
        if report.problems:
            n_failed += 1
            n_problems += len(report.problems)
            print(f"FAILED {report.path}: {len(report.problems)} problem(s)")
        else:
            n_ok += 1
            print(f"OK {report.path}")
    summary = (
        f"validate: {n_ok + n_failed} trial(s) checked, {n_ok} OK, {n_failed} with "
        f"{n_problems} problem(s)"
    )
    if n_unreadable:
        summary += f", {n_unreadable} folder(s) without trials"
    print(summary)
    return 1 if n_failed or n_unreadable else 0


def _show(args: argparse.Namespace) -> int:
    """``--show``: the resolved description of each trial folder, keys with their origins."""
    # deferred, like the workflow above
    from pipeline.errors import DataError
    from pipeline.trial import find_trials, resolve_trial
    from pipeline.trial.lab import describe_origins

    failed = False
    for root in args.trial_dirs:
        try:
            trial_dirs = find_trials(root)
        except DataError as exc:
            print(f"error: {exc}", file=sys.stderr)
            failed = True
            continue
        for trial_dir in trial_dirs:
            resolved, problems = resolve_trial(trial_dir, lab=args.lab)
            print(f"# trial {trial_dir}")
            for problem in problems:
                print(f"error: {problem}", file=sys.stderr)
            if resolved is None:
                failed = True
                continue
            for line in describe_origins(resolved):
                print(line)
    return 1 if failed else 0
