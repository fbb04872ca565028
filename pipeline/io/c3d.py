"""C3D files (through ezc3d): analog channels and FORCE_PLATFORM parameters.

Analog channels are scaled to physical units as ``(raw − OFFSET) · SCALE ·
GEN_SCALE`` (ezc3d applies exactly this when it reads ``data/analogs``; the
test against the raw counts of ``others_Gait.anc`` pins it). Force platforms of
TYPE 2 (channels already in N and N·mm) and TYPE 4 (a 6 × 6 CAL_MATRIX applied
to the channels) are converted by :func:`pipeline.physics.forceplate.c3d_platform_forces`, following the
C3D specification: the plate axes come from CORNERS, ORIGIN is the vector from
the transducer origin to the surface centre in plate axes, and the loads are
rotated into the C3D's global frame.
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import atomic_path, open_raw
from pipeline.timeseries import TimeSeries

_LENGTH_TO_M = {"mm": 1e-3, "m": 1.0, "cm": 1e-2}
MOMENT_TO_NM = {
    "nmm": 1e-3,
    "n.mm": 1e-3,
    "n·mm": 1e-3,
    "ntmm": 1e-3,
    "nm": 1.0,
    "n.m": 1.0,
    "n·m": 1.0,
}


@dataclass(frozen=True)
class C3DPlatform:
    """One FORCE_PLATFORM entry of a C3D file.

    Attributes
    ----------
    number : int
        1-based platform number.
    type : int
        C3D plate type (2 and 4 are converted; others are listed only).
    channels : tuple of str
        Analog labels of Fx, Fy, Fz, Mx, My, Mz (TYPE 2/4).
    corners_m : ndarray, shape (4, 3)
        Surface corners in the global frame (m).
    origin_m : ndarray, shape (3,)
        Transducer origin → surface centre, plate axes (m).
    cal_matrix : ndarray, shape (6, 6) or None
        TYPE-4 CAL_MATRIX (as stored: outputs in N and the moment channels' unit).
    """

    number: int
    type: int
    channels: tuple[str, ...]
    corners_m: np.ndarray
    origin_m: np.ndarray
    cal_matrix: np.ndarray | None

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) plate axes → global axes from the corners (BTK / ezc3d construction).

        x along corner 2 → 1, z = x × (corner 4 → 1), y = z × x; exact for planar
        rectangular plates and the same as BTK's for slightly warped CORNERS.
        """
        c1, c2, _c3, c4 = self.corners_m
        x = (c1 - c2) / np.linalg.norm(c1 - c2)
        z = np.cross(x, c1 - c4)
        z = z / np.linalg.norm(z)
        return np.column_stack([x, np.cross(z, x), z])

    @property
    def centre_m(self) -> np.ndarray:
        """(3,) global position of the surface centre (m)."""
        return self.corners_m.mean(axis=0)


_PROCESSOR_BYTE_ORDER = {84: "<", 85: "<", 86: ">"}  # Intel, DEC (integers as Intel), MIPS
_PARAMETER_TYPE_BYTES = {-1: 1, 1: 1, 2: 2, 4: 4}  # character, byte, integer, float
_MAX_PARAMETER_DIMENSIONS = 7


def _structure_problem(path: str | os.PathLike) -> tuple[str, str] | None:
    """A problem with the C3D header or parameter section, as (problem, where), else None.

    ezc3d trusts the parameter records' sizes: a record shifted by one corrupt byte
    can declare gigabytes of parameter data, which ezc3d then spends minutes
    allocating before it fails. So the structure is checked first, following the
    C3D specification: the header's parameter block (byte 1) lies inside the file;
    the parameter section's processor type is Intel (84), DEC (85) or MIPS (86);
    and every group and parameter record, walked through their next-record offsets,
    has a group number, a data type of −1, 1, 2 or 4, at most 7 dimensions, data and
    description inside the parameter section, and a next record after its own end.
    When analog channels are used, ANALOG:SCALE and ANALOG:OFFSET hold a value for
    each (ezc3d crashes without them). A file shorter than one header block is left
    to ezc3d, which names it.
    """
    with open_raw(path, "rb") as handle:
        header = handle.read(512)
        if len(header) < 512:
            return None
        handle.seek(0, os.SEEK_END)
        size = handle.tell()
        parameter_block = header[0]
        start = (parameter_block - 1) * 512
        if parameter_block == 0 or start + 4 > size:
            blocks = -(-size // 512)
            return (
                f"the parameter section is said to start at block {parameter_block}, "
                f"but the file has {blocks} blocks",
                "header byte 1",
            )
        handle.seek(start)
        # The block count (byte 3) bounds the section; some writers overstate it, so
        # the file's end bounds it too.
        section = handle.read(4)
        section += handle.read(max(section[2] * 512 - 4, 0)) if len(section) == 4 else b""
    processor = section[3]
    if processor not in _PROCESSOR_BYTE_ORDER:
        return (
            f"processor type {processor} is not 84 (Intel), 85 (DEC) or 86 (MIPS)",
            f"parameter section, byte {start + 4}",
        )
    return _parameter_records_problem(section, start, _PROCESSOR_BYTE_ORDER[processor])


def _parameter_records_problem(section: bytes, start: int, order: str) -> tuple[str, str] | None:
    """Walk the parameter section's records, then check the analog scaling (see :func:`_structure_problem`).

    ``section`` holds the section's bytes from its 4-byte header on; ``start`` is its
    byte offset in the file (for the messages); ``order`` the struct byte order.
    """
    group_names: dict[int, str] = {}
    parameters: dict[tuple[int, str], tuple[int, tuple[int, ...], int]] = {}
    after = ""
    i = 4
    while i + 2 <= len(section):
        name_length = abs(struct.unpack_from("b", section, i)[0])
        group = struct.unpack_from("b", section, i + 1)[0]
        if name_length == 0:  # the end marker
            break
        where = f"parameter section, byte {start + i}"
        past_end = (f"the record{after} runs past the end of the parameter section", where)
        body = i + 4 + name_length
        if body > len(section):
            return past_end
        if group == 0:
            return (
                f"the record{after} has group number 0 (neither a group nor a parameter)",
                where,
            )
        name = section[i + 2 : i + 2 + name_length].decode("ascii", "replace")
        (offset,) = struct.unpack_from(order + "h", section, i + 2 + name_length)
        if group < 0:
            group_names[-group] = name
            label = f"group {name!r}"
        else:
            label = f"parameter '{group_names.get(group, f'group {group}')}:{name}'"
            if body + 2 > len(section):
                return past_end
            kind = struct.unpack_from("b", section, body)[0]
            n_dimensions = section[body + 1]
            if kind not in _PARAMETER_TYPE_BYTES:
                return (f"{label} has data type {kind}, not -1, 1, 2 or 4", where)
            if n_dimensions > _MAX_PARAMETER_DIMENSIONS:
                return (f"{label} has {n_dimensions} dimensions (at most 7)", where)
            dimensions = tuple(section[body + 2 : body + 2 + n_dimensions])
            data_at = body + 2 + n_dimensions
            body = data_at + _PARAMETER_TYPE_BYTES[kind] * math.prod(dimensions)
            parameters[(group, name.upper())] = (kind, dimensions, data_at)
        if body + 1 > len(section) or body + 1 + section[body] > len(section):
            return (f"{label} runs past the end of the parameter section", where)
        record_end = body + 1 + section[body]
        if offset == 0:  # the last record
            break
        following = i + 2 + name_length + offset
        if following < record_end:
            return (
                f"{label} points to its next record at byte {start + following}, "
                f"inside itself (it ends at byte {start + record_end})",
                where,
            )
        after = f" after {label}"
        i = following
    return _analog_scaling_problem(section, order, group_names, parameters)


def _analog_scaling_problem(section, order, group_names, parameters) -> tuple[str, str] | None:
    # ezc3d scales each used analog channel by ANALOG:SCALE and ANALOG:OFFSET and
    # crashes (segmentation fault) on a file that lacks either: one value per channel
    # is required.
    analog = next((g for g, name in group_names.items() if name.upper() == "ANALOG"), None)
    used = parameters.get((analog, "USED"))
    if analog is None or used is None or used[0] == -1 or not math.prod(used[1]):
        return None
    kind, _, data_at = used
    code = {1: "b", 2: "h", 4: "f"}[kind]
    (n_used,) = struct.unpack_from(order + code, section, data_at)
    if not n_used > 0:
        return None
    for name in ("SCALE", "OFFSET"):
        record = parameters.get((analog, name))
        if record is None:
            return (
                f"ANALOG:USED is {n_used:g} but there is no ANALOG:{name}",
                f"parameter 'ANALOG:{name}'",
            )
        count = 0 if record[0] == -1 else math.prod(record[1])
        if count < n_used:
            return (
                f"ANALOG:USED is {n_used:g} but ANALOG:{name} holds {count} values",
                f"parameter 'ANALOG:{name}'",
            )
    return None


def _truncation_problem(path: str | os.PathLike) -> str | None:
    """A problem when the file is shorter than the frames its header declares (else None).

    ezc3d reads a cut-off file up to its end and reports the frames it found, so the
    declared size is checked here, from the C3D header (words 2-5, 7-9: points, analog
    measurements per frame, first and last frame, scale factor whose sign selects
    float or integer storage, first data block) and the processor type in the
    parameter section (Intel or MIPS; DEC files and files with more frames than the
    header's 16-bit word holds are not checked).
    """
    with open_raw(path, "rb") as handle:
        header = handle.read(512)
        if len(header) < 512:
            return None  # ezc3d names an empty or tiny file
        parameter_block = header[0]
        handle.seek(max(parameter_block - 1, 0) * 512)
        parameter_header = handle.read(4)
        handle.seek(0, os.SEEK_END)
        size = handle.tell()
    if len(parameter_header) < 4:
        return None
    order = {84: "<", 86: ">"}.get(parameter_header[3])
    if order is None:
        return None
    points, analogs, first, last = struct.unpack(order + "4H", header[2:10])
    (scale,) = struct.unpack(order + "f", header[12:16])
    (data_block,) = struct.unpack(order + "H", header[16:18])
    if last == 0xFFFF or last < first or data_block < 1:
        return None
    frames = last - first + 1
    bytes_per_frame = (4 * points + analogs) * (4 if scale < 0 else 2)
    expected = (data_block - 1) * 512 + frames * bytes_per_frame
    if size >= expected:
        return None
    held = max(size - (data_block - 1) * 512, 0) // bytes_per_frame if bytes_per_frame else 0
    return f"truncated file: the header declares {frames} frames, the file holds {held}"


def read_c3d(path: str | os.PathLike) -> tuple[TimeSeries, list[C3DPlatform]]:
    """Read the analog channels and force-platform descriptions of a C3D file.

    Parameters
    ----------
    path : str or path-like
        The ``.c3d`` file (read-only).

    Returns
    -------
    analogs : TimeSeries
        ``time`` (n,) s at the analog rate (first frame at 0 s); one (n,)
        channel per ANALOG:LABELS entry (scaled; see module docstring), units
        from ANALOG:UNITS. ``info``: ``file``, ``format``, ``first_frame``,
        ``point_rate_hz``, ``sample_rate_hz``.
    platforms : list of C3DPlatform

    Raises
    ------
    DataError
        Unreadable file, duplicated analog labels, or inconsistent
        FORCE_PLATFORM parameters (naming the parameter).
    """
    # ezc3d (compiled C3D library) loads only when a C3D file is read or written
    import ezc3d

    source = str(path)
    if not os.path.isfile(path):
        raise DataError(source, "file not found")
    structure = _structure_problem(path)
    if structure:
        problem, where = structure
        raise DataError(source, problem, where=where)
    truncated = _truncation_problem(path)
    if truncated:
        raise DataError(source, truncated)
    try:
        c3d = ezc3d.c3d(os.fspath(path))
    except Exception as exc:  # ezc3d raises RuntimeError/IOError with C++ messages
        raise DataError(source, f"not a readable C3D file ({type(exc).__name__}: {exc})") from None
    params = c3d["parameters"]
    analog = params.get("ANALOG", {})
    labels = [str(label).strip() for label in analog.get("LABELS", {}).get("value", [])]
    values = np.asarray(c3d["data"]["analogs"], dtype=float)
    values = values.reshape(values.shape[-2], values.shape[-1]) if values.size else np.empty((0, 0))
    # LABELS may list more entries than ANALOG:USED channels (c3d.org Sample01).
    labels = labels[: values.shape[0]]
    if len(labels) != values.shape[0]:
        raise DataError(
            source,
            f"{len(labels)} labels for {values.shape[0]} analog channels",
            where="parameter 'ANALOG:LABELS'",
        )
    seen = set()
    for label in labels:
        if label in seen:
            raise DataError(
                source,
                "duplicated analog label",
                where=f"parameter 'ANALOG:LABELS', channel {label!r}",
            )
        seen.add(label)
    units_list = [str(u).strip() for u in analog.get("UNITS", {}).get("value", [])]
    units_list += [""] * (len(labels) - len(units_list))
    rate = float(c3d["header"]["analogs"]["frame_rate"])
    if not rate > 0 and "RATE" in analog:  # files without markers leave the header rate at 0
        rate = float(np.ravel(analog["RATE"]["value"])[0])
    if not rate > 0:
        raise DataError(
            source, f"analog rate {rate:g} Hz is not positive", where="parameter 'ANALOG:RATE'"
        )
    time = np.arange(values.shape[1]) / rate
    data = {label: values[k] for k, label in enumerate(labels)}
    units = dict(zip(labels, units_list))
    info = {
        "file": source,
        "format": "c3d",
        "first_frame": int(c3d["header"]["points"]["first_frame"]),
        "point_rate_hz": float(c3d["header"]["points"]["frame_rate"]),
        "sample_rate_hz": rate,
    }
    try:
        platforms = _platforms(params, labels, source)
    except (ValueError, IndexError, KeyError, TypeError) as exc:  # shapes that do not fit
        raise DataError(
            source,
            f"the force-platform parameters do not fit together ({type(exc).__name__}: {exc})",
            where="parameter 'FORCE_PLATFORM'",
        ) from None
    return TimeSeries(time, data, units=units, info=info), platforms


def _platforms(params, labels, source) -> list[C3DPlatform]:
    fp = params.get("FORCE_PLATFORM")
    if not fp:
        return []
    used = int(np.ravel(fp["USED"]["value"])[0]) if "USED" in fp else 0
    if used == 0:
        return []
    # CORNERS and ORIGIN are in POINT:UNITS (mm when a file without markers leaves it empty).
    unit_values = list(params.get("POINT", {}).get("UNITS", {}).get("value", [])) or ["mm"]
    point_units = str(unit_values[0]).strip().lower()
    to_m = _LENGTH_TO_M.get(point_units, 1e-3)
    types = np.ravel(fp["TYPE"]["value"]).astype(int)
    channel = (
        np.asarray(fp["CHANNEL"]["value"]).reshape(-1, used, order="F") if "CHANNEL" in fp else None
    )
    corners = np.asarray(fp["CORNERS"]["value"], dtype=float).reshape(3, 4, used, order="F")
    origin = np.asarray(fp["ORIGIN"]["value"], dtype=float).reshape(3, used, order="F")
    cal = fp.get("CAL_MATRIX", {}).get("value")
    if len(types) < used or channel is None:
        raise DataError(
            source,
            f"USED = {used} but TYPE/CHANNEL describe fewer plates",
            where="parameter 'FORCE_PLATFORM'",
        )
    platforms = []
    for k in range(used):
        indices = channel[:, k].astype(int)
        if np.any(indices < 1) or np.any(indices > len(labels)):
            raise DataError(
                source,
                f"plate {k + 1} refers to analog channel {indices.max()} of {len(labels)}",
                where="parameter 'FORCE_PLATFORM:CHANNEL'",
            )
        matrix = None
        if types[k] == 4:
            if cal is None:
                raise DataError(
                    source,
                    f"TYPE-4 plate {k + 1} has no CAL_MATRIX",
                    where="parameter 'FORCE_PLATFORM:CAL_MATRIX'",
                )
            # Stored column-major (Fortran order), one 6 x 6 block per plate.
            matrix = np.asarray(cal, dtype=float).reshape(6, 6, -1, order="F")[:, :, k]
        plate_origin = origin[:, k] * to_m
        if plate_origin[2] > 0:
            # Vicon stores ORIGIN with the opposite sign (transducer below the
            # surface must give z < 0 in plate axes); ezc3d and BTK flip it too.
            plate_origin = -plate_origin
        platforms.append(
            C3DPlatform(
                number=k + 1,
                type=int(types[k]),
                channels=tuple(labels[i - 1] for i in indices),
                corners_m=corners[:, :, k].T * to_m,
                origin_m=plate_origin,
                cal_matrix=matrix,
            )
        )
    return platforms


def write_type4_c3d(
    destination: str | os.PathLike,
    time: np.ndarray,
    plates: list[tuple[object, np.ndarray]],
    *,
    labels: list[tuple[str, ...]] | None = None,
) -> None:
    """Write force plates as a C3D with TYPE-4 FORCE_PLATFORM entries (volts + ATI matrix).

    Parameters
    ----------
    destination : str or path-like
        Output ``.c3d`` path (written atomically; never beside raw data unless asked).
    time : ndarray, shape (n,)
        Uniform sample times (s); the analog rate is taken from them.
    plates : list of (PlateSpec, ndarray (n, 6))
        Each plate's geometry and calibration (:class:`pipeline.trial.PlateSpec`,
        SI calibration matrix) and its bias-free gauge voltages.
    labels : list of tuples of 6 str, optional
        Analog labels per plate (default ``Fx1``..``Mz1``, ...).

    Notes
    -----
    The C3D global frame is our lab frame (x travel, y up, z lateral), lengths
    in mm. Plate axes are the C3D convention (z into the plate: our sensor axes
    rotated 180° about x), so ``ORIGIN = (cx, −cy, −h)`` and
    ``CAL_MATRIX = −F·S·C`` with F that rotation applied to forces and moments,
    S = diag(1, 1, 1, 1000, 1000, 1000) for N·mm, and the sign turning our
    "load applied to the plate" into the C3D's reaction. ezc3d and
    :func:`pipeline.physics.forceplate.c3d_platform_forces` read the file back to the same ground reaction
    (tested).
    """
    # ezc3d (compiled C3D library) loads only when a C3D file is read or written
    import ezc3d

    time = np.asarray(time, dtype=float)
    rate = float(round(1.0 / np.median(np.diff(time)), 9))
    flip = np.diag([1.0, -1.0, -1.0])
    flip6 = np.kron(np.eye(2), flip)
    to_nmm = np.diag([1.0, 1.0, 1.0, 1e3, 1e3, 1e3])
    all_labels: list[str] = []
    analogs = []
    corners = np.zeros((3, 4, len(plates)))
    origins = np.zeros((3, len(plates)))
    cal = np.zeros((6, 6, len(plates)))
    channel = np.zeros((6, len(plates)), dtype=int)
    for k, (plate, volts) in enumerate(plates):
        names = (
            labels[k]
            if labels
            else tuple(f"{c}{plate.id}" for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz"))
        )
        channel[:, k] = np.arange(6) + len(all_labels) + 1
        all_labels.extend(names)
        analogs.append(np.asarray(volts, dtype=float).T)
        cal[:, :, k] = -flip6 @ to_nmm @ plate.calibration_matrix
        rotation = plate.rotation @ flip
        half = 0.5 * (plate.size_m if plate.size_m is not None else np.array([0.1, 0.1]))
        x, y = rotation[:, 0], rotation[:, 1]
        centre = plate.origin_m
        for j, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
            corners[:, j, k] = (centre + sx * half[0] * x + sy * half[1] * y) * 1e3
        cx, cy = plate.surface_centre_xy_m
        origins[:, k] = np.array([cx, -cy, -plate.sensor_offset_h_m]) * 1e3
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [rate]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(all_labels)
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = tuple("V" for _ in all_labels)
    c3d["data"]["analogs"] = np.vstack(analogs)[None]
    c3d["data"]["points"] = np.zeros((4, 0, time.size))
    c3d.add_parameter("POINT", "UNITS", ["mm"])
    _add_int_parameter(c3d, "FORCE_PLATFORM", "USED", [len(plates)], [1])
    _add_int_parameter(c3d, "FORCE_PLATFORM", "TYPE", [4] * len(plates), [len(plates)])
    _add_int_parameter(c3d, "FORCE_PLATFORM", "ZERO", [1, 0], [2])
    c3d.add_parameter("FORCE_PLATFORM", "CORNERS", corners)
    c3d.add_parameter("FORCE_PLATFORM", "ORIGIN", origins)
    _add_int_parameter(
        c3d, "FORCE_PLATFORM", "CHANNEL", channel.ravel(order="F").tolist(), list(channel.shape)
    )
    c3d.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", cal)
    with atomic_path(destination) as tmp:
        written = tmp.with_name(tmp.name + ".c3d")  # ezc3d appends .c3d to other names
        try:
            c3d.write(str(written))
            os.replace(written, tmp)
        finally:
            if written.exists():
                written.unlink()


def _add_int_parameter(c3d, group: str, name: str, values: list[int], shape: list[int]) -> None:
    # ezc3d's add_parameter stores Python ints as floats; FORCE_PLATFORM:USED,
    # TYPE and CHANNEL must be INT parameters for readers (ezc3d itself included).
    from ezc3d import ezc3d as swig

    parameter = swig.Parameter(name, "")
    parameter.set(swig.VecInt([int(v) for v in values]), swig.VecUInt([int(n) for n in shape]))
    c3d._storage["parameters"].add_parameter(group, parameter)
