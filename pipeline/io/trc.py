"""OpenSim / Motion Analysis ``.trc`` marker files (tab-separated), which other labs exchange.

Layout::

    PathFileType  4  (X/Y/Z)  trial.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    1000.00   1000.00     2000       16          mm     1000.00       1                   2000
    Frame#  Time  tob              occ  ...
                  X1   Y1   Z1     X2   Y2   Z2 ...
    (an optional blank line)
    1       0.000 12.3 4.5  6.7    ...

Missing coordinates are empty cells (or NaN). A trailing tab at the end of a row is tolerated. The
header's ``NumFrames`` and ``NumMarkers`` must match the data: a short file is truncated.
"""

from __future__ import annotations

import os

from pipeline.errors import DataError
from pipeline.io.landmark_data import Points3D, frame_numbers, parse_numeric_rows, read_text_lines

_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
_KEYS = (
    "DataRate",
    "CameraRate",
    "NumFrames",
    "NumMarkers",
    "Units",
    "OrigDataRate",
    "OrigDataStartFrame",
    "OrigNumFrames",
)


def read_trc(path: str | os.PathLike) -> Points3D:
    """Read a ``.trc`` file (read-only).

    Returns
    -------
    Points3D
        ``xyz`` (n_frames, n_markers, 3) in ``unit`` (``mm``, ``cm`` or ``m``, from the header);
        ``frames`` from the ``Frame#`` column; ``frame_rate_hz`` from ``DataRate``; ``info["time_s"]``
        the ``Time`` column.

    Raises
    ------
    DataError
        Not a TRC header, unknown units, a marker/coordinate header that does not match
        ``NumMarkers``, rows of the wrong length, fewer or more rows than ``NumFrames``, a bad number.
    """
    source = os.fspath(path)
    lines = read_text_lines(path)
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise DataError(
            source, "not a TRC file (line 1 must start with 'PathFileType')", where="line 1"
        )
    keys = [cell.strip() for cell in lines[1].split("\t")]
    values = [cell.strip() for cell in lines[2].split("\t")]
    for key in ("DataRate", "NumFrames", "NumMarkers", "Units"):
        if key not in keys:
            raise DataError(
                source, f"header lacks {key!r} (expected {', '.join(_KEYS)})", where="line 2"
            )
    if len(values) < len(keys):
        raise DataError(
            source, f"{len(values)} header values for {len(keys)} header keys", where="line 3"
        )
    header = dict(zip(keys, values))

    def number(key: str, integer: bool = False) -> float:
        try:
            value = float(header[key])
        except ValueError:
            raise DataError(
                source,
                f"{key} must be a number, got {header[key]!r}",
                where=f"line 3, column {keys.index(key) + 1}",
            ) from None
        if (integer and value != int(value)) or value < 0:
            raise DataError(
                source,
                f"{key} must be a non-negative integer, got {header[key]!r}",
                where=f"line 3, column {keys.index(key) + 1}",
            )
        return value

    rate = number("DataRate")
    n_frames = int(number("NumFrames", integer=True))
    n_markers = int(number("NumMarkers", integer=True))
    unit = header["Units"]
    if unit not in _UNITS:
        raise DataError(
            source,
            f"Units must be one of {', '.join(_UNITS)}, got {unit!r}",
            where=f"line 3, column {keys.index('Units') + 1}",
        )
    names_row = lines[3].rstrip("\r\n").split("\t")
    if len(names_row) < 2 or names_row[0].strip() != "Frame#" or names_row[1].strip() != "Time":
        raise DataError(source, "line 4 must start with 'Frame#' and 'Time'", where="line 4")
    markers = [cell.strip() for cell in names_row[2:] if cell.strip()]
    if len(markers) != n_markers:
        raise DataError(
            source, f"{len(markers)} marker names, NumMarkers says {n_markers}", where="line 4"
        )
    if len(set(markers)) != len(markers):
        raise DataError(source, "marker names repeat", where="line 4")
    axes_row = [cell.strip() for cell in lines[4].split("\t")]
    expected = [f"{axis}{m + 1}" for m in range(n_markers) for axis in "XYZ"]
    got = [cell for cell in axes_row[2:] if cell]
    if got != expected:
        first_bad = next(
            (i for i, (a, b) in enumerate(zip(got, expected)) if a != b),
            min(len(got), len(expected)),
        )
        raise DataError(
            source,
            f"coordinate labels must be X1 Y1 Z1 ... Z{n_markers}; found {len(got)} labels, first mismatch at label {first_bad + 1}",
            where="line 5",
        )
    body_start = 5
    while body_start < len(lines) and not lines[body_start].strip():
        body_start += 1
    body = lines[body_start:]
    while body and not body[-1].strip():
        body.pop()
    n_columns = 2 + 3 * n_markers
    rows = []
    for offset, line in enumerate(body):
        cells = [cell.strip() for cell in line.split("\t")]
        if len(cells) == n_columns + 1 and cells[-1] == "":
            cells.pop()  # trailing tab
        if len(cells) != n_columns:
            what = "truncated row" if len(cells) < n_columns else "extra cells in row"
            raise DataError(
                source,
                f"{what}: {len(cells)} cells, expected {n_columns}",
                where=f"line {body_start + offset + 1}",
            )
        rows.append(cells)
    if len(rows) != n_frames:
        raise DataError(
            source, f"has {len(rows)} data rows, NumFrames says {n_frames} (truncated file?)"
        )
    column_names = ["Frame#", "Time"] + [f"{m}_{axis}" for m in markers for axis in "XYZ"]
    values_array = parse_numeric_rows(
        rows, source=source, first_line_number=body_start + 1, header=column_names
    )

    frames = frame_numbers(values_array[:, 0], source=source, first_line_number=body_start + 1)
    xyz = values_array[:, 2:].reshape(len(rows), n_markers, 3)
    info = {"time_s": values_array[:, 1], "header": header}
    return Points3D(
        markers=markers,
        xyz=xyz,
        frames=frames,
        unit=unit,
        frame_rate_hz=rate,
        info=info,
        source=source,
    )
