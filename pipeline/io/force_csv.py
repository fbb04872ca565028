"""Plain CSV force files: a header row of column names, then one row per sample.

The delimiter (``,``, ``;`` or tab) is taken from the header row. The time
column is ``forces.time_column`` of ``trial.json``, else a column named
``time``, ``time_s`` or ``t`` (any case); without one, sample i is at
i / ``sample_rate_hz``. A unit in brackets at the end of a name
(``"Fz1 [N]"``, ``"Fz1 (V)"``) becomes the channel's unit; the channel keeps its
full name. Lines starting with ``#`` before the header are comments.
"""

from __future__ import annotations

import csv
import io
import os
import re

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import open_raw
from pipeline.timeseries import TimeSeries
from pipeline.validation import check_increasing_time

_TIME_NAMES = ("time", "time_s", "t")
_UNIT = re.compile(r"[\[(]\s*([^\])]+?)\s*[\])]\s*$")


def read_force_csv(
    path: str | os.PathLike, *, time_column: str | None = None, sample_rate_hz: float | None = None
) -> TimeSeries:
    """Read a plain CSV force file into a :class:`TimeSeries` of scalar columns.

    Parameters
    ----------
    path : str or path-like
        The CSV file (read-only).
    time_column : str, optional
        Name of the time column (s); default: ``time``/``time_s``/``t`` if present.
    sample_rate_hz : float, optional
        Needed when the file has no time column.

    Returns
    -------
    TimeSeries
        ``time`` (n,) s and one (n,) channel per other column. ``info``:
        ``file``, ``format`` (``"csv"``), ``first_data_line``, ``time_column``.

    Raises
    ------
    DataError
        Naming the line and column of a missing header, ragged rows, a field
        that is not a number, a duplicated column, or time not increasing.
    """
    source = str(path)
    try:
        with open_raw(path, "r", encoding="utf-8-sig", newline="") as handle:
            text = handle.read()
    except FileNotFoundError:
        raise DataError(source, "file not found") from None
    lines = text.splitlines()
    header_index = 0
    while header_index < len(lines) and (
        not lines[header_index].strip() or lines[header_index].startswith("#")
    ):
        header_index += 1
    if header_index >= len(lines):
        raise DataError(source, "empty file (no header row)", where="line 1")
    header_line = lines[header_index]
    delimiter = max((",", ";", "\t"), key=header_line.count)
    reader = csv.reader(io.StringIO("\n".join(lines[header_index:])), delimiter=delimiter)
    names = [n.strip() for n in next(reader)]
    if all(_looks_numeric(n) for n in names):
        raise DataError(
            source,
            "the first row holds numbers, not column names (a header row is required)",
            where=f"line {header_index + 1}",
        )
    seen = set()
    for name in names:
        if not name:
            raise DataError(source, "empty column name", where=f"line {header_index + 1}")
        if name in seen:
            raise DataError(
                source, "duplicated column name", where=f"line {header_index + 1}, column {name!r}"
            )
        seen.add(name)
    first_data_line = header_index + 2
    rows = []
    for offset, fields in enumerate(reader):
        number = first_data_line + offset
        if not fields or all(not f.strip() for f in fields):
            continue
        if len(fields) != len(names):
            what = "truncated file: last line" if number == len(lines) else "line"
            raise DataError(
                source,
                f"{what} has {len(fields)} fields where the header names {len(names)} columns",
                where=f"line {number}",
            )
        row = []
        for name, field in zip(names, fields):
            field = field.strip()
            if not field or field.lower() == "nan":
                row.append(np.nan)
                continue
            try:
                row.append(float(field))
            except ValueError:
                raise DataError(
                    source, f"not a number: {field!r}", where=f"line {number}, column {name!r}"
                ) from None
        rows.append(row)
    if not rows:
        raise DataError(source, "no data rows after the header", where=f"line {header_index + 1}")
    table = np.array(rows, dtype=float)
    if time_column is None:
        time_column = next((n for n in names if n.lower() in _TIME_NAMES), None)
    elif time_column not in names:
        raise DataError(
            source,
            f"no time column {time_column!r} (columns: {', '.join(names)})",
            where=f"line {header_index + 1}",
        )
    if time_column is not None:
        time = table[:, names.index(time_column)]
        check_increasing_time(
            time, source=source, where=f"column {time_column!r}", first_line=first_data_line
        )
    else:
        if sample_rate_hz is None:
            raise DataError(
                source, "no time column and no sample rate given", where=f"line {header_index + 1}"
            )
        time = np.arange(table.shape[0]) / float(sample_rate_hz)
    data = {}
    units = {}
    for k, name in enumerate(names):
        if name == time_column:
            continue
        data[name] = table[:, k].copy()
        match = _UNIT.search(name)
        units[name] = match.group(1) if match else ""
    info = {
        "file": source,
        "format": "csv",
        "first_data_line": first_data_line,
        "time_column": time_column,
    }
    return TimeSeries(time, data, units=units, info=info)


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
