"""``groundrun validate`` as a function: every trial folder under some roots checked, every problem listed.

Each folder goes through :func:`pipeline.workflow.load.validation_report` (the load-and-sync
path of ``process``, collecting instead of stopping), plus a check across folders:
trial ids must be unique, as ``process`` keys its series and rows by them.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.errors import DataError, GroundrunError
from pipeline.trial import find_trials, read_trial_json
from pipeline.workflow.load import validation_report


@dataclass
class FolderReport:
    """One trial folder's problems and notes, or a root that holds no trial folder.

    Attributes
    ----------
    path : Path
        The trial folder (or the root, when ``root_error`` is set).
    problems : list of DataError
        Empty for a clean trial.
    notes : list of str
        Checks skipped, and why.
    root_error : DataError or None
        The root is not a folder or holds no trial folder.
    """

    path: Path
    problems: list[DataError] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    root_error: DataError | None = None

    @property
    def ok(self) -> bool:
        """True when nothing is wrong."""
        return not self.problems and self.root_error is None


def validate_roots(
    roots: Iterable[str | os.PathLike], settings: Mapping[str, Any]
) -> Iterator[FolderReport]:
    """Check every trial folder found under ``roots`` (in order), one report per folder.

    Parameters
    ----------
    roots : iterable of path-like
        Trial folders, or folders of trial folders.
    settings : Settings
        Thresholds of the readers and checks.

    Yields
    ------
    FolderReport
        As each folder is checked (so that a long batch prints as it goes).
    """
    seen: dict[str, Path] = {}  # trial_id -> first folder: ids must be unique in a batch
    for root in roots:
        try:
            trials = find_trials(root)
        except DataError as exc:
            yield FolderReport(Path(root), root_error=exc)
            continue
        for trial_dir in trials:
            problems, notes = validation_report(trial_dir, settings)
            problems += duplicate_id_problems(trial_dir, seen)
            yield FolderReport(Path(trial_dir), problems, notes)


def duplicate_id_problems(trial_dir: str | os.PathLike, seen: dict[str, Path]) -> list[DataError]:
    """A problem when this folder's trial_id was already used by an earlier folder (``seen`` is updated)."""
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
