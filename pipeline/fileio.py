"""I/O at the edges: read-only opening of raw data, atomic writes, hashes.

Raw data are only ever opened for reading, and nothing is written beside them.
Every output goes to a temporary file in the destination folder and is then
renamed into place, so that a reader never sees half a file and a killed run
leaves no truncated output behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any


def open_raw(path: str | os.PathLike, mode: str = "r", **kwargs: Any) -> IO:
    """Open a raw data file read-only (``"r"`` or ``"rb"`` only)."""
    if mode not in ("r", "rb"):
        raise ValueError(f"raw data are opened read-only, not with mode {mode!r}")
    return open(path, mode, **kwargs)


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
        yield tmp
        # mkstemp creates 0600; give the output the permissions of any new file
        # (0666 less the umask) so that colleagues can read the results.
        os.chmod(tmp, 0o666 & ~_current_umask())
        os.replace(tmp, destination)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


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


def sha256_of_file(path: str | os.PathLike, *, chunk_size: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes, read read-only in chunks."""
    digest = hashlib.sha256()
    with open_raw(path, "rb") as handle:
        for block in iter(lambda: handle.read(chunk_size), b""):
            digest.update(block)
    return digest.hexdigest()


def json_default(obj: Any) -> Any:
    # numpy scalars and arrays, paths: the usual suspects in provenance dicts.
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serializable")
