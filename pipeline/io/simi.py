"""SimiMotion-style tab-separated text tables of 3-D landmark coordinates (configurable reader).

The paper's landmarks were digitized in SimiMotion (section 2.1.2), whose text export layout is not
public and depends on the export dialog. This reader therefore reads a *wide table*: one header row
of column names, then one row per frame, and ``trial.json`` maps each landmark to its three columns::

    "columns": {"hipL": ["hipL X", "hipL Y", "hipL Z"], "tob": [5, 6, 7]}

Columns are given by header name, or by 1-based column number. ``table`` options: ``delimiter``
(default tab), ``decimal`` (``"."`` or ``","``, German installations write commas), ``skip_lines``
(lines before the header row) and ``frame_column`` (name or number of a frame-number column).
Unmapped columns are ignored (they may hold text); empty cells are missing values; a mapped cell
that is not a number is an error naming its line and column.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence

import numpy as np

from pipeline.errors import DataError
from pipeline.io.landmark_data import (
    Points3D,
    frame_numbers,
    parse_numeric_rows,
    read_text_lines,
    split_fields,
)


def read_simi_table(
    path: str | os.PathLike,
    columns: Mapping[str, Sequence[str | int]],
    *,
    delimiter: str = "\t",
    decimal: str = ".",
    skip_lines: int = 0,
    frame_column: str | int | None = None,
    spec_source: str = "trial.json",
) -> Points3D:
    """Read landmark coordinates from a wide text table.

    Parameters
    ----------
    path : path-like
        The table, opened read-only.
    columns : mapping of str to three column names or 1-based numbers
        Landmark (marker or role) → its x, y, z columns.
    delimiter : str
        Cell separator (default tab).
    decimal : {".", ","}
        Decimal separator.
    skip_lines : int
        Lines before the header row.
    frame_column : str or int, optional
        Column of frame numbers.
    spec_source : str
        Where ``columns`` came from, named in errors about the map (``key 'kinematics.columns.<name>'``).

    Returns
    -------
    Points3D
        ``markers`` are the keys of ``columns``, in order; ``xyz`` (n_frames, n_markers, 3) in the
        table's unit (``trial.json``'s ``length_unit``).

    Raises
    ------
    DataError
        An entry of ``columns`` that is not three columns, a column not in the header, a row with a
        different number of cells than the header, a non-number in a mapped column.
    """
    source = os.fspath(path)
    if decimal not in (".", ","):
        raise DataError(
            spec_source,
            f"must be '.' or ',', got {decimal!r}",
            where="key 'kinematics.table.decimal'",
        )
    if decimal == delimiter:
        raise DataError(
            spec_source,
            "decimal separator equals the delimiter",
            where="key 'kinematics.table.decimal'",
        )
    if not isinstance(columns, Mapping) or not columns:
        raise DataError(
            spec_source,
            "must map each landmark to its [x, y, z] columns",
            where="key 'kinematics.columns'",
        )
    lines = read_text_lines(path)
    if skip_lines >= len(lines):
        raise DataError(
            source,
            f"has {len(lines)} line(s); the header row is expected after {skip_lines} skipped line(s)",
        )
    header_number = skip_lines + 1
    header = split_fields(lines[skip_lines], delimiter)
    body = lines[skip_lines + 1 :]
    while body and not body[-1].strip():
        body.pop()

    def column_index(column: str | int, key: str) -> int:
        if isinstance(column, bool):
            raise DataError(
                spec_source,
                f"column must be a name or a 1-based number, got {column!r}",
                where=f"key '{key}'",
            )
        if isinstance(column, int):
            if not 1 <= column <= len(header):
                raise DataError(
                    spec_source,
                    f"column {column} is outside the table's {len(header)} columns ({source})",
                    where=f"key '{key}'",
                )
            return column - 1
        if column not in header:
            raise DataError(
                source,
                f"no column {column!r} (asked for by {spec_source} key '{key}')",
                where=f"line {header_number}",
            )
        if header.count(column) > 1:
            raise DataError(
                source,
                f"column name {column!r} appears more than once",
                where=f"line {header_number}",
            )
        return header.index(column)

    markers = list(columns)
    index = np.empty((len(markers), 3), dtype=int)
    for m, marker in enumerate(markers):
        entry = columns[marker]
        key = f"kinematics.columns.{marker}"
        if isinstance(entry, (str, bytes)) or not isinstance(entry, Sequence) or len(entry) != 3:
            raise DataError(
                spec_source, f"must be three columns [x, y, z], got {entry!r}", where=f"key '{key}'"
            )
        for a, column in enumerate(entry):
            index[m, a] = column_index(column, key)
    frame_index = (
        None
        if frame_column is None
        else column_index(frame_column, "kinematics.table.frame_column")
    )

    rows = [split_fields(line, delimiter) for line in body]
    for offset, row in enumerate(rows):
        if len(row) != len(header):
            what = "truncated row" if len(row) < len(header) else "extra cells in row"
            raise DataError(
                source,
                f"{what}: {len(row)} cells, the header has {len(header)}",
                where=f"line {header_number + 1 + offset}",
            )
    wanted = sorted(
        set(index.ravel().tolist()) | ({frame_index} if frame_index is not None else set())
    )
    selected = [[row[c] for c in wanted] for row in rows]
    values = np.empty((len(rows), len(header)))
    if rows:
        parsed = _parse_selected(
            selected, wanted, header, source=source, first_line=header_number + 1, decimal=decimal
        )
        values[:, wanted] = parsed
    xyz = values[:, index] if rows else np.empty((0, len(markers), 3))
    frames = None
    if frame_index is not None and rows:
        frames = frame_numbers(
            values[:, frame_index], source=source, first_line_number=header_number + 1
        )
    info = {
        "columns": {m: list(columns[m]) for m in markers},
        "delimiter": delimiter,
        "decimal": decimal,
    }
    return Points3D(markers=markers, xyz=xyz, frames=frames, info=info, source=source)


def _parse_selected(selected, wanted, header, *, source, first_line, decimal):
    try:
        return parse_numeric_rows(
            selected,
            source=source,
            first_line_number=first_line,
            header=[header[c] for c in wanted],
            decimal=decimal,
        )
    except DataError as exc:
        # Re-point the column number from the selection to the file's own column.
        import re

        match = re.match(r"line (\d+), column (\d+)(.*)", exc.where or "")
        if match:
            column = wanted[int(match.group(2)) - 1] + 1
            raise DataError(
                source, exc.problem, where=f"line {match.group(1)}, column {column}{match.group(3)}"
            ) from None
        raise
