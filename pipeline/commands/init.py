"""``groundrun init``: draft a trial.json (and a lab.json) from a folder of exports."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.errors import UsageError
from pipeline.settings import Settings

HELP = (
    "inspect a trial folder's exports and write a first trial.json (and lab.json) with placeholders"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``TRIAL_DIR``, ``--lab``, ``--new-lab``, ``--force``, ``--dry-run``."""
    parser.add_argument("trial_dir", metavar="TRIAL_DIR", help="the folder of one trial's exports")
    parser.add_argument(
        "--lab",
        metavar="FILE",
        help="an existing lab.json: write a schema_version 2 trial.json that uses it",
    )
    parser.add_argument(
        "--new-lab",
        action="store_true",
        help="also draft lab.json in the trials folder (TRIAL_DIR's parent) with the shared keys",
    )
    parser.add_argument(
        "--force", action="store_true", help="replace a trial.json / lab.json that exists"
    )
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="list what was found and print the drafts; write nothing",
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """List the exports found, write the drafts, and say how many placeholders are left."""
    # deferred: `groundrun --help` does not load the readers
    import json
    import os

    from pipeline.fileio import write_text_atomic
    from pipeline.trial.checks import placeholder_problems
    from pipeline.workflow.describe import draft_description, inspect_exports

    folder = Path(args.trial_dir)
    if not folder.is_dir():
        raise UsageError(f"{folder}: not a folder")
    if args.lab and args.new_lab:
        raise UsageError("--lab names an existing lab description; --new-lab drafts one: give one")
    inventory = inspect_exports(folder)
    for line in inventory.lines():
        print(line)
    trial, lab = draft_description(
        inventory, trial_id=folder.resolve().name, lab=bool(args.new_lab or args.lab)
    )
    if args.lab:
        lab = None
        trial["lab"] = os.path.relpath(Path(args.lab).resolve(), folder.resolve())
    targets = [(folder / "trial.json", trial)]
    if lab is not None:
        # the trials folder's own description: where validate and run look for it
        targets.append((folder.resolve().parent / "lab.json", lab))
    texts = [(path, json.dumps(obj, indent=2, ensure_ascii=False) + "\n") for path, obj in targets]
    if args.dry_run:
        for path, text in texts:
            print(f"# {path}")
            print(text, end="")
        return 0
    existing = [path for path, _ in texts if path.exists()]
    if existing and not args.force:
        raise UsageError(
            f"{existing[0]}: already exists; init never replaces a file without --force"
        )
    for path, text in texts:
        write_text_atomic(path, text)
        left = placeholder_problems(json.loads(text), str(path))
        print(
            f"wrote {path}: {len(left)} placeholder(s) to fill in (groundrun validate names them)"
        )
    return 0
