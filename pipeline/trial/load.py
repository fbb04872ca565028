"""Reading a trial folder: ``trial.json`` parsed, checked (:mod:`.checks`) and built (:mod:`.model`)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from pipeline.errors import DataError
from pipeline.fileio import read_json_object
from pipeline.trial.checks import description_problems
from pipeline.trial.lab import ResolvedDescription, resolve_description
from pipeline.trial.model import TRIAL_FILE, Trial, build_trial


def read_trial_json(trial_dir: str | os.PathLike) -> tuple[Path, dict[str, Any]]:
    """Parse ``trial_dir/trial.json`` (no schema check): ``(folder, spec)``."""
    folder = Path(trial_dir).resolve()
    path = folder / TRIAL_FILE
    if not folder.is_dir():
        raise DataError(trial_dir, "is not a folder")
    if not path.is_file():
        raise DataError(path, "not found (a trial folder holds trial.json)")
    return folder, read_json_object(path, "a trial folder holds trial.json")


def resolve_trial(
    trial_dir: str | os.PathLike, *, lab: str | os.PathLike | None = None
) -> tuple[ResolvedDescription | None, list[DataError]]:
    """``trial.json`` read and resolved against its lab (:mod:`pipeline.trial.lab`), not yet checked.

    Returns
    -------
    resolved : ResolvedDescription or None
        The complete description with each key's origin; None if unusable.
    problems : list of DataError
        Problems reading ``trial.json`` or the lab file, or resolving them.
    """
    try:
        folder, spec = read_trial_json(trial_dir)
    except DataError as exc:
        return None, [exc]
    return resolve_description(folder, spec, lab=lab)


def _attributed(problem: DataError, resolved: ResolvedDescription, source: str) -> DataError:
    """``problem`` (about a key of the resolved description) re-addressed to the file and key it came from."""
    where = problem.where or ""
    if problem.source != source or not where.startswith("key '") or resolved.lab_file is None:
        return problem
    key = where[len("key '") : -1]
    origin = resolved.origin_of(key)
    if origin is None or origin[0] == source:
        return problem
    file, file_key = origin
    suffix = key[len(resolved_key_prefix(key, resolved)) :]
    return DataError(file, problem.problem, where=f"key '{file_key}{suffix}'")


def resolved_key_prefix(key: str, resolved: ResolvedDescription) -> str:
    """The longest prefix of ``key`` that has an origin."""
    probe = key
    while probe and probe not in resolved.origins:
        cut = max(probe.rfind("."), probe.rfind("["))
        probe = probe[:cut] if cut > 0 else ""
    return probe


def trial_problems(
    trial_dir: str | os.PathLike, *, lab: str | os.PathLike | None = None
) -> tuple[Trial | None, list[DataError]]:
    """Load a trial and list every problem with ``trial.json`` itself.

    A ``schema_version`` 2 ``trial.json`` is first resolved against its lab
    description (``lab``: the file given with ``--lab``; see :mod:`pipeline.trial.lab`),
    and a problem with a key the lab supplied names the lab file and its key.

    Returns
    -------
    trial : Trial or None
        The trial when ``trial.json`` is usable, else None.
    problems : list of DataError
        Every schema violation (each naming its key), unit-by-range problems
        (body mass in grams), non-rotations, bad paths and unreadable
        calibration files. Empty when ``trial`` is usable.
    """
    resolved, problems = resolve_trial(trial_dir, lab=lab)
    if resolved is None:
        return None, problems
    folder = Path(trial_dir).resolve()
    source = str(folder / TRIAL_FILE)
    extra_roots = tuple(r for r in resolved.roots if r != folder)
    problems = [
        _attributed(p, resolved, source)
        for p in description_problems(folder, resolved.spec, source, extra_roots=extra_roots)
    ]
    if problems:
        return None, problems
    return build_trial(folder, resolved.spec, source, resolved=resolved), []


def load_trial(trial_dir: str | os.PathLike, *, lab: str | os.PathLike | None = None) -> Trial:
    """Load and validate one trial folder.

    Parameters
    ----------
    trial_dir : str or path-like
        Folder holding ``trial.json``.
    lab : path-like, optional
        The lab description given on the command line (``--lab``), used by a
        ``schema_version`` 2 ``trial.json`` that names none itself.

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
    trial, problems = trial_problems(trial_dir, lab=lab)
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
