"""A results folder's record of the runs into it: the manifest, the journal of a run in progress, reruns.

``groundrun run`` and ``groundrun process`` record every file they wrote in ``manifest.json``
(``outputs``) with its SHA-256 (``output_sha256``). The next run into the same folder reads
that manifest before it writes anything (:func:`read_previous_run`, checked against
``data_schemas/manifest.schema.json``); once its own outputs are written, it deletes the
previous run's outputs it did not write again — the check figures of trials no longer in
the batch, an ``overlay.csv`` when no trial is accepted any more — and records in its
manifest whether its outputs are byte for byte those of the previous run
(:func:`compare_and_clean`).

A run that is killed never gets to write its manifest. So before it writes any output a run
replaces ``manifest.json`` by a manifest saying ``"status": "running"`` (which keeps the list
of what groundrun wrote into the folder before), and records each file in
``manifest.journal`` as it writes it, the SHA-256 of its bytes before they are renamed into
place (:class:`RunJournal`, told of every write by :func:`pipeline.fileio.observe_writes`).
The finished manifest (``"status": "finished"``) replaces it at the end and the journal
goes. A folder whose last run did not finish is therefore never taken for a finished one:
:func:`check_run_finished` refuses to read its tables, and the next run into it takes the
killed run's files as groundrun's (and the run as unfinished), replacing or removing them by
the rules below.

Only files a previous manifest or journal lists as groundrun's outputs are ever deleted, and
of those only files that still hold the bytes groundrun wrote: a file someone changed since
is kept and named in the manifest. A path in the manifest that leaves the results folder is
never followed.

What differs between two runs of the same trials and settings into the same folder is
confined to ``manifest.json``: its ``started_utc``, ``finished_utc`` and ``previous_run``
(and ``python``, ``platform`` and ``groundrun_version`` when those changed). Every other
output is byte-identical (tested).
"""

from __future__ import annotations

import json
import os
import threading
import weakref
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from pipeline import __version__
from pipeline.errors import DataError
from pipeline.fileio import (
    observe_writes,
    read_json_object,
    sha256_of_file,
    unobserve_writes,
    write_json_atomic,
)
from pipeline.schemas import validate_instance

MANIFEST_NAME = "manifest.json"
#: The record of a run in progress: one JSON object a line, appended as each file is written.
JOURNAL_NAME = "manifest.journal"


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
        For a run that did not finish: the files it wrote (from its journal) and the
        outputs groundrun wrote into the folder before it.
    finished : bool
        False when that run was killed or stopped by an error before its manifest.
    earlier : dict of str to tuple of (str or None)
        For a run that did not finish: the SHA-256 of the outputs of the runs before it,
        which a file it did not get to replace still holds.
    """

    started_utc: str | None
    outputs: dict[str, str | None]
    finished: bool = True
    earlier: dict[str, tuple[str | None, ...]] = field(default_factory=dict)

    def digests(self, name: str) -> tuple[str | None, ...]:
        """Every SHA-256 groundrun is known to have written at ``name`` (None: unknown)."""
        return (self.outputs.get(name), *self.earlier.get(name, ()))


def read_previous_run(out_dir: str | os.PathLike, *, overwrite: bool = False) -> PreviousRun | None:
    """The previous run's record from ``out_dir/manifest.json`` (and its journal); None when there is none.

    A ``manifest.json`` that is not groundrun's (no ``groundrun_version``) counts as none:
    then nothing is deleted. A groundrun manifest is checked against its schema, and one
    that cannot be read (cut short, edited) is a :class:`DataError`, since without it the
    files groundrun wrote cannot be told from anyone else's; with ``overwrite``
    (``--force``) it counts as none. Paths that are absolute or climb out of ``out_dir``
    (``..``) are dropped.

    Parameters
    ----------
    out_dir : path-like
        The results folder, before this run writes into it.
    overwrite : bool
        Take an unreadable manifest as none instead of refusing it.

    Returns
    -------
    PreviousRun or None

    Raises
    ------
    DataError
        Naming the manifest (or journal) and the line or key.
    """
    path = Path(out_dir) / MANIFEST_NAME
    if not path.is_file():
        return None
    try:
        manifest = read_json_object(path, "the previous run's manifest")
        if "groundrun_version" not in manifest:
            return None
        validate_instance(manifest, "manifest.schema.json", source=str(path))
        if manifest.get("status") == "running":
            return _unfinished_run(Path(out_dir), manifest)
    except DataError as exc:
        if overwrite:
            return None
        raise DataError(
            exc.source,
            f"{exc.problem}: the previous run's record of its files cannot be read "
            "(--force to write anyway; nothing of the previous run is then removed)",
            where=exc.where,
        ) from None
    hashes = manifest.get("output_sha256") or {}
    outputs = {}
    for name in manifest["outputs"]:
        relative = _inside(name)
        if relative is not None and relative != MANIFEST_NAME:
            outputs[relative] = hashes.get(name)
    return PreviousRun(started_utc=manifest["started_utc"], outputs=outputs)


def _unfinished_run(out: Path, manifest: dict[str, Any]) -> PreviousRun:
    # A run killed before its manifest: what it wrote is in its journal, and what groundrun
    # wrote into the folder before it is in its "running" manifest.
    earlier = {}
    for name, digests in (manifest.get("known_sha256") or {}).items():
        relative = _inside(name)
        if relative is not None and relative != MANIFEST_NAME:
            earlier[relative] = tuple(digests) or (None,)
    outputs = {name: None for name in earlier}
    outputs.update(_journal_writes(out / manifest.get("journal", JOURNAL_NAME))[0])
    return PreviousRun(
        started_utc=manifest["started_utc"], outputs=outputs, finished=False, earlier=earlier
    )


def _journal_writes(path: Path) -> tuple[dict[str, str], list[str]]:
    """A journal's files written (path to SHA-256) and temporary files begun, in order.

    A last line without its line end (the kill came while it was appended) is ignored.
    """
    written: dict[str, str] = {}
    begun: list[str] = []
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return written, begun  # killed before its first write
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(path, f"cannot be read ({exc})") from None
    lines = text.split("\n")
    for number, line in enumerate(lines[:-1], start=1):  # lines[-1]: "" or a torn line
        try:
            entry = json.loads(line)
            name = _inside(entry["path"])
            if "sha256" in entry:
                digest = entry["sha256"]
                if not isinstance(digest, str):
                    raise TypeError
                if name is not None:
                    written[name] = digest
            else:
                temporary = _inside(entry["writing"])
                if temporary is not None:
                    begun.append(temporary)
        except (ValueError, KeyError, TypeError):
            raise DataError(
                path,
                "not a journal of groundrun's (a line is not its record)",
                where=f"line {number}",
            ) from None
    return written, begun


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
        elif _still_ours(out, path, previous.digests(name)):
            path.unlink()
            removed.append(name)
        else:
            kept.append(name)
    added = sorted(set(current) - set(previous.outputs) - stamped)
    known = (previous.outputs.keys() & current.keys()) - stamped
    hashed = all(previous.outputs[name] is not None for name in known)
    changed = sorted(name for name in known if previous.outputs[name] not in (None, current[name]))
    identical = previous.finished and not (changed or added or removed or kept)
    record = {
        "started_utc": previous.started_utc,
        "outputs_identical": identical if hashed or not identical else None,
        "changed": changed,
        "added": added,
        "removed": removed,
        "kept": kept,
    }
    if not previous.finished:
        # its outputs are not compared: it did not write them all
        record.update(finished=False, outputs_identical=False)
    return record


def _still_ours(out: Path, path: Path, digests: tuple[str | None, ...]) -> bool:
    # Deleted only when it is a regular file inside the folder (no symlink out of it)
    # that still holds what groundrun wrote (when the manifest says what that was).
    if path.is_symlink() or not path.is_file() or out not in path.resolve().parents:
        return False
    return None in digests or sha256_of_file(path) in digests


def describe_previous_run(record: dict[str, Any]) -> str:
    """One line comparing a rerun's outputs with the previous run's (the manifest's ``previous_run``)."""
    counts = [f"{len(record[key])} {key}" for key in ("changed", "added", "removed") if record[key]]
    if record["kept"]:
        counts.append(f"{len(record['kept'])} kept (changed since groundrun wrote them)")
    if record.get("finished") is False:
        return (
            f"the previous run into this folder (started {record['started_utc']}) did not "
            "finish; its files were replaced or removed: "
            + (", ".join(counts) or "none left over")
            + " (manifest.json: previous_run)"
        )
    if record["outputs_identical"]:
        return "outputs byte-identical to the previous run's"
    if not counts:
        return "outputs: the same files as the previous run's (its manifest holds no hashes to compare)"
    return (
        "outputs against the previous run's: "
        + ", ".join(counts)
        + " (manifest.json: previous_run)"
    )


class RunJournal:
    """A run in progress in a results folder: its "running" manifest and the journal of its writes.

    :meth:`start` replaces ``manifest.json`` by a manifest saying the folder's run is in
    progress (listing what groundrun wrote there before, so that a chain of killed runs
    loses nothing), and from then on every atomic write into the folder in this process is
    appended to ``manifest.journal``: the temporary file when it is begun, the file's
    SHA-256 when it is complete and about to be renamed into place. :meth:`finish` writes the
    finished manifest and removes the journal. A kill at any point leaves a folder whose
    manifest says its run did not finish, and whose journal names every file of that run
    that may have reached its name.

    Parameters
    ----------
    out_dir : path-like
        The results folder.
    previous : PreviousRun or None
        What the folder held before (:func:`read_previous_run`), read before this run.
    started_utc : str
        When this run began.
    command : str
        ``"run"`` or ``"process"``.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike,
        previous: PreviousRun | None,
        *,
        started_utc: str,
        command: str,
    ):
        self.out = Path(out_dir)
        self.previous = previous
        self.started_utc = started_utc
        self.command = command
        self._root = self.out.resolve()
        self._journal = self.out / JOURNAL_NAME
        self._written: dict[str, Path] = {}
        self._lock = threading.Lock()
        self._handle: Any = None  # the journal, open for appending from start() to finish()

    @classmethod
    def start(
        cls,
        out_dir: str | os.PathLike,
        previous: PreviousRun | None,
        *,
        started_utc: str,
        command: str,
    ) -> RunJournal:
        """Mark the folder's run as in progress and begin recording its writes (see the class)."""
        journal = cls(out_dir, previous, started_utc=started_utc, command=command)
        known: dict[str, list[str | None]] = {}
        if previous is not None:
            for name in sorted(previous.outputs):
                known[name] = list(dict.fromkeys(previous.digests(name)))
            _remove_leftover_temporaries(journal)
        write_json_atomic(
            journal.out / MANIFEST_NAME,
            {
                "groundrun_version": __version__,
                "status": "running",
                "command": command,
                "started_utc": started_utc,
                "journal": JOURNAL_NAME,
                "outputs": sorted(known),
                "known_sha256": known,
            },
        )
        journal._handle = open(journal._journal, "w", encoding="utf-8")  # closed by finish()
        observe_writes(journal)
        _ACTIVE[journal._root] = journal
        return journal

    def _relative(self, path: Path) -> str | None:
        try:
            name = path.resolve().relative_to(self._root).as_posix()
        except ValueError:
            return None  # written elsewhere
        return None if name in (MANIFEST_NAME, JOURNAL_NAME) else name

    def _append(self, entry: dict[str, str]) -> None:
        # flushed line by line: what reached the kernel survives a kill of this process
        with self._lock:
            self._handle.write(json.dumps(entry) + "\n")
            self._handle.flush()

    def writing(self, destination: Path, tmp: Path) -> None:
        """A temporary file of an output was created (:func:`pipeline.fileio.atomic_path`)."""
        name = self._relative(destination)
        if name is not None:
            self._append(
                {"path": name, "writing": Path(tmp).resolve().relative_to(self._root).as_posix()}
            )

    def written(self, destination: Path, tmp: Path) -> None:
        """An output is complete in ``tmp`` and about to be renamed to ``destination``."""
        name = self._relative(destination)
        if name is not None:
            self._append({"path": name, "sha256": sha256_of_file(tmp)})
            with self._lock:
                self._written[name] = self.out / name

    def written_paths(self) -> list[Path]:
        """Every output this run wrote so far, in the order first written."""
        with self._lock:
            return list(self._written.values())

    def finish(self, manifest: dict[str, Any]) -> Path:
        """Write the finished ``manifest.json`` (``"status": "finished"``) and remove the journal."""
        unobserve_writes(self)
        _ACTIVE.pop(self._root, None)
        self._handle.close()
        manifest.setdefault("command", self.command)
        manifest["status"] = "finished"
        path = write_json_atomic(self.out / MANIFEST_NAME, manifest)
        self._journal.unlink(missing_ok=True)
        return path


# The journal of each folder's run in progress in this process (held by the run itself).
_ACTIVE: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def finish_run(out_dir: str | os.PathLike, manifest: dict[str, Any]) -> Path:
    """Write the finished ``out_dir/manifest.json``: :meth:`RunJournal.finish` of the folder's run.

    Without a run in progress there (a caller that started no journal), the manifest is
    written all the same, marked finished.
    """
    journal = _ACTIVE.get(Path(out_dir).resolve())
    if journal is not None:
        return journal.finish(manifest)
    manifest["status"] = "finished"
    return write_json_atomic(Path(out_dir) / MANIFEST_NAME, manifest)


def _remove_leftover_temporaries(journal: RunJournal) -> None:
    # The temporary files a killed run had begun (a kill mid-write leaves one): groundrun's,
    # named in its journal, and of no use.
    if journal.previous is None or journal.previous.finished:
        return
    for name in _journal_writes(journal.out / JOURNAL_NAME)[1]:
        path = journal.out / name
        if path.is_file() and not path.is_symlink():
            path.unlink()


def check_run_finished(results: str | os.PathLike) -> None:
    """Refuse a results folder whose last run did not finish (its manifest says it is running).

    A folder without a manifest (written by an earlier version, or an analyst's copy of
    the tables) passes; a manifest that cannot be read is a :class:`DataError`.

    Raises
    ------
    DataError
        Naming ``manifest.json``: the run was killed or stopped by an error, so the
        folder's tables may be those of an earlier run or incomplete.
    """
    path = Path(results) / MANIFEST_NAME
    if not path.is_file():
        return
    manifest = read_json_object(path, "the run's manifest")
    if manifest.get("status") == "running":
        raise DataError(
            path,
            f"the `groundrun {manifest.get('command', 'run')}` into this folder (started "
            f"{manifest.get('started_utc')}) did not finish: it was killed or stopped by an "
            "error, so its outputs are incomplete; run it again",
        )
    validate_instance(manifest, "manifest.schema.json", source=str(path))
