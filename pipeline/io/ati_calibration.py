"""ATI ``.cal`` (XML) six-axis sensor calibration files: the 6 × 6 volts → loads matrix."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ElementTree

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import open_raw

ATI_TORQUE_UNITS = {"N-mm": "N·mm", "Nmm": "N·mm", "N-m": "N·m", "Nm": "N·m"}


def read_ati_calibration(path: str | os.PathLike) -> tuple[np.ndarray, str]:
    """The 6 × 6 matrix of an ATI ``.cal`` (XML) calibration file.

    Parameters
    ----------
    path : str or path-like
        ATI calibration file: ``<FTSensor><Calibration ForceUnits="N"
        TorqueUnits="N-mm"> ... <UserAxis Name="Fx" values="..."/> ...``.

    Returns
    -------
    matrix : ndarray, shape (6, 6)
        Rows Fx, Fy, Fz, Tx, Ty, Tz of the user-axis calibration: force per
        volt in N, torque per volt in ``torque_unit`` (not yet converted).
    torque_unit : str
        ``"N·mm"`` or ``"N·m"``.

    Raises
    ------
    DataError
        Unreadable XML, a missing or malformed ``UserAxis`` row, or units other
        than N and N-mm / N-m.
    """
    source = str(path)
    try:
        with open_raw(path, "rb") as handle:
            root = ElementTree.parse(handle).getroot()
    except FileNotFoundError:
        raise DataError(source, "calibration file not found") from None
    except ElementTree.ParseError as exc:
        line, column = exc.position
        raise DataError(
            source, "not a valid ATI .cal (XML) file", where=f"line {line}, column {column}"
        ) from None
    calibration = root if root.tag == "Calibration" else root.find("Calibration")
    if calibration is None:
        raise DataError(source, "no <Calibration> element (not an ATI .cal file?)")
    force_unit = calibration.get("ForceUnits", "N")
    if force_unit != "N":
        raise DataError(
            source,
            f"ForceUnits must be N; got {force_unit!r}",
            where="key 'Calibration.ForceUnits'",
        )
    torque_raw = calibration.get("TorqueUnits", "N-mm")
    if torque_raw not in ATI_TORQUE_UNITS:
        raise DataError(
            source,
            f"TorqueUnits must be N-mm or N-m; got {torque_raw!r}",
            where="key 'Calibration.TorqueUnits'",
        )
    rows = {}
    for axis in calibration.findall("UserAxis"):
        name = axis.get("Name", "")
        try:
            values = [float(v) for v in axis.get("values", "").split()]
        except ValueError:
            raise DataError(
                source, "values are not numbers", where=f"key 'UserAxis[{name}]'"
            ) from None
        if len(values) != 6:
            raise DataError(
                source, f"needs 6 values, got {len(values)}", where=f"key 'UserAxis[{name}]'"
            )
        rows[name] = values
    order = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
    for name in order:
        if name not in rows:
            raise DataError(source, f"no UserAxis row {name!r}", where="key 'Calibration.UserAxis'")
    return np.array([rows[name] for name in order], dtype=float), ATI_TORQUE_UNITS[torque_raw]
