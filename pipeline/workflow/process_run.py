"""``groundrun process`` as a recorded run: the batch's tables and series, with a manifest.

:func:`process_folders` is what ``groundrun process TRIALS... --out DIR`` calls. It processes
the trial folders as :func:`pipeline.workflow.batch.process_roots` does, and keeps the same
record of the results folder as ``groundrun run`` (:mod:`pipeline.workflow.rerun`):
``DIR/manifest.json`` with the input files' and lab descriptions' SHA-256, the settings,
the versions and every output with its SHA-256; for a rerun into the same folder, whether
the outputs are byte for byte the previous run's, and the previous run's outputs this one
did not write removed by the same rules as ``run``'s (only files a previous manifest lists
that still hold the bytes groundrun wrote). While it runs the folder's manifest says so, and
a journal records each file as it is written, so that a killed ``process`` is never taken
for a finished one.
"""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.errors import DataError
from pipeline.fileio import LOCK_NAME, hold_output_lock
from pipeline.trial import find_trials
from pipeline.workflow.batch import process_roots
from pipeline.workflow.outputs import ProcessResult, check_output_folder, unrecorded_outputs
from pipeline.workflow.rerun import (
    RunJournal,
    compare_and_clean,
    output_hashes,
    read_previous_run,
)
from pipeline.workflow.run import build_manifest


@dataclass
class ProcessRun:
    """What :func:`process_folders` produced: the batch and the manifest written with it."""

    process: ProcessResult
    manifest: dict[str, Any] = field(default_factory=dict)


def process_folders(
    roots: Iterable[str | os.PathLike],
    *,
    settings: Mapping[str, Mapping[str, Any]],
    out_dir: str | os.PathLike,
    progress: bool = True,
    backend: str = "serial",
    workers: int | None = None,
    scheduler: str | None = None,
    overwrite: bool = False,
    lab: str | os.PathLike | None = None,
    fits: bool = False,
) -> ProcessRun:
    """Process every trial folder under ``roots`` into ``out_dir``, with a manifest.

    Parameters
    ----------
    roots : iterable of path-like
        Trial folders, or folders of trial folders.
    settings, out_dir, progress, backend, workers, scheduler, overwrite, lab, fits
        As for :func:`pipeline.workflow.batch.process_roots`.

    Returns
    -------
    ProcessRun
        The batch (as :func:`~pipeline.workflow.batch.process_roots` returns it) and the
        manifest, whose ``previous_run`` compares this run's outputs with the previous
        run's into the same folder.

    Raises
    ------
    UsageError
        For an output folder that cannot take the results (see
        :func:`pipeline.workflow.outputs.check_output_folder`), that another command is
        writing into (:func:`pipeline.fileio.hold_output_lock`), or that an earlier groundrun
        left without a manifest (:func:`pipeline.workflow.outputs.unrecorded_outputs`,
        unless ``overwrite``).
    DataError
        For a previous manifest in ``out_dir`` that cannot be read (unless ``overwrite``).
    """
    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    roots = list(roots)
    trial_dirs = _trial_folders(roots)
    check_output_folder(out_dir, trial_dirs, roots=roots, overwrite=overwrite)
    out = Path(out_dir)
    # one run at a time writes into a folder: a second is refused here, before any work
    with hold_output_lock(out / LOCK_NAME, command="groundrun process", target=out_dir):
        return _process_locked(
            roots, trial_dirs, out, settings=settings, started=started, progress=progress,
            backend=backend, workers=workers, scheduler=scheduler, overwrite=overwrite,
            lab=lab, fits=fits,
        )  # fmt: skip


def _process_locked(
    roots: list[str | os.PathLike],
    trial_dirs: list[Path],
    out: Path,
    *,
    settings: Mapping[str, Mapping[str, Any]],
    started: str,
    progress: bool,
    backend: str,
    workers: int | None,
    scheduler: str | None,
    overwrite: bool,
    lab: str | os.PathLike | None,
    fits: bool,
) -> ProcessRun:
    previous = read_previous_run(out, overwrite=overwrite)
    if previous is None:  # a folder of an earlier groundrun without its record?
        previous = unrecorded_outputs(out, overwrite=overwrite)
    journal = RunJournal.start(out, previous, started_utc=started, command="process")
    processed = process_roots(
        roots,
        settings=settings,
        out_dir=out,
        progress=progress,
        backend=backend,
        workers=workers,
        scheduler=scheduler,
        overwrite=overwrite,
        lab=lab,
        fits=fits,
    )
    options = {
        "roots": [str(root) for root in roots],
        "backend": backend,
        "workers": workers,
        "scheduler": scheduler,
        "lab": None if lab is None else str(lab),
        "fits": fits,
    }
    manifest = build_manifest(
        _common_root(roots, trial_dirs),
        trial_dirs,
        settings,
        started=started,
        options=options,
        lab=lab,
    )
    manifest["command"] = "process"
    hashes = output_hashes(out, journal.written_paths())
    manifest["outputs"] = sorted(hashes)
    manifest["output_sha256"] = hashes
    manifest["previous_run"] = compare_and_clean(out, previous, hashes)
    manifest["n_trials"] = len(trial_dirs)
    manifest["n_processed"] = len(processed.trials)
    manifest["n_failed"] = len(processed.failed)
    journal.finish(manifest)
    return ProcessRun(process=processed, manifest=manifest)


def _trial_folders(roots: list[str | os.PathLike]) -> list[Path]:
    # The trial folders process_roots will process: a root without any is its failed row.
    unique: dict[Path, Path] = {}
    for root in roots:
        try:
            found = find_trials(root)
        except DataError:
            continue
        for trial_dir in found:
            unique.setdefault(Path(trial_dir).resolve(), Path(trial_dir))
    return list(unique.values())


def _common_root(roots: list[str | os.PathLike], trial_dirs: list[Path]) -> Path:
    # The manifest's inputs are relative to one folder: the root given, or the folders'
    # common parent when several were given.
    if len(roots) == 1:
        return Path(roots[0])
    folders = [str(Path(p).resolve()) for p in [*roots, *trial_dirs]]
    return Path(os.path.commonpath(folders)) if folders else Path(".")
