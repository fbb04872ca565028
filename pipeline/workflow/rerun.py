"""A rerun into an existing results folder: compared with the previous run, and cleaned of what it no longer holds.

``groundrun run`` records every file it wrote in ``manifest.json`` (``outputs``) with its
SHA-256 (``output_sha256``). The next run into the same folder reads that manifest before
it writes anything (:func:`read_previous_run`); once its own outputs are written, it
deletes the previous run's outputs it did not write again — the check figures of trials
no longer in the batch, an ``overlay.csv`` when no trial is accepted any more — and records
in its manifest whether its outputs are byte for byte those of the previous run
(:func:`compare_and_clean`).

Only files the previous manifest lists as groundrun's outputs are ever deleted, and of
those only files that still hold the bytes groundrun wrote: a file someone changed since
is kept and named in the manifest. A path in the manifest that leaves the results folder
is never followed.

What differs between two runs of the same trials and settings into the same folder is
confined to ``manifest.json``: its ``started_utc``, ``finished_utc`` and ``previous_run``
(and ``python``, ``platform`` and ``groundrun_version`` when those changed). Every other
output is byte-identical (tested).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

from pipeline.fileio import sha256_of_file

MANIFEST_NAME = "manifest.json"


@dataclass(frozen=True)
class PreviousRun:
    """What the manifest of the run before this one says it wrote.

    Attributes
    ----------
    started_utc : str or None
        When that run began (its manifest's ``started_utc``).
    outputs : dict of str to (str or None)
        Each output, as a path relative to the results folder (``/``-separated), with its
        SHA-256 when the manifest records one (None for manifests older than the hashes).
    """

    started_utc: str | None
    outputs: dict[str, str | None]


def read_previous_run(out_dir: str | os.PathLike) -> PreviousRun | None:
    """The previous run's record from ``out_dir/manifest.json``; None when there is none.

    A manifest that cannot be read or is not groundrun's counts as none: then nothing is
    deleted. Paths that are absolute or climb out of ``out_dir`` (``..``) are dropped.

    Parameters
    ----------
    out_dir : path-like
        The results folder, before this run writes into it.

    Returns
    -------
    PreviousRun or None
    """
    path = Path(out_dir) / MANIFEST_NAME
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(manifest, dict) or "groundrun_version" not in manifest:
        return None
    listed = manifest.get("outputs")
    hashes = manifest.get("output_sha256")
    hashes = hashes if isinstance(hashes, dict) else {}
    if not isinstance(listed, list):
        return None
    outputs = {}
    for name in listed:
        relative = _inside(name)
        if relative is not None and relative != MANIFEST_NAME:
            digest = hashes.get(name)
            outputs[relative] = digest if isinstance(digest, str) else None
    started = manifest.get("started_utc")
    return PreviousRun(started_utc=started if isinstance(started, str) else None, outputs=outputs)


def _inside(name: Any) -> str | None:
    # A manifest path kept only when it names a file below the results folder.
    if not isinstance(name, str) or not name or "\\" in name:
        return None
    path = PurePosixPath(name)
    if path.is_absolute() or any(part in ("..", ".", "") for part in name.split("/")):
        return None
    return str(path)


def output_hashes(
    out_dir: str | os.PathLike, written: Iterable[str | os.PathLike]
) -> dict[str, str]:
    """SHA-256 of each file written, keyed by its ``/``-separated path relative to ``out_dir``, sorted.

    Parameters
    ----------
    out_dir : path-like
        The results folder.
    written : iterable of path-like
        The files this run wrote (duplicates allowed).

    Returns
    -------
    dict of str to str
    """
    out = Path(out_dir)
    relative = {Path(os.path.relpath(p, out)).as_posix(): Path(p) for p in written}
    return {name: sha256_of_file(relative[name]) for name in sorted(relative)}


def compare_and_clean(
    out_dir: str | os.PathLike,
    previous: PreviousRun | None,
    current: dict[str, str],
    *,
    stamped: Iterable[str] = (),
) -> dict[str, Any] | None:
    """Delete the previous run's outputs this run did not write; compare the rest.

    Parameters
    ----------
    out_dir : path-like
        The results folder, after this run wrote its outputs (not yet the manifest).
    previous : PreviousRun or None
        From :func:`read_previous_run`, read before this run wrote anything.
    current : dict of str to str
        This run's outputs and their SHA-256 (:func:`output_hashes`).
    stamped : iterable of str
        Outputs this run writes after its manifest's record is made, which show the run's
        own time (a page made from the manifest): listed among the outputs, never
        deleted as stale, never compared.

    Returns
    -------
    dict or None
        The manifest's ``previous_run`` record (None without a previous run):
        ``started_utc``; ``outputs_identical`` (True when this run wrote the same files
        with the same bytes and none was left over; None when the previous manifest
        holds no hashes); ``changed`` and ``added`` (this run's outputs whose bytes
        differ from, or that were not among, the previous run's); ``removed`` (the
        previous run's outputs this run did not write: deleted, or already gone);
        ``kept`` (such outputs changed since groundrun wrote them, so left alone).
    """
    if previous is None:
        return None
    out = Path(out_dir).resolve()
    stamped = set(stamped)
    removed, kept = [], []
    for name in sorted(set(previous.outputs) - set(current) - stamped):
        path = out / name
        if not (path.exists() or path.is_symlink()):
            removed.append(name)
        elif _still_ours(out, path, previous.outputs[name]):
            path.unlink()
            removed.append(name)
        else:
            kept.append(name)
    added = sorted(set(current) - set(previous.outputs) - stamped)
    known = (previous.outputs.keys() & current.keys()) - stamped
    hashed = all(previous.outputs[name] is not None for name in known)
    changed = sorted(name for name in known if previous.outputs[name] not in (None, current[name]))
    identical = not (changed or added or removed or kept)
    return {
        "started_utc": previous.started_utc,
        "outputs_identical": identical if hashed or not identical else None,
        "changed": changed,
        "added": added,
        "removed": removed,
        "kept": kept,
    }


def _still_ours(out: Path, path: Path, digest: str | None) -> bool:
    # Deleted only when it is a regular file inside the folder (no symlink out of it)
    # that still holds what groundrun wrote (when the manifest says what that was).
    if path.is_symlink() or not path.is_file() or out not in path.resolve().parents:
        return False
    return digest is None or sha256_of_file(path) == digest
