"""Reading a trial folder: ``trial.json`` parsed, checked (:mod:`.checks`) and built (:mod:`.model`)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from pipeline.errors import DataError
from pipeline.fileio import open_raw
from pipeline.trial.checks import description_problems
from pipeline.trial.model import TRIAL_FILE, Trial, build_trial


def read_trial_json(trial_dir: str | os.PathLike) -> tuple[Path, dict[str, Any]]:
    """Parse ``trial_dir/trial.json`` (no schema check): ``(folder, spec)``."""
    folder = Path(trial_dir).resolve()
    path = folder / TRIAL_FILE
    if not folder.is_dir():
        raise DataError(trial_dir, "is not a folder")
    if not path.is_file():
        raise DataError(path, "not found (a trial folder holds trial.json)")
    try:
        with open_raw(path, "r", encoding="utf-8") as handle:
            spec = json.load(handle)
    except json.JSONDecodeError as exc:
        raise DataError(
            path, f"not valid JSON ({exc.msg})", where=f"line {exc.lineno}, column {exc.colno}"
        ) from None
    except UnicodeDecodeError:
        raise DataError(path, "not UTF-8 text") from None
    if not isinstance(spec, dict):
        raise DataError(path, "must hold a JSON object", where="key '(top level)'")
    return folder, spec


def trial_problems(trial_dir: str | os.PathLike) -> tuple[Trial | None, list[DataError]]:
    """Load a trial and list every problem with ``trial.json`` itself.

    Returns
    -------
    trial : Trial or None
        The trial when ``trial.json`` is usable, else None.
    problems : list of DataError
        Every schema violation (each naming its key), unit-by-range problems
        (body mass in grams), non-rotations, bad paths and unreadable
        calibration files. Empty when ``trial`` is usable.
    """
    try:
        folder, spec = read_trial_json(trial_dir)
    except DataError as exc:
        return None, [exc]
    source = str(folder / TRIAL_FILE)
    problems = description_problems(folder, spec, source)
    if problems:
        return None, problems
    return build_trial(folder, spec, source), []


def load_trial(trial_dir: str | os.PathLike) -> Trial:
    """Load and validate one trial folder.

    Parameters
    ----------
    trial_dir : str or path-like
        Folder holding ``trial.json``.

    Returns
    -------
    Trial
        With plates converted to SI (calibration torque rows in N·m) and every
        path checked to stay inside the folder.

    Raises
    ------
    DataError
        The first problem found, naming the key (see :func:`trial_problems`
        for all of them).
    """
    trial, problems = trial_problems(trial_dir)
    if problems:
        first = problems[0]
        more = (
            f" (and {len(problems) - 1} more problem(s); run 'groundrun validate')"
            if len(problems) > 1
            else ""
        )
        raise DataError(first.source, first.problem + more, where=first.where)
    assert trial is not None
    return trial


def find_trials(root: str | os.PathLike) -> list[Path]:
    """Trial folders at ``root``: ``root`` itself if it holds ``trial.json``, else its sub-folders that do.

    Parameters
    ----------
    root : str or path-like
        A trial folder or a folder of trial folders (one level deep).

    Returns
    -------
    list of Path
        Sorted by name.

    Raises
    ------
    DataError
        If ``root`` is not a folder or holds no trial folder.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataError(root, "is not a folder")
    if (root / TRIAL_FILE).is_file():
        return [root]
    found = sorted(
        child for child in root.iterdir() if child.is_dir() and (child / TRIAL_FILE).is_file()
    )
    if not found:
        raise DataError(root, f"holds no {TRIAL_FILE} and no sub-folder with one")
    return found
