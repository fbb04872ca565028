"""LabVIEW Measurement (``.lvm``) text files, parsed without evaluating anything.

The paper's force plates were sampled through LabVIEW (section 2.1.3). An LVM
file is a file header (``Separator``, ``Decimal_Separator``, ``X_Columns``,
...) closed by ``***End_of_Header***``, then one or more segments, each with its
own header (optional ``Notes``, ``Channels``, ``Samples``, ``Y_Unit_Label``,
``X0``, ``Delta_X`` with one field per channel) closed by ``***End_of_Header***``,
a line of column names and the data lines. ``X_Columns`` is ``No`` (no time
column: t = X0 + i·Delta_X; the first field of each data line is empty),
``One`` (one time column) or ``Multi`` (a time column before each channel). A
trailing ``Comment`` column may hold text. Empty fields are missing values
(NaN). Decimal commas are honoured.

Deliberately unlike ``lvm_read``: header values are never evaluated and nothing
(no pickle) is ever written beside the data. The header's ``Samples`` count is
recorded but not enforced: LabVIEW writes the per-write block size there when
it logs continuously under one header (``long_single_header_multi_ch.lvm``
declares 8192 and holds 16384 rows). A truncated last line is detected by its
missing fields.
"""

from __future__ import annotations

import io
import os

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import open_raw
from pipeline.timeseries import TimeSeries
from pipeline.validation import check_increasing_time

END_OF_HEADER = "***End_of_Header***"
_SEPARATORS = {"Tab": "\t", "Comma": ","}


def read_lvm(path: str | os.PathLike) -> TimeSeries:
    """Read an ``.lvm`` file into one :class:`TimeSeries` of scalar channels.

    Parameters
    ----------
    path : str or path-like
        The ``.lvm`` file (opened read-only).

    Returns
    -------
    TimeSeries
        ``time`` (n,) in s (from the X column, or X0 + i·Delta_X) and one (n,)
        channel per data column, named as in the file; units from
        ``Y_Unit_Label`` (``""`` where absent). Segments are concatenated.
        ``info`` holds ``file``, ``format`` (``"lvm"``), ``header`` (file-header
        tags as strings), ``delta_x_s`` (per channel), ``samples_declared``,
        ``notes``, ``comments`` (the Comment column, one string per sample) and
        ``first_data_line`` (1-based line of sample 0).

    Raises
    ------
    DataError
        Naming the line (and column) of a malformed header, a field that is not
        a number, a line with missing or extra fields (truncation), duplicated
        column names, inconsistent segments, or time that is not increasing.
    """
    source = str(path)
    try:
        with open_raw(path, "r", encoding="utf-8", errors="strict", newline="") as handle:
            text = handle.read()
    except UnicodeDecodeError:
        with open_raw(path, "r", encoding="latin-1", newline="") as handle:
            text = handle.read()
    except FileNotFoundError:
        raise DataError(source, "file not found") from None
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    return _parse(lines, source)


def _parse(lines: list[str], source: str) -> TimeSeries:
    if not lines or not lines[0].startswith("LabVIEW Measurement"):
        raise DataError(
            source,
            "not a LabVIEW Measurement file (first line must be 'LabVIEW Measurement')",
            where="line 1",
        )
    sep = _find_separator(lines, source)
    header: dict[str, str] = {}
    index = 1
    while True:
        if index >= len(lines):
            raise DataError(
                source,
                f"file header never ends (no {END_OF_HEADER} line): truncated?",
                where=f"line {index}",
            )
        fields = lines[index].split(sep)
        index += 1
        if fields[0] == END_OF_HEADER:
            break
        if fields[0]:
            header[fields[0]] = fields[1] if len(fields) > 1 else ""
    decimal = header.get("Decimal_Separator", ".")
    if decimal not in (".", ","):
        raise DataError(
            source,
            f"Decimal_Separator must be '.' or ','; got {decimal!r}",
            where="key 'Decimal_Separator'",
        )
    if decimal == sep:
        raise DataError(
            source, "Decimal_Separator and Separator are both ','", where="key 'Decimal_Separator'"
        )
    x_columns = header.get("X_Columns", "One")
    if x_columns not in ("No", "One", "Multi"):
        raise DataError(
            source,
            f"X_Columns must be No, One or Multi; got {x_columns!r}",
            where="key 'X_Columns'",
        )

    segments = []
    while True:
        while index < len(lines) and not lines[index].strip(sep + " "):
            index += 1
        if index >= len(lines):
            break
        segment, index = _parse_segment(lines, index, sep, decimal, x_columns, source)
        segments.append(segment)
    if not segments:
        raise DataError(
            source, "no data segment after the file header: truncated?", where=f"line {len(lines)}"
        )

    names = segments[0]["names"]
    for seg in segments[1:]:
        if seg["names"] != names:
            raise DataError(
                source,
                f"segment columns {seg['names']} differ from the first segment's {names}",
                where=f"line {seg['names_line']}",
            )
    time = np.concatenate([seg["time"] for seg in segments])
    values = np.vstack([seg["values"] for seg in segments]) if names else np.empty((time.size, 0))
    first_line = segments[0]["first_data_line"]
    check_increasing_time(
        time,
        source=source,
        where="column 'X_Value'",
        first_line=first_line if len(segments) == 1 else None,
    )
    data = {name: values[:, k].copy() for k, name in enumerate(names)}
    units = {name: segments[0]["units"][k] for k, name in enumerate(names)}
    info = {
        "file": source,
        "format": "lvm",
        "header": header,
        "x_columns": x_columns,
        "delta_x_s": {name: segments[0]["delta_x"][k] for k, name in enumerate(names)},
        "samples_declared": {name: segments[0]["samples"][k] for k, name in enumerate(names)},
        "notes": [note for seg in segments for note in seg["notes"]],
        "comments": [c for seg in segments for c in seg["comments"]],
        "first_data_line": first_line,
        "segments": len(segments),
        "absolute_start_s": _absolute_start(
            header, segments[0]["start"], float(time[0]) if time.size else 0.0
        ),
    }
    return TimeSeries(time, data, units=units, info=info)


#: LabVIEW's epoch: absolute times are seconds since 1904-01-01 00:00.
LABVIEW_EPOCH = "1904/01/01"
#: Times above this (s) are absolute stamps (1907 onwards), not times from the record's start.
_ABSOLUTE_STAMP_S = 1e8


def _absolute_start(
    header: dict[str, str], start: tuple[str, str], first_time_s: float
) -> float | None:
    """The record's first sample in s since 1904 when the file says (``Time_Pref Absolute``), else None.

    LabVIEW either stamps the samples themselves (X0 or a time column near 3.4e9 s) or
    keeps X0 relative and writes the segment's start as its ``Date`` and ``Time``
    (``2013/02/19``, ``09:51:40,727189``, the PC's wall clock).

    Examples
    --------
    >>> _absolute_start({"Time_Pref": "Absolute"}, ("1904/01/02", "00:00:01,5"), 0.25)
    86401.75
    >>> _absolute_start({"Time_Pref": "Relative"}, ("1904/01/02", "00:00:01,5"), 0.25) is None
    True
    """
    import datetime

    if header.get("Time_Pref", "").strip().lower() != "absolute":
        return None
    if first_time_s > _ABSOLUTE_STAMP_S:
        return first_time_s
    date, clock = start
    try:
        day = datetime.datetime.strptime(date, "%Y/%m/%d") - datetime.datetime(1904, 1, 1)
        hours, minutes, seconds = clock.replace(",", ".").split(":")
        return (
            day.days * 86400.0
            + int(hours) * 3600.0
            + int(minutes) * 60.0
            + float(seconds)
            + first_time_s
        )
    except ValueError:
        return None


def _find_separator(lines: list[str], source: str) -> str:
    for number, line in enumerate(lines[:40], start=1):
        if line.startswith("Separator") and len(line) > len("Separator"):
            char = line[len("Separator")]
            value = line[len("Separator") + 1 :].strip("\t,")
            if value not in _SEPARATORS:
                raise DataError(
                    source, f"Separator must be Tab or Comma; got {value!r}", where=f"line {number}"
                )
            if _SEPARATORS[value] != char:
                raise DataError(
                    source,
                    f"Separator line says {value} but is itself separated by {char!r}",
                    where=f"line {number}",
                )
            return char
        if line.startswith(END_OF_HEADER):
            break
    # Writers before 2.0 may omit the tag; they always used tabs.
    return "\t"


def _number(field: str, decimal: str) -> float:
    if decimal == ",":
        field = field.replace(",", ".")
    return float(field)


def _parse_segment(lines, index, sep, decimal, x_columns, source):
    """One segment: its header, column names and data block; ``(segment, next line index)``."""
    seg_header, notes, header_lines, index = _segment_header(lines, index, sep, source)
    if "Channels" not in seg_header:
        raise DataError(source, "segment header has no 'Channels' line", where=f"line {index - 1}")
    try:
        n_channels = int(seg_header["Channels"][0])
    except (ValueError, IndexError):
        raise DataError(
            source, "Channels must be an integer", where=f"line {header_lines['Channels']}"
        ) from None
    delta_x, x0, samples, units = _per_channel_header(
        seg_header, header_lines, n_channels, x_columns, decimal, source
    )

    if index >= len(lines):
        raise DataError(
            source,
            "no column-name line after the segment header: truncated?",
            where=f"line {index}",
        )
    names_line = index + 1
    name_fields = lines[index].split(sep)
    index += 1
    has_comment = bool(name_fields) and name_fields[-1] == "Comment"
    if has_comment:
        name_fields = name_fields[:-1]
    n_fields = len(name_fields)
    expected = 1 + n_channels if x_columns != "Multi" else 2 * n_channels
    if n_fields != expected:
        raise DataError(
            source,
            f"{n_fields} column names for {n_channels} channel(s) with X_Columns {x_columns} (expected {expected})",
            where=f"line {names_line}",
        )
    value_cols = (
        [1 + k for k in range(n_channels)]
        if x_columns != "Multi"
        else [1 + 2 * k for k in range(n_channels)]
    )
    names = [name_fields[c] for c in value_cols]
    seen = set()
    for name in names:
        if name in seen:
            raise DataError(
                source, "duplicated column name", where=f"line {names_line}, column {name!r}"
            )
        seen.add(name)

    first_data_line = index + 1
    max_fields = n_fields + (1 if has_comment else 0)
    x_cols = (
        []
        if x_columns == "No"
        else ([0] if x_columns == "One" else [2 * k for k in range(n_channels)])
    )
    block_end = index
    while block_end < len(lines) and lines[block_end].strip(sep + " "):
        block_end += 1
    fast = _fast_block(
        lines[index:block_end], sep, decimal, n_fields, max_fields, value_cols, x_cols
    )
    if fast is not None:
        values, x_values, comments = fast
        index = block_end
    else:
        values, x_values, comments, index = _slow_block(
            lines,
            index,
            sep,
            decimal,
            n_fields,
            max_fields,
            value_cols,
            names,
            x_cols,
            has_comment,
            source,
        )
    if values.shape[0] == 0:
        raise DataError(
            source, "the segment has a header but no data rows", where=f"line {names_line}"
        )
    time = _segment_time(
        x_columns,
        values,
        x_values,
        delta_x,
        x0,
        samples,
        header_lines,
        names_line,
        first_data_line,
        source,
    )
    return (
        {
            "names": names,
            "names_line": names_line,
            "units": units,
            "delta_x": delta_x,
            "samples": samples,
            "start": (
                (seg_header.get("Date") or [""])[0].strip(),
                (seg_header.get("Time") or [""])[0].strip(),
            ),
            "notes": notes,
            "time": time,
            "values": values,
            "comments": comments,
            "first_data_line": first_data_line,
        },
        index,
    )


def _segment_header(lines, index, sep, source):
    """The segment header's ``key -> fields``, its notes and each key's line, up to ``***End_of_Header***``."""
    seg_header: dict[str, list[str]] = {}
    notes = []
    header_lines: dict[str, int] = {}
    while True:
        if index >= len(lines):
            raise DataError(
                source,
                f"segment header never ends (no {END_OF_HEADER} line): truncated?",
                where=f"line {index}",
            )
        fields = lines[index].split(sep)
        index += 1
        if fields[0] == END_OF_HEADER:
            break
        if fields[0] == "Notes":
            notes.append(sep.join(fields[1:]).strip(sep))
        elif fields[0]:
            seg_header[fields[0]] = fields[1:]
            header_lines[fields[0]] = index
    return seg_header, notes, header_lines, index


def _per_channel_header(seg_header, header_lines, n_channels, x_columns, decimal, source):
    """Delta_X, X0, Samples and Y_Unit_Label of each channel (NaN, 0, None, "" where absent)."""
    stride = 2 if x_columns == "Multi" else 1

    def per_channel(key: str, default: str) -> list[str]:
        fields = seg_header.get(key)
        if fields is None:
            return [default] * n_channels
        return [fields[stride * k] if stride * k < len(fields) else "" for k in range(n_channels)]

    delta_fields = per_channel("Delta_X", "")
    delta_x = []
    for k, field in enumerate(delta_fields):
        try:
            delta_x.append(_number(field, decimal) if field else float("nan"))
        except ValueError:
            raise DataError(
                source,
                f"Delta_X of channel {k + 1} is not a number: {field!r}",
                where=f"line {header_lines['Delta_X']}",
            ) from None
    x0 = []
    for field in per_channel("X0", "0"):
        try:
            x0.append(_number(field, decimal) if field else 0.0)
        except ValueError:
            raise DataError(
                source, f"X0 is not a number: {field!r}", where=f"line {header_lines['X0']}"
            ) from None
    samples = []
    for field in per_channel("Samples", ""):
        try:
            samples.append(int(field) if field else None)
        except ValueError:
            raise DataError(
                source,
                f"Samples is not an integer: {field!r}",
                where=f"line {header_lines['Samples']}",
            ) from None
    units = per_channel("Y_Unit_Label", "")
    return delta_x, x0, samples, units


def _segment_time(
    x_columns,
    values,
    x_values,
    delta_x,
    x0,
    samples,
    header_lines,
    names_line,
    first_data_line,
    source,
):
    """The segment's time base (s): from Delta_X and X0 (``X_Columns No``), or its time column(s)."""
    n_channels = len(delta_x)
    if x_columns == "No":
        valid = [
            k
            for k in range(n_channels)
            if np.isfinite(delta_x[k]) and (samples[k] is None or samples[k] > 0)
        ]
        if not valid:
            raise DataError(
                source,
                "X_Columns No needs a Delta_X for each channel",
                where=f"line {header_lines.get('Delta_X', names_line - 1)}",
            )
        steps = {delta_x[k] for k in valid}
        if len(steps) > 1:
            raise DataError(
                source,
                f"channels have different Delta_X {sorted(steps)} but share one time base",
                where=f"line {header_lines['Delta_X']}",
            )
        time = x0[valid[0]] + np.arange(values.shape[0]) * delta_x[valid[0]]
    else:
        xs = np.asarray(x_values, dtype=float).reshape(values.shape[0], -1)
        time = xs[:, 0]
        if xs.shape[1] > 1:
            filled = ~np.isnan(xs)
            differs = filled & (
                np.abs(xs - time[:, None]) > 1e-12 * np.maximum(1.0, np.abs(time[:, None]))
            )
            if differs.any():
                row, col = np.argwhere(differs)[0]
                raise DataError(
                    source,
                    f"time column {col + 1} ({xs[row, col]:g} s) differs from the first ({time[row]:g} s); channels with their own time bases are not supported",
                    where=f"line {first_data_line + row}",
                )
    return time


def _fast_block(block, sep, decimal, n_fields, max_fields, value_cols, x_cols):
    """Parse a well-formed data block with pandas' C parser; None if anything looks off.

    The line-by-line parser (:func:`_slow_block`) then re-reads the block and
    names the offending line and column, so error messages do not depend on
    which path ran.
    """
    if not block:
        return None
    counts = [line.count(sep) for line in block]
    if min(counts) < n_fields - 1 or max(counts) > max_fields - 1:
        return None
    # pandas (heavy) loads only when this is called
    import pandas as pd

    wanted = sorted(set(value_cols) | set(x_cols))
    try:
        frame = pd.read_csv(
            io.StringIO("\n".join(block)),
            sep=sep,
            header=None,
            names=list(range(max(counts) + 1)),  # pandas refuses more names than fields
            usecols=wanted,
            decimal=decimal,
            dtype=float,
            engine="c",
            na_values=[""],
            keep_default_na=False,
            skip_blank_lines=False,
        )
    except (ValueError, TypeError, pd.errors.ParserError):
        return None
    if len(frame) != len(block):
        return None
    values = frame[value_cols].to_numpy(dtype=float)
    x_values = frame[x_cols].to_numpy(dtype=float) if x_cols else np.empty((len(block), 0))
    if max(counts) >= n_fields:
        comments = [
            line.split(sep)[n_fields].strip() if count >= n_fields else ""
            for line, count in zip(block, counts)
        ]
    else:
        comments = [""] * len(block)
    return values, x_values, comments


def _slow_block(
    lines, index, sep, decimal, n_fields, max_fields, value_cols, names, x_cols, has_comment, source
):
    """Line-by-line parse of a data block, naming the line and column of any problem."""
    rows = []
    x_values = []
    comments = []
    while index < len(lines):
        line = lines[index]
        if not line.strip(sep + " "):
            break
        fields = line.split(sep)
        number = index + 1
        index += 1
        if len(fields) < n_fields:
            truncated = index >= len(lines) or not any(
                rest.strip(sep + " ") for rest in lines[index:]
            )
            what = "truncated file: last line" if truncated else "line"
            raise DataError(
                source, f"{what} has {len(fields)} of {n_fields} fields", where=f"line {number}"
            )
        if len(fields) > max_fields:
            raise DataError(
                source,
                f"{len(fields)} fields where the columns allow {max_fields} (extra column?)",
                where=f"line {number}",
            )
        row = []
        for c, name in zip(value_cols, names):
            field = fields[c].strip()
            if not field:
                row.append(np.nan)
                continue
            try:
                row.append(_number(field, decimal))
            except ValueError:
                raise DataError(
                    source, f"not a number: {field!r}", where=f"line {number}, column {name!r}"
                ) from None
        rows.append(row)
        if x_cols:
            xs = []
            for c in x_cols:
                field = fields[c].strip()
                try:
                    xs.append(_number(field, decimal) if field else np.nan)
                except ValueError:
                    raise DataError(
                        source, f"not a number: {field!r}", where=f"line {number}, column 'X_Value'"
                    ) from None
            x_values.append(xs)
        comments.append(fields[n_fields].strip() if has_comment and len(fields) > n_fields else "")
    values = np.array(rows, dtype=float).reshape(len(rows), len(value_cols))
    x_array = np.array(x_values, dtype=float).reshape(len(rows), len(x_cols))
    return values, x_array, comments, index


def format_lvm(
    time: np.ndarray,
    channels: dict[str, np.ndarray],
    *,
    units: dict[str, str] | None = None,
    decimal_separator: str = ".",
    x_columns: str = "No",
    notes: str | None = None,
    date: str = "2012/05/03",
    clock: str = "10:00:00.000",
) -> str:
    """LVM text (LabVIEW writer 2 layout, tab separated, one segment) for uniformly sampled channels.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times (s); uniform when ``x_columns == "No"``.
    channels : dict of str to ndarray, each (n,)
        Column name -> values.
    units : dict of str to str, optional
        ``Y_Unit_Label`` per channel (default ``"Volts"``).
    decimal_separator : {".", ","}
    x_columns : {"No", "One"}
    notes : str, optional
        A ``Notes`` line in the segment header.

    Returns
    -------
    str
        The file's text; write it with :func:`pipeline.fileio.write_text_atomic`.

    Examples
    --------
    >>> text = format_lvm(np.arange(3) / 1000, {"Fz1": np.array([0.0, 0.5, 1.0])}, decimal_separator=",")
    >>> _parse(text.split("\\n"), "example.lvm")["Fz1"].tolist()
    [0.0, 0.5, 1.0]
    """
    if x_columns not in ("No", "One"):
        raise ValueError("x_columns must be 'No' or 'One'")
    units = units or {}
    names = list(channels)
    n = len(names)
    step = float(time[1] - time[0]) if len(time) > 1 else 1.0

    def num(value: float) -> str:
        text = f"{value:.6f}" if np.isfinite(value) else ""
        return text.replace(".", ",") if decimal_separator == "," else text

    def sci(value: float) -> str:
        text = f"{value:.6E}"
        return text.replace(".", ",") if decimal_separator == "," else text

    out = [
        "LabVIEW Measurement\t",
        "Writer_Version\t2",
        "Reader_Version\t2",
        "Separator\tTab",
        f"Decimal_Separator\t{decimal_separator}",
        "Multi_Headings\tNo",
        f"X_Columns\t{x_columns}",
        "Time_Pref\tRelative",
        "Operator\tgroundrun",
        f"Date\t{date}",
        f"Time\t{clock}",
        END_OF_HEADER + "\t",
        "\t",
    ]
    if notes:
        out.append(f"Notes\t{notes}")
    out += [
        "Channels\t" + str(n) + "\t" * n,
        "Samples\t" + "\t".join(str(len(time)) for _ in names) + "\t",
        "Date\t" + "\t".join(date for _ in names) + "\t",
        "Time\t" + "\t".join(clock for _ in names) + "\t",
        "Y_Unit_Label\t" + "\t".join(units.get(name, "Volts") for name in names) + "\t",
        "X_Dimension\t" + "\t".join("Time" for _ in names) + "\t",
        "X0\t" + "\t".join(sci(float(time[0])) for _ in names) + "\t",
        "Delta_X\t" + "\t".join(sci(step) for _ in names) + "\t",
        END_OF_HEADER + "\t" * (n + 1),
        "X_Value\t" + "\t".join(names) + "\tComment",
    ]
    columns = np.column_stack([np.asarray(channels[name], dtype=float) for name in names])
    for t, row in zip(time, columns):
        first = num(float(t)) if x_columns == "One" else ""
        out.append(first + "\t" + "\t".join(num(v) for v in row))
    return "\n".join(out) + "\n"
