"""Segment-parameter tables (CSV): the mass fractions and CoM positions of the kinematic CoM.

Each row is a segment between two landmark roles (or a point mass at one), its mass
fraction and the position of its CoM from the proximal to the distal landmark
(Nyakatura et al. 2012). The table's schema is ``data_schemas/segment_table.schema.json``;
``builtin:<name>`` names a table shipped with the package.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import DataError
from pipeline.fileio import open_raw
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
class SegmentTable:
    """Segments whose mass fractions sum to one; ``source`` names the file."""

    segments: tuple[Segment, ...]
    source: str

    @property
    def roles(self) -> set[str]:
        """Every landmark role the table needs."""
        needed = {s.proximal_role for s in self.segments}
        needed |= {s.distal_role for s in self.segments if s.distal_role}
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
    with open_raw(file_path, "r", encoding="utf-8") as handle:
        lines = handle.read().splitlines()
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
