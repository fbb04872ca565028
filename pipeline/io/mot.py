"""OpenSim ``.mot`` / ``.sto`` tables (ground reaction forces that other labs exchange).

A free-form header closed by ``endheader``, then a tab- (or space-) separated
table whose first row holds the column names, the first column ``time`` (s).
OpenSim GRF files hold, per foot, ``<prefix>ground_force_v[xyz]`` (N),
``<prefix>ground_force_p[xyz]`` (point of application, m) and
``<prefix>ground_torque_[xyz]`` (N·m) in the ground frame (x forward, y up,
z lateral: the lab frame of this pipeline).
"""

from __future__ import annotations

import os

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import open_raw
from pipeline.timeseries import TimeSeries
from pipeline.validation import check_increasing_time


def read_mot(path: str | os.PathLike) -> TimeSeries:
    """Read an OpenSim ``.mot`` file into a :class:`TimeSeries` of scalar columns.

    Parameters
    ----------
    path : str or path-like
        The ``.mot`` / ``.sto`` file (read-only).

    Returns
    -------
    TimeSeries
        ``time`` (n,) s from the ``time`` column; one (n,) channel per other
        column. Units: ``N`` for ``*force_v*``, ``m`` for ``*force_p*``, ``N·m``
        for ``*torque*``, ``deg`` or ``m`` for kinematics per ``inDegrees``
        (``""`` where unknown). ``info``: ``file``, ``format`` (``"mot"``),
        ``header`` (key=value pairs), ``first_data_line``.

    Raises
    ------
    DataError
        Missing ``endheader``, ``nRows``/``nColumns`` disagreeing with the table
        (truncation), ragged lines, non-numbers, duplicated or missing ``time``
        column, time not increasing -- each naming the line.
    """
    source = str(path)
    try:
        with open_raw(path, "r", encoding="utf-8", errors="replace") as handle:
            lines = handle.read().splitlines()
    except FileNotFoundError:
        raise DataError(source, "file not found") from None
    header: dict[str, str] = {}
    end = None
    for number, line in enumerate(lines):
        stripped = line.strip()
        if stripped.lower() == "endheader":
            end = number
            break
        if "=" in stripped:
            key, _, value = stripped.partition("=")
            header[key.strip()] = value.strip()
    if end is None:
        raise DataError(
            source, "no 'endheader' line (not an OpenSim .mot file?)", where=f"line {len(lines)}"
        )
    names_index = end + 1
    while names_index < len(lines) and not lines[names_index].strip():
        names_index += 1
    if names_index >= len(lines):
        raise DataError(source, "no column-name line after 'endheader'", where=f"line {end + 1}")
    names = (
        lines[names_index].split("\t") if "\t" in lines[names_index] else lines[names_index].split()
    )
    names = [n.strip() for n in names]
    while names and not names[-1]:
        names.pop()
    if not names or names[0].lower() != "time":
        raise DataError(source, "the first column must be 'time'", where=f"line {names_index + 1}")
    seen = set()
    for name in names:
        if name in seen:
            raise DataError(
                source, "duplicated column name", where=f"line {names_index + 1}, column {name!r}"
            )
        seen.add(name)
    first_data_line = names_index + 2
    rows = []
    for number, line in enumerate(lines[names_index + 1 :], start=first_data_line):
        if not line.strip():
            continue
        fields = line.split("\t") if "\t" in line else line.split()
        while len(fields) > len(names) and not fields[-1].strip():
            fields.pop()
        if len(fields) != len(names):
            raise DataError(
                source,
                f"{len(fields)} fields where the header names {len(names)} columns",
                where=f"line {number}",
            )
        try:
            rows.append([float(f) if f.strip() else np.nan for f in fields])
        except ValueError:
            bad = next(i for i, f in enumerate(fields) if not _is_number(f))
            raise DataError(
                source,
                f"not a number: {fields[bad]!r}",
                where=f"line {number}, column {names[bad]!r}",
            ) from None
    table = np.array(rows, dtype=float).reshape(len(rows), len(names))
    for key, expected in (("nRows", table.shape[0]), ("nColumns", len(names))):
        if key in header:
            try:
                declared = int(header[key])
            except ValueError:
                raise DataError(
                    source, f"{key} is not an integer: {header[key]!r}", where=f"key {key!r}"
                ) from None
            if declared != expected:
                raise DataError(
                    source,
                    f"header declares {declared} but the table has {expected} (truncated or extra?)",
                    where=f"key {key!r}",
                )
    time = table[:, 0]
    check_increasing_time(time, source=source, where="column 'time'", first_line=first_data_line)
    degrees = header.get("inDegrees", "no").lower() == "yes"
    data = {name: table[:, k].copy() for k, name in enumerate(names) if k > 0}
    units = {name: _unit(name, degrees) for name in data}
    return TimeSeries(
        time,
        data,
        units=units,
        info={
            "file": source,
            "format": "mot",
            "header": header,
            "first_data_line": first_data_line,
        },
    )


def _is_number(field: str) -> bool:
    if not field.strip():
        return True
    try:
        float(field)
    except ValueError:
        return False
    return True


def _unit(name: str, degrees: bool) -> str:
    if "force_v" in name:
        return "N"
    if "force_p" in name:
        return "m"
    if "torque" in name:
        return "N·m"
    if name.endswith(("_tx", "_ty", "_tz")):
        return "m"
    return "deg" if degrees else ""
