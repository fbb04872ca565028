"""LabVIEW TDMS files (through npTDMS), e.g. an NI-DAQ force recording.

Channels come scaled to physical units (npTDMS applies DAQmx raw scaling, such
as int16 counts × slope → V); the time base is each channel's waveform
properties ``wf_start_offset`` + i·``wf_increment``.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator

import numpy as np

from pipeline.errors import DataError
from pipeline.timeseries import TimeSeries


def read_tdms(path: str | os.PathLike, *, group: str | None = None) -> TimeSeries:
    """Read one TDMS group into a :class:`TimeSeries` of scalar channels.

    Parameters
    ----------
    path : str or path-like
        The ``.tdms`` file (read-only; npTDMS writes no index file when reading).
    group : str, optional
        Group to read; default: the only group holding data.

    Returns
    -------
    TimeSeries
        ``time`` (n,) s from ``wf_start_offset`` and ``wf_increment``; one (n,)
        float channel per TDMS channel, named as in the file; units from
        ``unit_string``. ``info``: ``file``, ``format`` (``"tdms"``), ``group``,
        ``wf_increment_s``, ``wf_start_time`` (ISO string or None).

    Raises
    ------
    DataError
        Unreadable file, unknown or ambiguous group, channels of different
        lengths or increments, or a missing ``wf_increment``.
    """
    # npTDMS loads only when a TDMS file is read
    from nptdms import TdmsFile

    source = str(path)
    if not os.path.isfile(path):
        raise DataError(source, "file not found")
    try:
        with _nptdms_warnings() as warnings:
            tdms = TdmsFile.read(path)
    except Exception as exc:  # npTDMS raises bare ValueError/KeyError/struct.error on bad bytes
        raise DataError(source, f"not a readable TDMS file ({type(exc).__name__}: {exc})") from None
    # npTDMS reads what it can of a cut-off file and logs a warning: refuse instead,
    # in one line, and keep its log lines off the technician's screen.
    for message in warnings:
        if "less data than expected" in message or "not a multiple of the chunk size" in message:
            raise DataError(
                source,
                "truncated file: its last segment holds less data than its header declares",
            )
    groups = [g for g in tdms.groups() if any(len(ch) for ch in g.channels())]
    if group is None:
        if not groups:
            raise DataError(source, "holds no channel with data")
        if len(groups) > 1:
            names = ", ".join(repr(g.name) for g in groups)
            raise DataError(
                source,
                f"several groups hold data ({names}); name one in forces.tdms_group",
                where="key 'forces.tdms_group'",
            )
        chosen = groups[0]
    else:
        matches = [g for g in tdms.groups() if g.name == group]
        if not matches:
            names = ", ".join(repr(g.name) for g in tdms.groups())
            raise DataError(
                source, f"no group {group!r} (groups: {names})", where="key 'forces.tdms_group'"
            )
        chosen = matches[0]
    channels = [ch for ch in chosen.channels() if len(ch)]
    if not channels:
        raise DataError(source, "group holds no data", where=f"group {chosen.name!r}")
    lengths = {ch.name: len(ch) for ch in channels}
    n = len(channels[0])
    for name, length in lengths.items():
        if length != n:
            raise DataError(
                source,
                f"{length} samples where channel {channels[0].name!r} has {n} (mismatched stream lengths)",
                where=f"channel {name!r}",
            )
    increments = []
    for ch in channels:
        inc = ch.properties.get("wf_increment")
        if inc is None or not inc > 0:
            raise DataError(
                source,
                "no positive wf_increment: the sample rate is unknown",
                where=f"channel {ch.name!r}",
            )
        increments.append(float(inc))
    if max(increments) - min(increments) > 1e-9 * max(increments):
        worst = channels[int(np.argmax(np.abs(np.array(increments) - increments[0])))].name
        raise DataError(
            source,
            f"wf_increment {max(increments):g} s differs from {increments[0]:g} s (inconsistent rates)",
            where=f"channel {worst!r}",
        )
    offset = float(channels[0].properties.get("wf_start_offset", 0.0) or 0.0)
    time = offset + np.arange(n) * increments[0]
    data = {ch.name: np.asarray(ch[:], dtype=float) for ch in channels}
    units = {ch.name: str(ch.properties.get("unit_string", "")) for ch in channels}
    start = channels[0].properties.get("wf_start_time")
    info = {
        "file": source,
        "format": "tdms",
        "group": chosen.name,
        "wf_increment_s": increments[0],
        "wf_start_time": None if start is None else str(start),
    }
    return TimeSeries(time, data, units=units, info=info)


@contextlib.contextmanager
def _nptdms_warnings() -> Iterator[list[str]]:
    """Collect npTDMS's log messages (instead of letting them reach stderr)."""
    messages: list[str] = []

    class _Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            messages.append(record.getMessage())

    from nptdms.log import log_manager  # npTDMS prints through its own console handler

    logger = logging.getLogger("nptdms")  # its module loggers propagate here
    handler = _Collect(level=logging.WARNING)
    console = log_manager.console_handler
    console_level = console.level
    logger.addHandler(handler)
    console.setLevel(logging.CRITICAL + 1)
    try:
        yield messages
    finally:
        logger.removeHandler(handler)
        console.setLevel(console_level)
