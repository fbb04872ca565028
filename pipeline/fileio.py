"""I/O at the edges: read-only opening of raw data, atomic writes, hashes.

Raw data are only ever opened for reading, and nothing is written beside them.
Every output goes to a temporary file in the destination folder and is then
renamed into place, so that a reader never sees half a file and a killed run
leaves no truncated output behind.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import tempfile
import weakref
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from pipeline.errors import DataError, UsageError


def open_raw(path: str | os.PathLike, mode: str = "r", **kwargs: Any) -> IO:
    """Open a raw data file read-only (``"r"`` or ``"rb"`` only)."""
    if mode not in ("r", "rb"):
        raise ValueError(f"raw data are opened read-only, not with mode {mode!r}")
    return open(path, mode, **kwargs)


#: Encodings tried in order for a raw text file: UTF-8 (with or without the byte-order mark
#: Windows Notepad and Excel write), then Windows-1252 (Excel's "ANSI" on western
#: systems), then Latin-1 (which decodes any byte).
TEXT_ENCODINGS = ("utf-8-sig", "cp1252", "latin-1")


def read_raw_text(path: str | os.PathLike) -> tuple[str, str]:
    r"""A raw text file's text and the encoding it was read with (:data:`TEXT_ENCODINGS`).

    Line endings are kept as written (``\r\n`` from Windows); ``str.splitlines``
    handles them all.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "excel.csv"
    >>> _ = path.write_bytes(b"\xef\xbb\xbfFz [N];t\r\n1,5;0\r\n")
    >>> text, encoding = read_raw_text(path)
    >>> text.splitlines(), encoding
    (['Fz [N];t', '1,5;0'], 'utf-8-sig')
    >>> _ = path.write_bytes("Temperatur [°C]".encode("cp1252"))
    >>> read_raw_text(path)
    ('Temperatur [°C]', 'cp1252')
    """
    with open_raw(path, "rb") as handle:
        data = handle.read()
    for encoding in TEXT_ENCODINGS:
        try:
            return data.decode(encoding), encoding
        except UnicodeDecodeError:
            continue
    raise AssertionError("latin-1 decodes any byte")  # pragma: no cover


# Who is told of each atomic write (a run's journal, pipeline.workflow.rerun): held weakly,
# so that a run that stopped by an exception stops recording once it is gone.
_WRITE_OBSERVERS: weakref.WeakSet = weakref.WeakSet()


def observe_writes(observer: Any) -> None:
    """Tell ``observer`` of every atomic write in this process until it is dropped or :func:`unobserve_writes`.

    ``observer.writing(destination, tmp)`` is called when the temporary file is created,
    ``observer.written(destination, tmp)`` once it is complete and about to be renamed
    into place, so that a record of what was written survives a kill at any point.
    The observer is held weakly.
    """
    _WRITE_OBSERVERS.add(observer)


def unobserve_writes(observer: Any) -> None:
    """Stop telling ``observer`` of writes (see :func:`observe_writes`)."""
    _WRITE_OBSERVERS.discard(observer)


@contextlib.contextmanager
def atomic_path(destination: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``destination``; rename it into place on success.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(folder / "out.txt") as tmp:
    ...     _ = tmp.write_text("done")
    >>> (folder / "out.txt").read_text()
    'done'
    """
    destination = Path(destination)
    destination.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{destination.name}.", suffix=".tmp", dir=destination.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        for observer in list(_WRITE_OBSERVERS):
            observer.writing(destination, tmp)
        yield tmp
        # mkstemp creates 0600; give the output the permissions of any new file
        # (0666 less the umask) so that colleagues can read the results.
        os.chmod(tmp, 0o666 & ~_current_umask())
        for observer in list(_WRITE_OBSERVERS):
            observer.written(destination, tmp)
        os.replace(tmp, destination)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def prepare_output_folder(folder: str | os.PathLike, *, option: str = "--out") -> Path:
    """Create ``folder`` if needed and prove that files can be written into it.

    Called before any work is done, so that an output folder that cannot take the
    results fails at once with one line instead of after the whole batch.

    Parameters
    ----------
    folder : path-like
        The output folder. The empty string is refused (it would mean the current
        directory by accident).
    option : str
        The option named in the error.

    Returns
    -------
    Path

    Raises
    ------
    UsageError
        For an empty name, a path naming a file, or a folder that cannot be
        created or written (read-only, no permission).
    """
    if not str(os.fspath(folder)).strip():
        raise UsageError(f"{option}: an empty folder name; give the folder to write into")
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {folder}: is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".groundrun-write-check.", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UsageError(f"{option} {folder}: cannot write there ({exc.strerror or exc})") from None
    return path


# flock's errors on a file system that does not support it
_NO_LOCKS = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL}

#: The lock file a command holds in its output folder while it writes there
#: (:func:`hold_output_lock`); gone when the command ends, left unlocked by a killed one.
LOCK_NAME = ".groundrun.lock"


@contextlib.contextmanager
def hold_output_lock(
    lock_path: str | os.PathLike, *, command: str, option: str = "--out", target: Any = None
) -> Iterator[Path]:
    """Hold an advisory lock (``flock``) on ``lock_path`` while a command writes its outputs.

    A second command asking for the same lock is refused at once, before it does any work,
    with the PID of the command that holds it: two runs writing into one folder at once
    would interleave their files and each take the other's for stale. The kernel drops the
    lock when its holder ends, also when it is killed, so a killed run never locks the folder
    out; its lock file is then left behind, unlocked, and taken over by the next command.
    The holder removes the file when it is done. On a file system without ``flock`` (some
    network shares) the command goes on unlocked.

    Parameters
    ----------
    lock_path : path-like
        The lock file (:data:`LOCK_NAME` in a results folder), whose folder exists.
    command : str
        What holds it (``"groundrun run"``), written into the file for the refusal's message.
    option, target
        Named in the refusal: ``"--out RESULTS"`` (``target``: the folder or file given,
        by default the lock file's folder).

    Yields
    ------
    Path
        The lock file.

    Raises
    ------
    UsageError
        When another process holds the lock (exit status 2: the output cannot be written now).
    """
    path = Path(lock_path)
    target = path.parent if target is None else target
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 4096).decode("utf-8", "replace").strip() or "PID unknown"
            os.close(fd)
            raise UsageError(
                f"{option} {target}: another groundrun is writing there ({holder}); "
                "wait for it to finish, or write elsewhere"
            ) from None
        except OSError as exc:
            if exc.errno not in _NO_LOCKS:
                os.close(fd)
                raise
            break  # a file system without flock (some network shares): written unlocked
        # the file may have been removed by its previous holder between our open and flock:
        # then the lock is on a name that no longer exists, and is taken again
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"PID {os.getpid()}, {command}\n".encode())
        yield path
    finally:
        # removed while still locked, so that no one else locks the name being removed
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)


def check_output_file(destination: str | os.PathLike, *, option: str = "--out") -> Path:
    """Refuse an output file whose name is empty or a folder, or whose folder cannot be written.

    The folder is created if needed (see :func:`prepare_output_folder`).
    """
    if not str(os.fspath(destination)).strip():
        raise UsageError(f"{option}: an empty file name")
    path = Path(destination)
    if path.is_dir():
        raise UsageError(f"{option} {destination}: is a folder, not a file")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise UsageError(f"{option} {destination}: cannot write there ({parent} is a file)")
    prepare_output_folder(path.parent, option=option)
    return path


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(destination: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``destination`` atomically and return the path."""
    with atomic_path(destination) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(destination)


def write_json_atomic(destination: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as indented JSON atomically and return the path."""
    return write_text_atomic(
        destination, json.dumps(obj, indent=2, sort_keys=False, default=json_default) + "\n"
    )


def write_csv_atomic(destination: str | os.PathLike, frame: Any, **to_csv_kwargs: Any) -> Path:
    """Write a pandas DataFrame as CSV atomically (no index unless asked)."""
    to_csv_kwargs.setdefault("index", False)
    with atomic_path(destination) as tmp:
        frame.to_csv(tmp, **to_csv_kwargs)
    return Path(destination)


def write_parquet_atomic(destination: str | os.PathLike, frame: Any) -> Path:
    """Write a pandas DataFrame as Parquet (pyarrow) atomically."""
    with atomic_path(destination) as tmp:
        frame.to_parquet(tmp, engine="pyarrow", index=False)
    return Path(destination)


class _NonNumber(ValueError):
    @classmethod
    def refuse(cls, name: str):
        raise cls(name)


def read_json_object(path: str | os.PathLike, what: str) -> dict[str, Any]:
    """Parse a JSON file holding one object; a one-line :class:`DataError` otherwise.

    A UTF-8 byte-order mark (Windows Notepad, Excel) is accepted.
    """
    try:
        with open_raw(path, "r", encoding="utf-8-sig") as handle:
            text = handle.read()
        value = json.loads(text, parse_constant=_NonNumber.refuse)
    except _NonNumber as exc:
        # JSON has no NaN or Infinity: Python's parser accepts them, and a schema's
        # "number" would then let a NaN body mass through
        line = text[: text.find(exc.args[0])].count("\n") + 1
        raise DataError(
            path, f"{exc.args[0]} is not a JSON number; give a finite number", where=f"line {line}"
        ) from None
    except FileNotFoundError:
        raise DataError(path, f"not found ({what})") from None
    except IsADirectoryError:
        raise DataError(path, f"is a folder, not a file ({what})") from None
    except json.JSONDecodeError as exc:
        raise DataError(
            path, f"not valid JSON ({exc.msg})", where=f"line {exc.lineno}, column {exc.colno}"
        ) from None
    except UnicodeDecodeError:
        raise DataError(path, "not UTF-8 text (save it as UTF-8)") from None
    if not isinstance(value, dict):
        raise DataError(path, "must hold a JSON object", where="key '(top level)'")
    return value


def sha256_of_file(path: str | os.PathLike, *, chunk_size: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes, read read-only in chunks."""
    digest = hashlib.sha256()
    with open_raw(path, "rb") as handle:
        for block in iter(lambda: handle.read(chunk_size), b""):
            digest.update(block)
    return digest.hexdigest()


def json_default(obj: Any) -> Any:
    """``json.dump`` fallback: numpy scalars and arrays as Python values, paths as strings."""
    # numpy scalars and arrays, paths: the usual suspects in provenance dicts.
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serializable")
