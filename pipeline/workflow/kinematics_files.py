"""The files that ``trial.json``'s ``kinematics`` section names: resolved inside the trial folder, hashed."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import sha256_of_file


def kinematics_path(
    trial_dir: Path,
    spec: Mapping[str, Any],
    key: str,
    *,
    spec_source: str,
    required: bool = True,
    inside: bool = True,
) -> Path | None:
    """The path ``kinematics.<key>`` names, relative to ``trial_dir`` (None if absent and not required)."""
    value = spec.get(key)
    if value is None or value == "":
        if required:
            raise DataError(
                spec_source, "required for this format", where=f"key 'kinematics.{key}'"
            )
        return None
    if not isinstance(value, str):
        raise DataError(
            spec_source, f"must be a path (string), got {value!r}", where=f"key 'kinematics.{key}'"
        )
    return resolve_path(
        trial_dir, value, where=f"key 'kinematics.{key}'", spec_source=spec_source, inside=inside
    )


def resolve_path(
    trial_dir: Path, value: str, *, where: str, spec_source: str, inside: bool = True
) -> Path:
    """``value`` relative to ``trial_dir``; with ``inside``, refused if it leaves the folder."""
    path = Path(value)
    if not path.is_absolute():
        path = trial_dir / path
    if inside:
        try:
            path.resolve().relative_to(trial_dir.resolve())
        except ValueError:
            raise DataError(
                spec_source, f"{value!r} is outside the trial folder", where=where
            ) from None
    return path


def record_file(files: dict, key: str, path: Path) -> None:
    """Record ``path`` and its SHA-256 as ``files[key]`` (the provenance), refusing a missing file."""

    try:
        digest = sha256_of_file(path)
    except FileNotFoundError:
        raise DataError(path, "file not found") from None
    except IsADirectoryError:
        raise DataError(path, "is a folder, not a file") from None
    files[key] = {"path": os.fspath(path), "sha256": digest}


def nan_stat(function, values: np.ndarray) -> float | None:
    """``function`` (np.nanmedian, np.nanmax) of the finite values, or None if there are none."""
    values = np.asarray(values, dtype=float)
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return None
    plain = {np.nanmedian: np.median, np.nanmax: np.max}.get(function, function)
    return float(plain(finite))


def main_file(files: Mapping[str, Any]) -> str:
    """The landmark file recorded in ``files`` (named in errors)."""
    for key in ("points_2d", "points_3d"):
        if key in files:
            return files[key]["path"]
    return "the landmark file"
