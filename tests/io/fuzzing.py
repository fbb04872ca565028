"""Seeded corruption of real reader inputs, shared by the reader fuzz tests and benchmarks/fuzz_readers.py.

Every reader of a raw file format gets files it can read (the real external files
in ``../shared/data/external/``, the bundled example trials and the test data),
corrupted one way per case: truncated, bytes flipped, a line inserted or deleted,
a number turned into text or NaN. The contract: each case ends in a
:class:`~pipeline.errors.DataError` or a read, never another exception.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.errors import DataError
from pipeline.io import c3d, dltdv, force_csv, lvm, mot, tdms, trc, xmalab

REPO = Path(__file__).resolve().parents[2]
EXTERNAL = REPO.parent / "shared" / "data" / "external"
MAX_SEED_BYTES = 400_000  # larger files make each case slow without new kinds of corruption
MAX_SEEDS = 4

#: reader name -> (reader, file-name patterns of its inputs)
READERS: dict[str, tuple[Callable, tuple[str, ...]]] = {
    "lvm": (lvm.read_lvm, ("*.lvm",)),
    "tdms": (tdms.read_tdms, ("*.tdms",)),
    "c3d": (lambda p: c3d.read_c3d(p)[0], ("*.c3d",)),
    "force_csv": (force_csv.read_force_csv, ("*.csv",)),
    "mot": (mot.read_mot, ("*.mot",)),
    "trc": (trc.read_trc, ("*.trc",)),
    "xmalab_2d": (xmalab.read_xmalab_2d, ("*.csv",)),
    "dltdv_xypts": (dltdv.read_dltdv_xypts, ("*xypts*.csv",)),
    "dltdv_xyzpts": (dltdv.read_dltdv_xyzpts, ("*xyzpts*.csv",)),
}

MUTATIONS = (
    "truncate",
    "flip_bytes",
    "insert_line",
    "delete_line",
    "number_to_text",
    "number_to_nan",
)
_NUMBER = re.compile(rb"-?\d+(?:[.,]\d+)?(?:[eE][-+]?\d+)?")


def _quietly_reads(reader: Callable, path: Path) -> bool:
    try:
        reader(path)
    except Exception:  # a candidate seed the reader does not take: not a seed
        return False
    return True


def write_synthetic_seeds(folder: Path) -> Path:
    """Small synthetic inputs for the formats the real files lack (plain force CSVs)."""
    folder.mkdir(parents=True, exist_ok=True)
    t = np.arange(200) / 1000.0
    rows = [f"{ti:.3f},{np.sin(40 * ti):.6f},{0.1 * ti:.6f},{2 + np.cos(30 * ti):.6f}" for ti in t]
    (folder / "forces_comma.csv").write_text(
        "time,Fx1 [N],Fy1 [N],Fz1 [N]\n" + "\n".join(rows) + "\n"
    )
    semicolon = [r.replace(",", ";") for r in rows]
    (folder / "forces_semicolon.csv").write_text(
        "# plate 1\ntime_s;Fx1 (V);Fy1 (V);Fz1 (V)\n" + "\n".join(semicolon) + "\n"
    )
    return folder


def seed_files(name: str, synthetic: Path | None = None) -> list[Path]:
    """Up to :data:`MAX_SEEDS` files the reader ``name`` reads unmodified, smallest first.

    ``synthetic``: a folder of :func:`write_synthetic_seeds`, searched too.
    """
    reader, patterns = READERS[name]
    folders = [EXTERNAL, REPO / "examples" / "trials", REPO / "tests" / "io" / "data"]
    if synthetic is not None:
        folders.append(synthetic)
    candidates = sorted(
        {
            p
            for folder in folders
            if folder.is_dir()
            for pattern in patterns
            for p in folder.rglob(pattern)
            if p.is_file() and p.stat().st_size <= MAX_SEED_BYTES
        },
        key=lambda p: (p.stat().st_size, str(p)),
    )
    seeds = []
    for path in candidates:
        if _quietly_reads(reader, path):
            seeds.append(path)
        if len(seeds) == MAX_SEEDS:
            break
    return seeds


def mutate(data: bytes, kind: str, rng: np.random.Generator) -> bytes:
    """``data`` corrupted one way (``kind`` of :data:`MUTATIONS`), reproducibly from ``rng``."""
    if not data:
        return data
    if kind == "truncate":
        return data[: int(rng.integers(0, len(data)))]
    if kind == "flip_bytes":
        out = bytearray(data)
        for index in rng.integers(0, len(out), size=int(rng.integers(1, 6))):
            out[index] ^= 1 << int(rng.integers(0, 8))
        return bytes(out)
    lines = data.split(b"\n")
    if kind == "insert_line":
        junk = [b"", b"garbage,,;\t1.2.3", lines[int(rng.integers(0, len(lines)))], b"\x00\xff"]
        lines.insert(int(rng.integers(0, len(lines) + 1)), junk[int(rng.integers(0, len(junk)))])
        return b"\n".join(lines)
    if kind == "delete_line":
        if len(lines) > 1:
            del lines[int(rng.integers(0, len(lines)))]
        return b"\n".join(lines)
    numbers = list(_NUMBER.finditer(data))
    if not numbers:
        return mutate(data, "flip_bytes", rng)
    match = numbers[int(rng.integers(0, len(numbers)))]
    replacement = b"abc" if kind == "number_to_text" else b"NaN"
    return data[: match.start()] + replacement + data[match.end() :]


@dataclass
class FuzzReport:
    """What happened to ``cases`` corrupted inputs of one reader."""

    reader: str
    cases: int = 0
    reads: int = 0
    data_errors: int = 0
    crashes: list[str] | None = None

    def __post_init__(self):
        self.crashes = [] if self.crashes is None else self.crashes


def fuzz_reader(
    name: str,
    n_cases: int,
    folder: Path,
    *,
    seed: int = 0,
    guard: Callable | None = None,
    first_case: int = 0,
    on_case: Callable[[int, FuzzReport], None] | None = None,
) -> FuzzReport:
    """Run ``n_cases`` corrupted inputs through reader ``name``; each crash is listed.

    Parameters
    ----------
    name : str
        A key of :data:`READERS`.
    n_cases : int
    folder : Path
        Where the corrupted files are written (one at a time, same name as the seed).
    seed : int
        The generator's seed: the same seed gives the same cases.
    guard : callable, optional
        A context-manager factory wrapped around each read.
    first_case : int
        Skip the cases before this one (still drawn, so case numbers stay those of
        ``seed``): the benchmark resumes after a case that killed its process.
    on_case : callable, optional
        Called with each case number and the report so far before the case's read.
    """
    reader, _ = READERS[name]
    seeds = seed_files(name, write_synthetic_seeds(folder / "synthetic"))
    report = FuzzReport(name)
    if not seeds:
        return report
    rng = np.random.default_rng([seed, sum(name.encode())])
    originals = [p.read_bytes() for p in seeds]
    for case in range(n_cases):
        which = int(rng.integers(0, len(seeds)))
        kind = MUTATIONS[case % len(MUTATIONS)]
        corrupted = mutate(originals[which], kind, rng)
        if case < first_case:
            continue
        path = folder / seeds[which].name
        path.write_bytes(corrupted)
        if on_case is not None:
            on_case(case, report)
        report.cases += 1
        try:
            if guard is None:
                reader(path)
            else:
                with guard():
                    reader(path)
            report.reads += 1
        except DataError:
            report.data_errors += 1
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:  # the contract is broken (or the guard's hang): record it
            report.crashes.append(
                f"{seeds[which].name} case {case} ({kind}): {type(exc).__name__}: {exc}"[:300]
            )
    return report
