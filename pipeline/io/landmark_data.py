"""Containers for digitized landmarks and the strict text-table parsing the readers share.

The readers in :mod:`pipeline.io` (``xmalab``, ``dltdv``, ``simi``, ``trc``) turn a file into
one of two containers:

- :class:`Points2D`: per-camera pixel coordinates, shape (n_frames, n_markers, n_cameras, 2), in the
  file's own pixel convention (which the file does not record; ``trial.json`` says which);
- :class:`Points3D`: object-space coordinates, shape (n_frames, n_markers, 3), in the file's length
  unit, with optional per-point residuals.

:func:`parse_numeric_rows` is the one place where text cells become numbers: it checks every row's
field count against the header (a truncated last line is an error, not a row of NaN) and names the
line and column of the first cell that is not a number.
"""

from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import open_raw

#: Cell spellings read as "not digitized".
MISSING_CELLS = frozenset({"", "nan", "NaN", "NAN", "-nan", "NA", "n/a"})


@dataclass
class Points2D:
    """2-D landmark coordinates of several cameras.

    Attributes
    ----------
    markers : list of str
        Marker names in file order.
    xy : ndarray, shape (n_frames, n_markers, n_cameras, 2)
        Pixel coordinates (x, y) as written in the file; NaN where not digitized.
    offsets : ndarray, shape (n_frames, n_cameras), or None
        Per-frame camera offsets (frames) when the file or a side file has them.
    source : str
        The file read.
    """

    markers: list[str]
    xy: np.ndarray
    offsets: np.ndarray | None = None
    source: str = ""

    @property
    def n_frames(self) -> int:
        return int(self.xy.shape[0])

    @property
    def n_cameras(self) -> int:
        return int(self.xy.shape[2])


@dataclass
class Points3D:
    """3-D landmark coordinates.

    Attributes
    ----------
    markers : list of str
        Marker names in file order.
    xyz : ndarray, shape (n_frames, n_markers, 3)
        Coordinates in ``unit``; NaN where missing.
    frames : ndarray of int, shape (n_frames,), or None
        Frame numbers when the file has a frame column.
    residuals : ndarray, shape (n_frames, n_markers), or None
        Reconstruction residuals in ``unit`` (DLTdv ``xyzres``) when known.
    unit : str or None
        Length unit if the file states one (TRC ``Units``), else None (``trial.json`` says).
    frame_rate_hz : float or None
        Sample rate if the file states one (TRC ``DataRate``).
    info : dict
        Reader-specific provenance (filter frequency suffix, header fields...).
    source : str
        The file read.
    """

    markers: list[str]
    xyz: np.ndarray
    frames: np.ndarray | None = None
    residuals: np.ndarray | None = None
    unit: str | None = None
    frame_rate_hz: float | None = None
    info: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    @property
    def n_frames(self) -> int:
        return int(self.xyz.shape[0])


def read_text_lines(path: str | os.PathLike) -> list[str]:
    """All lines of a raw text file (read-only), without line endings.

    Raises :class:`DataError` if the file is missing, empty or not text.
    """
    try:
        with open_raw(path, "r", encoding="utf-8-sig", newline="") as handle:
            text = handle.read()
    except FileNotFoundError:
        raise DataError(path, "file not found") from None
    except IsADirectoryError:
        raise DataError(path, "is a folder, not a file") from None
    except UnicodeDecodeError as exc:
        raise DataError(path, f"not a text file (byte {exc.start} is not UTF-8)") from None
    lines = text.splitlines()
    if not any(line.strip() for line in lines):
        raise DataError(path, "file is empty")
    return lines


def split_fields(line: str, delimiter: str) -> list[str]:
    """Split one line on ``delimiter`` (``None``: any run of whitespace), stripping each cell."""
    if delimiter is None:
        return line.split()
    return [cell.strip() for cell in line.split(delimiter)]


def parse_numeric_rows(
    rows: list[list[str]],
    *,
    source: str | os.PathLike,
    first_line_number: int,
    header: list[str] | None = None,
    decimal: str = ".",
) -> np.ndarray:
    """Convert rows of text cells to a float array, naming the line and column of any bad cell.

    Parameters
    ----------
    rows : list of list of str
        The data rows, already split into cells; every row must have the same number of cells.
    source : path-like
        File named in errors.
    first_line_number : int
        1-based line number of ``rows[0]`` in the file (for messages).
    header : list of str, optional
        Column names, used in messages and to check the cell count of every row.
    decimal : {".", ","}
        Decimal separator of the numbers.

    Returns
    -------
    ndarray, shape (len(rows), n_columns)
        NaN where a cell is empty or one of :data:`MISSING_CELLS`.

    Examples
    --------
    >>> parse_numeric_rows([["1", "NaN"], ["2.5", ""]], source="f.csv", first_line_number=2)
    array([[1. , nan],
           [2.5, nan]])
    >>> parse_numeric_rows([["1", "x"]], source="f.csv", first_line_number=2, header=["a", "b"])
    Traceback (most recent call last):
    ...
    pipeline.errors.DataError: f.csv: line 2, column 2 ('b'): not a number: 'x'
    """
    n_columns = len(header) if header is not None else (len(rows[0]) if rows else 0)
    for offset, row in enumerate(rows):
        if len(row) != n_columns:
            line = first_line_number + offset
            what = "truncated row" if len(row) < n_columns else "extra cells in row"
            raise DataError(
                source,
                f"{what}: {len(row)} cells, the header has {n_columns}",
                where=f"line {line}",
            )
    if not rows:
        return np.empty((0, n_columns))
    flat = [cell for row in rows for cell in row]
    if decimal != ".":
        flat = [cell.replace(decimal, ".") for cell in flat]
    cleaned = ["nan" if cell in MISSING_CELLS else cell for cell in flat]
    try:
        values = np.array(cleaned, dtype=float)
    except ValueError:
        for index, cell in enumerate(cleaned):
            try:
                float(cell)
            except ValueError:
                row, column = divmod(index, n_columns)
                name = f" ({header[column]!r})" if header is not None else ""
                raise DataError(
                    source,
                    f"not a number: {flat[index]!r}",
                    where=f"line {first_line_number + row}, column {column + 1}{name}",
                ) from None
        raise  # pragma: no cover - every ValueError above has a culprit cell
    return values.reshape(len(rows), n_columns)


def parse_camera_columns(
    header: list[str],
    *,
    source: str | os.PathLike,
    axis_pairs: tuple[tuple[str, str], ...] = (("X", "Y"),),
    line_number: int = 1,
) -> tuple[list[str], int, np.ndarray]:
    """Parse a ``<marker>_cam<j>_<X|Y>`` header (XMALab, DLTdv) into markers, cameras and a column index.

    Parameters
    ----------
    header : list of str
        Column names.
    source : path-like
        File named in errors.
    axis_pairs : tuple of (str, str)
        Accepted coordinate suffix pairs, e.g. ``(("X", "Y"), ("U", "V"))``; one pair per file.
    line_number : int
        Line of the header in the file (for messages).

    Returns
    -------
    markers : list of str
        Marker names in file order.
    n_cameras : int
        Cameras 1..n_cameras, each present for every marker.
    columns : ndarray of int, shape (n_markers, n_cameras, 2)
        Column index of each marker's camera's x and y.

    Examples
    --------
    >>> m, n, c = parse_camera_columns(["a_cam1_X", "a_cam1_Y", "a_cam2_X", "a_cam2_Y"], source="f")
    >>> m, n, c.tolist()
    (['a'], 2, [[[0, 1], [2, 3]]])
    """
    pattern = re.compile(r"^(?P<marker>.+)_cam(?P<camera>\d+)_(?P<axis>[A-Za-z])$")
    found: dict[str, dict[int, dict[str, int]]] = {}
    axes_seen: set[str] = set()
    for index, name in enumerate(header):
        match = pattern.match(name)
        if match is None:
            raise DataError(
                source,
                f"unexpected column {name!r} (expected <marker>_cam<j>_X / _Y)",
                where=f"line {line_number}, column {index + 1}",
            )
        marker, camera, axis = match["marker"], int(match["camera"]), match["axis"]
        axes_seen.add(axis)
        slot = found.setdefault(marker, {}).setdefault(camera, {})
        if axis in slot:
            raise DataError(
                source,
                f"duplicate column {name!r}",
                where=f"line {line_number}, column {index + 1}",
            )
        slot[axis] = index
    pair = next((p for p in axis_pairs if axes_seen <= set(p)), None)
    if pair is None:
        allowed = " or ".join("/".join(p) for p in axis_pairs)
        raise DataError(
            source,
            f"coordinate suffixes {sorted(axes_seen)} are not one of {allowed}",
            where=f"line {line_number}",
        )
    if not found:
        raise DataError(source, "no landmark columns", where=f"line {line_number}")
    camera_sets = {marker: sorted(cams) for marker, cams in found.items()}
    first_marker = next(iter(camera_sets))
    cameras = camera_sets[first_marker]
    if cameras != list(range(1, len(cameras) + 1)):
        raise DataError(
            source,
            f"cameras of {first_marker!r} are {cameras}; expected cam1..cam{len(cameras)}",
            where=f"line {line_number}",
        )
    columns = np.empty((len(found), len(cameras), 2), dtype=int)
    for m, (marker, cams) in enumerate(found.items()):
        if camera_sets[marker] != cameras:
            raise DataError(
                source,
                f"marker {marker!r} has cameras {camera_sets[marker]}, {first_marker!r} has {cameras}",
                where=f"line {line_number}",
            )
        for c, camera in enumerate(cameras):
            for a, axis in enumerate(pair):
                if axis not in cams[camera]:
                    raise DataError(
                        source,
                        f"missing column {marker}_cam{camera}_{axis}",
                        where=f"line {line_number}",
                    )
                columns[m, c, a] = cams[camera][axis]
    return list(found), len(cameras), columns


def parse_xyz_columns(
    header: list[str],
    *,
    source: str | os.PathLike,
    line_number: int = 1,
    suffix_pattern: str = "",
) -> tuple[list[str], np.ndarray, list[str]]:
    """Parse a ``<marker>_X,<marker>_Y,<marker>_Z`` header (XMALab 3-D points, DLTdv xyzpts).

    Parameters
    ----------
    header : list of str
        Column names (without any frame column).
    source : path-like
        File named in errors.
    line_number : int
        Line of the header in the file.
    suffix_pattern : str
        Optional regular expression between the marker name and ``_X`` (e.g. ``r"(?:_(?P<hz>[0-9.]+)Hz)?"``);
        its ``hz`` group, when present, is returned per marker.

    Returns
    -------
    markers : list of str
    columns : ndarray of int, shape (n_markers, 3)
    suffixes : list of str
        The ``hz`` group of each marker ("" when absent).
    """
    pattern = re.compile(rf"^(?P<marker>.+?){suffix_pattern}_(?P<axis>[XYZ])$")
    found: dict[str, dict[str, int]] = {}
    suffix_of: dict[str, str] = {}
    for index, name in enumerate(header):
        match = pattern.match(name)
        if match is None:
            raise DataError(
                source,
                f"unexpected column {name!r} (expected <marker>_X / _Y / _Z)",
                where=f"line {line_number}, column {index + 1}",
            )
        marker = match["marker"]
        slot = found.setdefault(marker, {})
        if match["axis"] in slot:
            raise DataError(
                source,
                f"duplicate column {name!r}",
                where=f"line {line_number}, column {index + 1}",
            )
        slot[match["axis"]] = index
        groups = match.groupdict()
        suffix_of[marker] = groups.get("hz") or ""
    if not found:
        raise DataError(source, "no landmark columns", where=f"line {line_number}")
    columns = np.empty((len(found), 3), dtype=int)
    for m, (marker, axes) in enumerate(found.items()):
        for a, axis in enumerate("XYZ"):
            if axis not in axes:
                raise DataError(
                    source, f"missing column {marker}_{axis}", where=f"line {line_number}"
                )
            columns[m, a] = axes[axis]
    return list(found), columns, [suffix_of[m] for m in found]


def parse_numeric_lines(
    lines: list[str],
    *,
    delimiter: str,
    source: str | os.PathLike,
    first_line_number: int,
    header: list[str],
    decimal: str = ".",
) -> np.ndarray:
    """:func:`parse_numeric_rows` for whole lines, with a fast path for large exports.

    The cell count of every line is checked first (a short line is a truncated row, never a row of
    NaN); well-formed tables are then parsed by pandas' C reader (with its default missing-value
    spellings, a superset of :data:`MISSING_CELLS`), and anything it refuses is parsed again cell by
    cell so that the error names the line and column.

    Parameters
    ----------
    lines : list of str
        Data lines (no header).
    delimiter : str
        A single-character cell separator.
    source, first_line_number, header, decimal
        As in :func:`parse_numeric_rows`.

    Returns
    -------
    ndarray, shape (len(lines), len(header))
    """
    # pandas (heavy) loads only when this is called
    import pandas as pd

    expected = len(header) - 1
    counts = [line.count(delimiter) for line in lines]
    if any(count != expected for count in counts) or not lines:
        return parse_numeric_rows(
            [split_fields(line, delimiter) for line in lines],
            source=source,
            first_line_number=first_line_number,
            header=header,
            decimal=decimal,
        )
    try:
        frame = pd.read_csv(
            io.StringIO("\n".join(lines)),
            sep=delimiter,
            header=None,
            dtype=float,  # pandas' default missing-value spellings include those of MISSING_CELLS
            skip_blank_lines=False,
            skipinitialspace=True,
            decimal=decimal,
            engine="c",
        )
        values = frame.to_numpy(dtype=float)
        if values.shape == (len(lines), len(header)):
            return values
    except (ValueError, pd.errors.ParserError):
        pass
    return parse_numeric_rows(
        [split_fields(line, delimiter) for line in lines],
        source=source,
        first_line_number=first_line_number,
        header=header,
        decimal=decimal,
    )


def frame_numbers(column: np.ndarray, *, source: str, first_line_number: int) -> np.ndarray:
    """Integer, strictly increasing frame numbers from a frame column (errors name the line)."""
    bad = ~np.isfinite(column) | (column != np.round(column))
    if bad.any():
        row = int(np.argmax(bad))
        raise DataError(
            source,
            f"frame number must be an integer, got {column[row]!r}",
            where=f"line {first_line_number + row}, column 1",
        )
    frames = column.astype(np.int64)
    steps = np.diff(frames)
    if (steps <= 0).any():
        row = int(np.argmax(steps <= 0)) + 1
        raise DataError(
            source,
            f"frame numbers must increase, {frames[row - 1]} then {frames[row]}",
            where=f"line {first_line_number + row}, column 1",
        )
    return frames


def data_lines(lines: list[str]) -> list[str]:
    """Lines after the header, without trailing blank lines (an interior blank line stays: it is an error)."""
    body = lines[1:]
    while body and not body[-1].strip():
        body.pop()
    return body


def looks_numeric(cell: str) -> bool:
    """True for a number or a NaN cell (a header row of numbers is no header)."""
    try:
        float(cell)
    except ValueError:
        return cell in ("NaN", "nan")
    return True
