"""File formats: one reader module per format, file → TimeSeries / points / arrays with units.

Readers never see a trial description or the settings: the path is positional,
every option keyword-only. The workflow picks the reader by the format name of
``trial.json`` through the dispatch tables below.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from pipeline.errors import DataError
from pipeline.io.c3d import read_c3d
from pipeline.io.dltdv import read_dltdv_xypts, read_dltdv_xyzpts
from pipeline.io.force_csv import read_force_csv
from pipeline.io.lvm import read_lvm
from pipeline.io.mot import read_mot
from pipeline.io.simi import read_simi_table
from pipeline.io.tdms import read_tdms
from pipeline.io.trc import read_trc
from pipeline.io.xmalab import read_xmalab_2d, read_xmalab_3d
from pipeline.timeseries import TimeSeries


def _c3d_analogs(path: str | os.PathLike) -> TimeSeries:
    return read_c3d(path)[0]


#: ``forces.format`` → (reader, the keyword options it takes). Each reader returns
#: the file's raw scalar channels as one TimeSeries on the file's own clock.
FORCE_READERS: dict[str, tuple[Callable[..., TimeSeries], tuple[str, ...]]] = {
    "lvm": (read_lvm, ()),
    "tdms": (read_tdms, ("group",)),
    "c3d": (_c3d_analogs, ()),
    "csv": (read_force_csv, ("time_column", "sample_rate_hz")),
    "mot": (read_mot, ()),
}

#: ``kinematics.format`` → reader of 2-D points (pixels per camera), where the format has them.
POINTS_2D_READERS: dict[str, Callable[..., Any]] = {
    "xmalab": read_xmalab_2d,
    "dltdv": read_dltdv_xypts,
}

#: ``kinematics.format`` → reader of 3-D points.
POINTS_3D_READERS: dict[str, Callable[..., Any]] = {
    "xmalab3d": read_xmalab_3d,
    "dltdv": read_dltdv_xyzpts,
    "trc": read_trc,
    "simi": read_simi_table,
}


def read_force_file(path: str | os.PathLike, format: str, **options: Any) -> TimeSeries:
    """A force file's raw scalar channels, read by the reader of ``format``.

    Parameters
    ----------
    path : path-like
        The file (opened read-only).
    format : str
        A key of :data:`FORCE_READERS`.
    **options
        Reader options (``group`` for TDMS, ``time_column`` and ``sample_rate_hz``
        for CSV); options a format does not take are ignored.

    Raises
    ------
    DataError
        An unknown format, or the reader's problem naming the file and line/column.
    """
    if format not in FORCE_READERS:
        raise DataError(
            path, f"unknown force format {format!r} (known: {', '.join(FORCE_READERS)})"
        )
    reader, accepted = FORCE_READERS[format]
    return reader(path, **{key: options[key] for key in accepted if key in options})
