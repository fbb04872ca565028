"""Segment models: the mass fractions and CoM positions of the kinematic CoM.

Two file formats:

- a **segment table** (CSV, ``data_schemas/segment_table.schema.json``): each row is a
  segment between two landmark roles (or a point mass at one), its mass fraction and
  the position of its CoM from the proximal to the distal landmark (Nyakatura et al.
  2012);
- a **segment model** (JSON, ``data_schemas/segment_model.schema.json``) for what a
  real animal needs: a segment's CoM in a local frame built from two or three
  landmarks (along the proximal→distal axis as a fraction that may be negative or
  above 1, perpendicular to it in the sagittal plane and laterally, as fractions of
  the segment length or in metres), a rigid cluster of three or more landmarks with
  its CoM given in the cluster's reference frame (a CT scan or cadaver study), or a
  point mass at a landmark. The file must cite its ``source``.

Both check that the mass fractions sum to 1. ``builtin:<name>`` names a table shipped
with the package. The geometry is computed by :mod:`pipeline.method.com`.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import read_json_object, read_raw_text
from pipeline.schemas import schema_problems

BUILTIN_TABLES = {
    "synthetic_quail": Path(__file__).resolve().parents[1] / "data" / "segments_synthetic_quail.csv"
}
TABLE_COLUMNS = ("segment", "proximal_role", "distal_role", "mass_fraction", "com_fraction")
MASS_FRACTION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Segment:
    """One row of the segment-parameter table (fractions dimensionless)."""

    name: str
    proximal_role: str
    distal_role: str | None
    mass_fraction: float
    com_fraction: float


@dataclass(frozen=True)
class FrameSegment:
    """A segment whose CoM is given in a local frame built from two or three landmarks.

    The frame (computed by :func:`pipeline.method.com.segment_frame`): ``e1`` the unit
    vector from ``proximal_role`` to ``distal_role`` (length ``L``); ``e2`` perpendicular
    to it in the sagittal plane; ``e3 = e1 × e2`` lateral. With two landmarks the
    sagittal plane is the one containing ``e1`` and normal to the lateral lab axis z
    (the bird's right): ``e2`` is ``e1`` turned by +90° about z (for a segment pointing
    forward, +x, it points up; pointing down, it points forward) and ``e3`` is +z.
    With a third landmark (``plane_role``) the sagittal plane contains all three and
    ``e2`` points towards the third.

    Attributes
    ----------
    name : str
    proximal_role, distal_role : str
        Landmark roles of the axis.
    plane_role : str or None
        Third landmark defining the sagittal plane.
    mass_fraction : float
        Segment mass / body mass.
    along_fraction : float
        CoM along ``e1`` in units of ``L`` from the proximal landmark (may be < 0 or > 1).
    normal_fraction, normal_m : float
        CoM along ``e2``: ``normal_fraction * L + normal_m`` (m; one of the two is zero).
    lateral_fraction, lateral_m : float
        CoM along ``e3``: ``lateral_fraction * L + lateral_m`` (m).
    """

    name: str
    proximal_role: str
    distal_role: str
    plane_role: str | None
    mass_fraction: float
    along_fraction: float
    normal_fraction: float = 0.0
    normal_m: float = 0.0
    lateral_fraction: float = 0.0
    lateral_m: float = 0.0

    @property
    def roles(self) -> set[str]:
        """The landmark roles the segment needs."""
        return {self.proximal_role, self.distal_role} | ({self.plane_role} - {None})


@dataclass(frozen=True)
class ClusterSegment:
    """A rigid cluster of three or more landmarks with its CoM in the cluster's reference frame.

    Attributes
    ----------
    name : str
    mass_fraction : float
    reference_m : dict of str to ndarray, shape (3,)
        Each landmark role's position in the reference frame (m), e.g. the CT scan's.
    com_m : ndarray, shape (3,)
        The segment's CoM in the same frame (m).
    """

    name: str
    mass_fraction: float
    reference_m: dict[str, np.ndarray]
    com_m: np.ndarray

    @property
    def roles(self) -> set[str]:
        """The landmark roles the segment needs."""
        return set(self.reference_m)


@dataclass(frozen=True)
class PointMass:
    """A point mass at a landmark."""

    name: str
    role: str
    mass_fraction: float

    @property
    def roles(self) -> set[str]:
        """The landmark role the segment needs."""
        return {self.role}


@dataclass(frozen=True)
class SegmentTable:
    """Segments whose mass fractions sum to one; ``source`` names the file.

    ``citation`` is the published (or measured) origin of the numbers, required in a
    segment model (JSON); a CSV table gives it in its comment lines.
    """

    segments: tuple[Segment | FrameSegment | ClusterSegment | PointMass, ...]
    source: str
    citation: str | None = None

    @property
    def roles(self) -> set[str]:
        """Every landmark role the table needs."""
        needed: set[str] = set()
        for s in self.segments:
            if isinstance(s, Segment):
                needed |= {s.proximal_role} | ({s.distal_role} - {None})
            else:
                needed |= s.roles
        return needed


def load_segment_table(
    path: str | os.PathLike, *, base_dir: str | os.PathLike | None = None
) -> SegmentTable:
    """Read and validate a segment-parameter table (CSV, ``#`` comment lines allowed).

    Parameters
    ----------
    path : str or path-like
        A CSV with columns ``segment, proximal_role, distal_role, mass_fraction,
        com_fraction``, or ``"builtin:<name>"`` for a packaged table.
    base_dir : path-like, optional
        Folder a relative ``path`` is resolved against (the trial folder).

    Returns
    -------
    SegmentTable

    Raises
    ------
    DataError
        Naming the file and line of a bad row, or the mass fractions' sum.

    Examples
    --------
    >>> table = load_segment_table("builtin:synthetic_quail")
    >>> round(sum(s.mass_fraction for s in table.segments), 6)
    1.0
    """
    text_path = os.fspath(path)
    if text_path.startswith("builtin:"):
        name = text_path.removeprefix("builtin:")
        if name not in BUILTIN_TABLES:
            raise DataError(
                text_path, f"unknown built-in segment table (known: {', '.join(BUILTIN_TABLES)})"
            )
        file_path = BUILTIN_TABLES[name]
    else:
        file_path = Path(text_path)
        if base_dir is not None and not file_path.is_absolute():
            file_path = Path(base_dir) / file_path
    if not file_path.is_file():
        raise DataError(file_path, "segment table not found")
    if file_path.suffix.lower() == ".json":
        return load_segment_model(file_path)
    lines = read_raw_text(file_path)[0].splitlines()
    numbered = [
        (i + 1, line)
        for i, line in enumerate(lines)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not numbered:
        raise DataError(file_path, "segment table is empty")
    header_line, header = numbered[0]
    columns = [c.strip() for c in next(csv.reader(io.StringIO(header)))]
    missing = [c for c in TABLE_COLUMNS if c not in columns]
    if missing:
        raise DataError(
            file_path, f"missing column(s) {', '.join(missing)}", where=f"line {header_line}"
        )
    segments = []
    for line_number, line in numbered[1:]:
        cells = [c.strip() for c in next(csv.reader(io.StringIO(line)))]
        if len(cells) != len(columns):
            raise DataError(
                file_path,
                f"expected {len(columns)} fields, got {len(cells)}",
                where=f"line {line_number}",
            )
        row: dict[str, object] = dict(zip(columns, cells))
        for key in ("mass_fraction", "com_fraction"):
            try:
                row[key] = float(row[key])
            except ValueError:
                raise DataError(
                    file_path,
                    f"not a number: {row[key]!r}",
                    where=f"line {line_number}, column {key!r}",
                ) from None
        row["distal_role"] = row["distal_role"] or None
        problems = schema_problems({k: row[k] for k in TABLE_COLUMNS}, "segment_table.schema.json")
        if problems:
            key, message = problems[0]
            raise DataError(file_path, message, where=f"line {line_number}, column {key!r}")
        segments.append(
            Segment(
                str(row["segment"]),
                str(row["proximal_role"]),
                row["distal_role"],  # type: ignore[arg-type]
                float(row["mass_fraction"]),  # type: ignore[arg-type]
                float(row["com_fraction"]),  # type: ignore[arg-type]
            )
        )
    total = sum(s.mass_fraction for s in segments)
    if abs(total - 1.0) > MASS_FRACTION_TOLERANCE:
        raise DataError(
            file_path, f"mass fractions sum to {total:.6g}, not 1", where="column 'mass_fraction'"
        )
    return SegmentTable(tuple(segments), os.fspath(file_path))


def load_segment_model(path: str | os.PathLike) -> SegmentTable:
    """Read and validate a segment model (JSON, ``data_schemas/segment_model.schema.json``).

    Parameters
    ----------
    path : path-like
        The model file.

    Returns
    -------
    SegmentTable
        Of :class:`FrameSegment`, :class:`ClusterSegment` and :class:`PointMass`,
        with the file's ``source`` as ``citation``.

    Raises
    ------
    DataError
        Naming the file and key: a schema violation, a cluster whose reference
        landmarks are collinear, mass fractions not summing to 1.
    """
    file_path = Path(path)
    spec = read_json_object(file_path, "a segment model")
    problems = schema_problems(spec, "segment_model.schema.json")
    if problems:
        key, message = problems[0]
        more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
        raise DataError(file_path, message + more, where=f"key '{key}'")
    segments = []
    for i, entry in enumerate(spec["segments"]):
        name, mass = entry["name"], float(entry["mass_fraction"])
        if "point" in entry:
            segments.append(PointMass(name, entry["point"], mass))
        elif "cluster" in entry:
            cluster = entry["cluster"]
            reference = {
                role: np.asarray(p, dtype=float) for role, p in cluster["reference_m"].items()
            }
            points = np.array(list(reference.values()))
            if np.linalg.matrix_rank(points - points.mean(axis=0), tol=1e-9) < 2:
                raise DataError(
                    file_path,
                    "the cluster's reference landmarks are collinear: they define no frame",
                    where=f"key 'segments[{i}].cluster.reference_m'",
                )
            segments.append(
                ClusterSegment(name, mass, reference, np.asarray(cluster["com_m"], dtype=float))
            )
        else:
            frame, com = entry["frame"], entry["com"]
            segments.append(
                FrameSegment(
                    name,
                    frame["proximal"],
                    frame["distal"],
                    frame.get("plane"),
                    mass,
                    float(com["along_fraction"]),
                    float(com.get("normal_fraction", 0.0)),
                    float(com.get("normal_m", 0.0)),
                    float(com.get("lateral_fraction", 0.0)),
                    float(com.get("lateral_m", 0.0)),
                )
            )
    total = sum(s.mass_fraction for s in segments)
    if abs(total - 1.0) > MASS_FRACTION_TOLERANCE:
        raise DataError(
            file_path,
            f"mass fractions sum to {total:.6g}, not 1",
            where="key 'segments[].mass_fraction'",
        )
    return SegmentTable(tuple(segments), os.fspath(file_path), citation=spec["source"])
