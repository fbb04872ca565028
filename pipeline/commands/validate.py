"""``groundrun validate TRIAL_DIR...``: check trial folders without processing them."""

from __future__ import annotations

import argparse

HELP = "check trial folders (trial.json, force and x-ray files, sync) and list every problem"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``TRIAL_DIR...``: trial folders, or folders of trial folders."""
    parser.add_argument(
        "trial_dirs",
        nargs="+",
        metavar="TRIAL_DIR",
        help="a trial folder or a folder of trial folders",
    )


def run(args: argparse.Namespace, settings) -> int:
    """Print every problem, one line each; an OK line per clean trial. Exit 1 if any problem."""
    from pipeline.errors import DataError
    from pipeline.trial import find_trials
    from pipeline.workflow.load import validation_report

    failed = False
    seen: dict[str, object] = {}  # trial_id -> first folder: ids must be unique in a batch
    for root in args.trial_dirs:
        try:
            trials = find_trials(root)
        except DataError as exc:
            print(f"error: {exc}")
            failed = True
            continue
        for trial_dir in trials:
            problems, notes = validation_report(trial_dir, settings)
            problems += _duplicate_id_problems(trial_dir, seen)
            for problem in problems:
                print(f"error: {problem}")
            for note in notes:
                print(f"note: {trial_dir}: {note}")
            if problems:
                failed = True
                print(f"FAILED {trial_dir}: {len(problems)} problem(s)")
            else:
                print(f"OK {trial_dir}")
    return 1 if failed else 0


def _duplicate_id_problems(trial_dir, seen: dict) -> list:
    """A problem when this folder's trial_id was already used by an earlier folder."""
    from pipeline.errors import DataError, GroundrunError
    from pipeline.trial import read_trial_json

    try:
        folder, spec = read_trial_json(trial_dir)
    except GroundrunError:
        return []  # reported by validation_report
    trial_id = spec.get("trial_id")
    if not isinstance(trial_id, str):
        return []
    if trial_id in seen and seen[trial_id] != folder:
        return [
            DataError(
                folder / "trial.json",
                f"trial id {trial_id!r} is already used by {seen[trial_id]}; trial ids must be unique "
                "(groundrun process keys its series and rows by them)",
                where="key 'trial_id'",
            )
        ]
    seen.setdefault(trial_id, folder)
    return []
