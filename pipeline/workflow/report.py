"""``RESULTS/report.html``: one self-contained page a technician opens after a run.

The page is built from a results folder (``groundrun run`` writes one) and holds, in
this order:

1. the run: date, versions, the settings' digest and every setting that differs from
   the defaults, the trials folder, and the counts of trials found, processed,
   accepted, rejected and failed;
2. the problems first: failed trials with their one-line errors, rejected trials with
   each of the paper's four criteria (value and threshold), and every warning,
   the template's self-consistency diagnostics beyond threshold among them;
3. a sortable table of the trials: parameters (with their intervals where the tables
   hold ``<column>_ci_low`` / ``<column>_ci_high``), status, a link to each trial;
4. per trial: its check figure, its steps, its warnings, and its input files with
   their SHA-256 (from the manifest);
5. Table 1 and Table 2 with the mixed models and their notes (``stats/*.md``);
6. the batch figures: the overlay (Fig. 4B), the normalized GRF (Fig. 2A) and any
   other figure of ``figures/`` among the run's outputs (map figures).

It is one file that opens from a USB stick: images are embedded (base64 ``data:``
URLs), the styles and the small script (table sorting, loading images as they are
scrolled to) are inline, and a Content-Security-Policy forbids every request, so
nothing is ever fetched. Images are held in ``data-src`` and given to the browser
only near the viewport (an ``IntersectionObserver``): Chromium's own
``loading="lazy"`` defers ``data:`` images only in part (measured with Chromium 156:
of 58 such images below the fold, 30 were decoded at load), and 500 decoded check
figures take gigabytes. The per-trial figures are re-encoded as 64-colour palette PNGs
(:func:`compact_figure`; about 63 KB instead of 230 KB, lines, text and shaded bands
unchanged to the eye), so that 500 trials stay under ~50 MB; the batch figures are
embedded as written.

:func:`read_results` does the reading (and the re-encoding), :func:`build_report` is a
pure function of what was read, and :func:`write_report` writes the page atomically.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

import pandas as pd

from pipeline import __version__
from pipeline.errors import DataError, UsageError
from pipeline.fileio import read_json_object, write_text_atomic
from pipeline.method import criteria as criteria_stage
from pipeline.schemas import validate_instance
from pipeline.settings import default_settings
from pipeline.workflow.outputs import read_output_table, safe_name
from pipeline.workflow.rerun import check_run_finished

#: The marker of a page this module wrote (a file without it is never replaced).
GENERATOR = "groundrun report"

#: The per-trial check figures' embedding: at most this wide (px), this many colours.
FIGURE_MAX_WIDTH_PX = 1400
FIGURE_COLOURS = 64
#: A colour covering at least this fraction of a figure (a shaded band, a face colour)
#: must be kept within this many grey levels by the palette, or the figure is embedded
#: as it was written.
FLAT_COLOUR_FRACTION = 0.005
FLAT_COLOUR_TOLERANCE = 8

# (column, header, what it is) of the trials table; intervals from <column>_ci_low/_ci_high
TRIAL_TABLE_COLUMNS = [
    ("k_hat_mean", "k̂", "dimensionless stiffness, mean of the two stances"),
    ("psi_mean", "ψ", "leg compression, mean of the two stances"),
    ("gr_mean", "GR", "grounded-running speed, mean of the two stances"),
    ("alpha0_deg", "α0 (°)", "angle of attack at the second touch-down"),
    ("phi0_deg", "φ0 (°)", "aperture angle between the virtual legs"),
    ("phi_leg0_deg", "φleg0 (°)", "aperture angle between the legs"),
    ("speed_m_s", "speed (m/s)", "mean horizontal CoM speed of the stances"),
]

# (column, header, scale, unit) of a trial's steps table
STEP_TABLE_COLUMNS = [
    ("step", "step", 1.0, ""),
    ("plate", "plate", 1.0, ""),
    ("leg", "leg", 1.0, ""),
    ("touchdown_s", "TD (s)", 1.0, ""),
    ("takeoff_s", "TO (s)", 1.0, ""),
    ("contact_time_s", "contact (ms)", 1e3, ""),
    ("l0_m", "l0 (mm)", 1e3, ""),
    ("delta_l_m", "Δl (mm)", 1e3, ""),
    ("k_n_per_m", "k (N/m)", 1.0, ""),
    ("k_hat", "k̂", 1.0, ""),
    ("psi", "ψ", 1.0, ""),
    ("gr", "GR", 1.0, ""),
    ("speed_m_s", "speed (m/s)", 1.0, ""),
    ("status", "status", 1.0, ""),
    ("touchdown_check_ok", "TD check", 1.0, ""),
]

# The paper's four criteria: (name, value column, threshold column, unit) in trials.csv
CRITERIA_COLUMNS = [
    ("cop_outside_plate", "cop_outside_m", "cop_margin_m", "m"),
    ("speed_difference", "speed_difference", "max_speed_difference", ""),
    ("aerial_phase", "aerial_s", "max_aerial_s", "s"),
    ("phase_shift", "phase_shift_deg", "max_phase_shift_deg", "deg"),
]

# Batch figures by file name: title, what it shows; others follow under their names
KNOWN_FIGURES = {
    "overlay.png": (
        "The birds on the periodic-solution map (Fig. 4B)",
        "each accepted trial's (k̂, φ0) on the map of periodic BSLIP solutions",
    ),
    "grf_normalized.png": (
        "Ground reaction forces over stance (Fig. 2A)",
        "vertical and fore–aft GRF normalized to stance duration, mean ± s.d. over every stance",
    ),
}


@dataclass(frozen=True)
class EmbeddedImage:
    """An image as embedded in the page: PNG bytes and its size in pixels."""

    data: bytes
    width: int
    height: int
    mime: str = "image/png"

    def data_url(self) -> str:
        """The image as a ``data:`` URL."""
        return f"data:{self.mime};base64,{base64.b64encode(self.data).decode('ascii')}"


@dataclass(frozen=True)
class Figure:
    """A figure of the results folder: where it is, and its image or why there is none."""

    path: str  # relative to the results folder
    image: EmbeddedImage | None
    problem: str = ""


@dataclass
class ResultsFolder:
    """What the report is built from, read from a results folder by :func:`read_results`.

    Attributes
    ----------
    root : Path
    manifest : dict
        ``manifest.json`` (schema-checked).
    steps, trials, failed : DataFrame
        The batch tables (schema-checked).
    trial_dirs : dict of str to str
        Trial id → its folder as the run recorded it (``provenance/<id>.json``).
    trial_figures : dict of str to Figure
        Trial id → its check figure (``figures/trials/<id>.png``), re-encoded.
    batch_figures : list of Figure
        The other figures of ``figures/`` that the manifest lists among the run's
        outputs (every one, for a manifest without outputs), as written.
    statistics : list of (str, str)
        ``stats/*.md`` as (file name, Markdown text), in name order.
    """

    root: Path
    manifest: dict[str, Any]
    steps: pd.DataFrame
    trials: pd.DataFrame
    failed: pd.DataFrame
    trial_dirs: dict[str, str] = field(default_factory=dict)
    trial_figures: dict[str, Figure] = field(default_factory=dict)
    batch_figures: list[Figure] = field(default_factory=list)
    statistics: list[tuple[str, str]] = field(default_factory=list)


# ----------------------------------------------------------------------------- reading


def compact_figure(
    png: bytes, *, max_width_px: int = FIGURE_MAX_WIDTH_PX, colours: int = FIGURE_COLOURS
) -> EmbeddedImage:
    """A figure re-encoded small enough for a page of hundreds: a palette PNG.

    Matplotlib's line figures hold a few colours and their anti-aliased blends, so
    ``colours`` colours (fast octree quantization, no dithering) keep lines and text
    as they were to the eye at about a quarter of the bytes. The octree's colours are
    its buckets' means, and a bucket may join two flat colours (a light grey band
    with the white around it, at 32 colours): every colour covering at least
    :data:`FLAT_COLOUR_FRACTION` of the figure must lie within
    :data:`FLAT_COLOUR_TOLERANCE` grey levels of a palette colour, the most frequent
    one exactly, or the figure is kept as it was written. Wider figures are first
    scaled down to ``max_width_px``. The original is also kept when it is smaller.

    Parameters
    ----------
    png : bytes
        The image file's bytes (any format Pillow reads).
    max_width_px : int
    colours : int
        Palette size (2-256).

    Returns
    -------
    EmbeddedImage

    Raises
    ------
    ValueError
        When the bytes are not a readable image.

    Examples
    --------
    >>> from PIL import Image
    >>> buffer = io.BytesIO()
    >>> Image.new("RGB", (3000, 200), "white").save(buffer, "PNG")
    >>> image = compact_figure(buffer.getvalue())
    >>> image.width, image.height, image.data[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
    (1400, 93, True)
    """
    # Pillow (with matplotlib) loads only when figures are embedded
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(png)) as opened:
            image = opened.convert("RGB")
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ValueError(f"not a readable image ({exc})") from None
    resized = image.width > max_width_px
    if resized:
        height = max(1, round(image.height * max_width_px / image.width))
        image = image.resize((max_width_px, height), Image.Resampling.LANCZOS)
    palette = image.quantize(
        colors=colours, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE
    )
    _exact_background(palette, image)
    is_png = png[:8] == b"\x89PNG\r\n\x1a\n"
    if not resized and is_png and not _keeps_flat_colours(palette, image):
        return EmbeddedImage(png, image.width, image.height)
    buffer = io.BytesIO()
    palette.save(buffer, "PNG", compress_level=6)
    data = buffer.getvalue()
    if not resized and is_png and len(data) >= len(png):
        data = png
    return EmbeddedImage(data, image.width, image.height)


def _keeps_flat_colours(palette, original) -> bool:
    import numpy as np
    from PIL import Image

    # every 4th pixel of every 4th row (nearest, so no blend is made): a flat colour
    # covers the same fraction of the sample, and counting takes a sixteenth of the time
    sample = original.resize(
        (max(1, original.width // 4), max(1, original.height // 4)), Image.Resampling.NEAREST
    )
    counts = sample.getcolors(sample.width * sample.height)
    least = FLAT_COLOUR_FRACTION * sample.width * sample.height
    flat = np.array([colour for count, colour in counts if count >= least], dtype=float)
    if not len(flat):
        return True
    table = palette.getpalette()
    used = [index for _, index in palette.getcolors(256)]
    entries = np.array([table[3 * i : 3 * i + 3] for i in used], dtype=float)
    nearest = np.abs(flat[:, None, :] - entries[None, :, :]).max(axis=2).min(axis=1)
    return bool(np.all(nearest <= FLAT_COLOUR_TOLERANCE))


def _exact_background(palette, original) -> None:
    # The octree's colours are its buckets' means: the white background comes out a
    # grey level or two darker. Give the most frequent entry its original colour back.
    counts = palette.histogram()
    background = max(range(len(counts)), key=counts.__getitem__)
    width, height = palette.size
    corners = [(0, 0), (width - 1, 0), (0, height - 1), (width - 1, height - 1)]
    where = next((xy for xy in corners if palette.getpixel(xy) == background), None)
    if where is None:  # not a figure's margin at the corners: look for one
        import numpy as np

        flat = int(np.argmax(np.asarray(palette).ravel() == background))
        where = (flat % width, flat // width)
    colours = palette.getpalette()
    colours[3 * background : 3 * background + 3] = original.getpixel(where)
    palette.putpalette(colours)


def embed_as_written(png: bytes) -> EmbeddedImage:
    """A PNG embedded unchanged (the batch figures: few, and their colour maps matter)."""
    # Pillow (with matplotlib) loads only when figures are embedded
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(png)) as opened:
            width, height, kind = opened.width, opened.height, opened.format
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ValueError(f"not a readable image ({exc})") from None
    mime = {"PNG": "image/png", "JPEG": "image/jpeg", "WEBP": "image/webp"}.get(kind)
    if mime is None:
        raise ValueError(f"a {kind} image; the report embeds PNG, JPEG or WebP")
    return EmbeddedImage(png, width, height, mime)


def _read_figure(root: Path, relative: str, encode) -> Figure:
    try:
        return Figure(relative, encode((root / relative).read_bytes()))
    except (OSError, ValueError) as exc:
        return Figure(relative, None, str(exc))


def read_manifest(root: str | os.PathLike) -> dict[str, Any]:
    """``RESULTS/manifest.json``, checked against its schema.

    Raises
    ------
    DataError
        Naming the file (and the key) when it is missing, not JSON, or not a manifest.
    """
    path = Path(root) / "manifest.json"
    if not path.is_file():
        raise DataError(
            path,
            "not found: not a results folder written by `groundrun run` "
            "(`groundrun run TRIALS/ --out RESULTS/` writes one)",
        )
    check_run_finished(root)  # a killed run's folder is not taken for a finished one
    manifest = read_json_object(path, "the run's manifest")
    validate_instance(manifest, "manifest.schema.json", source=str(path))
    return manifest


def read_results(
    root: str | os.PathLike, *, workers: int | None = None, manifest: dict | None = None
) -> ResultsFolder:
    """Read what the report shows from a results folder (the I/O edge of this module).

    Parameters
    ----------
    root : path-like
        A results folder written by ``groundrun run``.
    workers : int, optional
        Threads re-encoding the check figures (default: the machine's cores).
    manifest : dict, optional
        The manifest, when the caller has just written it (else read and checked).

    Returns
    -------
    ResultsFolder

    Raises
    ------
    DataError
        For a folder that is not a results folder (no or a broken ``manifest.json``,
        ``trials.csv``, ``steps.csv`` or ``failed.csv``), naming the file and the key,
        line or column. A missing or unreadable figure is not an error: the page says so.
    """
    root = Path(root)
    if not root.exists():
        raise DataError(root, "not found (give the results folder of `groundrun run`)")
    if not root.is_dir():
        raise DataError(
            root, "is a file, not a results folder (give the folder of `groundrun run`)"
        )
    # a manifest given: the run itself, whose manifest on disk says it is still running
    finished_run = manifest is None
    manifest = read_manifest(root) if manifest is None else manifest
    tables = {
        name: read_output_table(root / f"{name}.csv", finished_run=finished_run)
        for name in ("steps", "trials", "failed")
    }
    trials = tables["trials"]
    trial_ids = [str(t) for t in trials["trial_id"]] if "trial_id" in trials else []
    trial_dirs = {}
    for trial_id in trial_ids:
        path = root / "provenance" / f"{safe_name(trial_id)}.json"
        if not path.is_file():
            continue  # its input files are then matched by the trial id alone
        # groundrun's own record: one that cannot be read is a folder not written whole
        trial_dir = read_json_object(path, "the trial's provenance").get("trial_dir")
        if not isinstance(trial_dir, str):
            raise DataError(path, "has no trial folder (a string)", where="key 'trial_dir'")
        trial_dirs[trial_id] = trial_dir
    relative = {t: f"figures/trials/{safe_name(t)}.png" for t in trial_ids}
    present = {t: r for t, r in relative.items() if (root / r).is_file()}
    with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
        # Pillow releases the GIL while it decodes, quantizes and encodes
        encoded = pool.map(lambda r: _read_figure(root, r, compact_figure), present.values())
        trial_figures = dict(zip(present, encoded))
    # only the run's own figures: a figure an earlier run left is not this run's
    listed = set(manifest.get("outputs") or [])
    batch_figures = [
        _read_figure(root, relative, embed_as_written)
        for relative in (
            p.relative_to(root).as_posix() for p in _batch_figure_paths(root / "figures")
        )
        if not listed or relative in listed
    ]
    statistics = [
        (path.name, path.read_text(encoding="utf-8"))
        for path in sorted((root / "stats").glob("*.md"))
    ]
    return ResultsFolder(
        root=root,
        manifest=manifest,
        steps=tables["steps"],
        trials=trials,
        failed=tables["failed"],
        trial_dirs=trial_dirs,
        trial_figures=trial_figures,
        batch_figures=batch_figures,
        statistics=statistics,
    )


def _batch_figure_paths(folder: Path) -> list[Path]:
    # the known figures first (overlay, Fig. 2A), then any other (map figures) by name
    paths = [p for p in folder.rglob("*.png") if p.relative_to(folder).parts[0] != "trials"]
    order = list(KNOWN_FIGURES)
    return sorted(
        paths,
        key=lambda p: (order.index(p.name) if p.name in order else len(order), p.as_posix()),
    )


# ------------------------------------------------------------------------ the contents


def settings_differences(
    used: Mapping[str, Any], defaults: Mapping[str, Any]
) -> list[tuple[str, Any, Any]]:
    """Every setting whose value differs from the default: ``(section.key, used, default)``.

    A key the defaults do not have (a results folder of another version) is listed
    with the default ``None``.

    Examples
    --------
    >>> settings_differences({"filter": {"order": 2, "cutoff": 30}}, {"filter": {"order": 4, "cutoff": 30}})
    [('filter.order', 2, 4)]
    """
    differences = []
    for section, values in used.items():
        base = defaults.get(section, {})
        if not isinstance(values, Mapping):
            if values != base:
                differences.append((section, values, base or None))
            continue
        for key, value in values.items():
            if key not in base or base[key] != value:
                differences.append((f"{section}.{key}", value, base.get(key)))
    return differences


def split_messages(text: Any) -> list[str]:
    """A ``; ``-joined cell of ``trials.csv`` (``warnings``, ``reject_reasons``) as its messages.

    Examples
    --------
    >>> split_messages("plate 1: flat; plate 2: short")
    ['plate 1: flat', 'plate 2: short']
    >>> split_messages(float("nan"))
    []
    """
    if not isinstance(text, str):
        return []
    return [part.strip() for part in text.split("; ") if part.strip()]


def trial_criteria(row: Mapping[str, Any]) -> list[criteria_stage.Criterion]:
    """The paper's four criteria of one row of ``trials.csv``, with value and threshold.

    Criteria whose columns the row lacks are left out.
    """
    found = []
    for name, value_column, threshold_column, unit in CRITERIA_COLUMNS:
        if value_column in row and threshold_column in row:
            found.append(
                criteria_stage.Criterion(
                    name, _float(row[value_column]), _float(row[threshold_column]), unit
                )
            )
    return found


@dataclass(frozen=True)
class Counts:
    """The run's counts: trial folders found, processed, accepted, rejected, failed."""

    found: int
    processed: int
    accepted: int
    rejected: int
    failed: int


def run_counts(results: ResultsFolder) -> Counts:
    """The counts of the run section, from the tables (found: the manifest, or the tables)."""
    processed = len(results.trials)
    accepted = int(results.trials["accepted"].astype(bool).sum()) if processed else 0
    failed = len(results.failed)
    found = int(results.manifest.get("n_trials", processed + failed))
    return Counts(found, processed, accepted, processed - accepted, failed)


def inputs_by_trial_folder(inputs: Sequence[Mapping[str, Any]]) -> dict[PurePath, list[dict]]:
    """The manifest's input files grouped by their trial folder (relative to the trials folder).

    A trial folder is a folder of the inputs holding a ``trial.json``; each file goes to
    the deepest one above it. Files in no trial folder (a lab's ``lab.json``) are
    grouped under ``None``.
    """
    paths = [PurePath(str(entry["path"])) for entry in inputs]
    folders = {p.parent for p in paths if p.name == "trial.json"}
    groups: dict[PurePath | None, list[dict]] = {}
    for entry, path in zip(inputs, paths):
        owner = None
        for parent in [path.parent, *path.parent.parents]:
            if parent in folders:
                owner = parent
                break
        groups.setdefault(owner, []).append(dict(entry))
    return groups


def match_trial_folder(trial_dir: str, folders: Iterable[PurePath | None]) -> PurePath | None:
    """The relative trial folder that ``trial_dir`` (as the run recorded it) ends with.

    The run records trial folders as absolute or as given on the command line, and
    the inputs relative to the trials folder, so they are matched by their last parts
    (the longest match wins; ``.`` is a run on one trial folder).

    Examples
    --------
    >>> str(match_trial_folder("/data/trials/T1", [PurePath("T1"), PurePath("T10")]))
    'T1'
    """
    parts = PurePath(trial_dir).parts
    best, best_length = None, -1
    for folder in folders:
        if folder is None:
            continue
        tail = folder.parts if str(folder) != "." else ()
        if len(tail) > best_length and tuple(parts[len(parts) - len(tail) :]) == tail:
            best, best_length = folder, len(tail)
    return best


@dataclass(frozen=True)
class TrialEntry:
    """One trial of the page: processed (``row``) or failed (``error``)."""

    trial_id: str
    anchor: str
    status: str  # "accepted", "rejected" or "failed"
    animal_id: str
    row: Mapping[str, Any] | None
    error: str
    trial_dir: str
    warnings: list[str]
    diagnostics: list[str]
    criteria: list[criteria_stage.Criterion]
    reject_reasons: list[str]


def trial_entries(results: ResultsFolder) -> list[TrialEntry]:
    """Every trial of the run, processed ones in table order then the failed ones."""
    entries = []
    anchors: set[str] = set()

    def anchor_for(trial_id: str) -> str:
        base = f"trial-{safe_name(trial_id) or 'unnamed'}"
        anchor, n = base, 1
        while anchor in anchors:
            n += 1
            anchor = f"{base}-{n}"
        anchors.add(anchor)
        return anchor

    for row in results.trials.to_dict("records"):
        trial_id = str(row.get("trial_id", ""))
        accepted = bool(row.get("accepted"))
        entries.append(
            TrialEntry(
                trial_id=trial_id,
                anchor=anchor_for(trial_id),
                status="accepted" if accepted else "rejected",
                animal_id=_text(row.get("animal_id")),
                row=row,
                error="",
                trial_dir=results.trial_dirs.get(trial_id, ""),
                warnings=split_messages(row.get("warnings")),
                diagnostics=split_messages(row.get("diagnostic_warnings")),
                criteria=trial_criteria(row),
                reject_reasons=split_messages(row.get("reject_reasons")),
            )
        )
    for row in results.failed.to_dict("records"):
        trial_dir = _text(row.get("trial_dir"))
        trial_id = _text(row.get("trial_id")) or PurePath(trial_dir).name
        entries.append(
            TrialEntry(
                trial_id=trial_id,
                anchor=anchor_for(trial_id),
                status="failed",
                animal_id="",
                row=None,
                error=_text(row.get("error")),
                trial_dir=trial_dir,
                warnings=[],
                diagnostics=[],
                criteria=[],
                reject_reasons=[],
            )
        )
    return entries


# ---------------------------------------------------------------------------- the page


def build_report(results: ResultsFolder, *, defaults: Mapping[str, Any] | None = None) -> str:
    """The report page's HTML (see the module docstring for its sections).

    Parameters
    ----------
    results : ResultsFolder
        From :func:`read_results`.
    defaults : mapping, optional
        The default settings the run's are compared with (default: this version's).

    Returns
    -------
    str
        One self-contained HTML document.
    """
    defaults = default_settings().as_dict() if defaults is None else defaults
    entries = trial_entries(results)
    counts = run_counts(results)
    manifest = results.manifest
    title = f"groundrun report: {manifest.get('trials_root', results.root)}"
    body = [
        _run_section(results, counts, defaults),
        _problems_section(entries),
        _trials_table_section(entries, results),
        _per_trial_section(entries, results),
        _statistics_section(results),
        _figures_section(results),
    ]
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        # nothing is ever fetched: images are data: URLs, styles and script inline
        '<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; '
        "img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'\">\n"
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f'<meta name="generator" content="{GENERATOR} {_e(__version__)}">\n'
        '<link rel="icon" href="data:,">\n'
        f"<title>{_e(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
        f"<header><h1>{_e(title)}</h1></header>\n{_navigation()}\n<main>\n"
        + "\n".join(body)
        + f"\n</main>\n<script>{_SCRIPT}</script>\n</body>\n</html>\n"
    )


def write_report(
    results_dir: str | os.PathLike,
    destination: str | os.PathLike | None = None,
    *,
    manifest: dict | None = None,
    workers: int | None = None,
) -> Path:
    """Read a results folder and write its report page atomically.

    Parameters
    ----------
    results_dir : path-like
        A results folder written by ``groundrun run``.
    destination : path-like, optional
        Default ``results_dir/report.html``.
    manifest : dict, optional
        The run's manifest when the caller has it (``groundrun run``).
    workers : int, optional
        Threads re-encoding the check figures.

    Returns
    -------
    Path
        The page written.
    """
    results = read_results(results_dir, workers=workers, manifest=manifest)
    destination = Path(results_dir) / "report.html" if destination is None else Path(destination)
    return write_text_atomic(destination, build_report(results))


def is_report(path: str | os.PathLike) -> bool:
    """True when ``path`` is a page written by this module (its generator marker)."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(2048)
    except OSError:
        return False
    return f'<meta name="generator" content="{GENERATOR} '.encode() in head


def check_report_destination(destination: str | os.PathLike, *, overwrite: bool = False) -> None:
    """Refuse to replace a file that is not a groundrun report (unless ``overwrite``).

    Raises
    ------
    UsageError
    """
    path = Path(destination)
    if path.is_file() and not overwrite and not is_report(path):
        raise UsageError(
            f"--out {destination}: is not a report groundrun wrote; choose another file, "
            "or --force to replace it"
        )


# --------------------------------------------------------------------------- sections


def _navigation() -> str:
    links = [
        ("run", "The run"),
        ("problems", "Problems"),
        ("trials", "Trials"),
        ("each-trial", "Each trial"),
        ("statistics", "Tables 1 and 2"),
        ("figures", "Figures"),
    ]
    items = "".join(f'<li><a href="#{a}">{_e(t)}</a></li>' for a, t in links)
    return f'<nav aria-label="sections"><ul>{items}</ul></nav>'


def _run_section(results: ResultsFolder, counts: Counts, defaults: Mapping[str, Any]) -> str:
    m = results.manifest
    options = m.get("options") or {}
    rows = [
        ("date", f"{m.get('started_utc', '')} to {m.get('finished_utc', '')} (UTC)"),
        ("trials folder", m.get("trials_root", "")),
        ("results folder", str(results.root)),
        ("groundrun", m.get("groundrun_version", "")),
        ("Python", m.get("python", "")),
        ("platform", m.get("platform", "")),
        ("settings", f"{m.get('settings_source', '')}, digest {m.get('settings_digest', '')}"),
    ]
    if __version__ != m.get("groundrun_version"):
        rows.append(("report written by", f"groundrun {__version__}"))
    run_options = [f"{k} = {v}" for k, v in options.items() if v not in (None, False, "")]
    rows.append(("options", ", ".join(run_options) or "none"))
    facts = "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in rows)
    count_items = [
        ("found", counts.found, "trial folders"),
        ("processed", counts.processed, ""),
        ("accepted", counts.accepted, ""),
        ("rejected", counts.rejected, "by the paper's criteria"),
        ("failed", counts.failed, "could not be processed"),
    ]
    count_html = "".join(
        f'<div class="count count-{name}"><span class="n" id="count-{name}" data-count="{name}">{n}</span>'
        f"<span>{_e(name)}</span>{f'<small>{_e(note)}</small>' if note else ''}</div>"
        for name, n, note in count_items
    )
    differences = settings_differences(m.get("settings") or {}, defaults)
    if differences:
        settings_html = _table(
            ["setting", "value used", "default"],
            [[_e(k), _e(_json(v)), _e(_json(d))] for k, v, d in differences],
            css="settings",
        )
        settings_html = (
            f"<h3>Settings that differ from the defaults ({len(differences)})</h3>{settings_html}"
        )
    else:
        settings_html = '<p class="ok">Every setting has its default value.</p>'
    return (
        '<section id="run"><h2>The run</h2>'
        f'<div class="counts">{count_html}</div><dl class="facts">{facts}</dl>'
        f"{settings_html}</section>"
    )


def _problems_section(entries: list[TrialEntry]) -> str:
    failed = [e for e in entries if e.status == "failed"]
    rejected = [e for e in entries if e.status == "rejected"]
    warned = [e for e in entries if e.warnings or e.diagnostics]
    parts = ['<section id="problems"><h2>Problems</h2>']
    if not (failed or rejected or warned):
        parts.append(
            '<p class="ok">None: every trial was processed and accepted, without warnings.</p>'
        )
    if failed:
        items = "".join(
            f'<li><a href="#{e.anchor}">{_e(e.trial_id)}</a> '
            f'<span class="path">{_e(e.trial_dir)}</span>'
            f'<div class="error">{_e(e.error)}</div></li>'
            for e in failed
        )
        parts.append(
            f'<h3 id="problems-failed">Failed trials ({len(failed)})</h3>'
            f'<ul class="problems failed">{items}</ul>'
        )
    if rejected:
        items = "".join(
            f'<li><a href="#{e.anchor}">{_e(e.trial_id)}</a> '
            f"{_criteria_table(e.criteria, e.reject_reasons)}</li>"
            for e in rejected
        )
        parts.append(
            f'<h3 id="problems-rejected">Rejected trials ({len(rejected)})</h3>'
            f'<ul class="problems rejected">{items}</ul>'
        )
    if warned:
        items = "".join(
            f'<li><a href="#{e.anchor}">{_e(e.trial_id)}</a>{_warning_list(e)}</li>' for e in warned
        )
        n = sum(len(e.warnings) + len(e.diagnostics) for e in warned)
        parts.append(
            f'<h3 id="problems-warnings">Warnings ({n}, in {len(warned)} trials)</h3>'
            f'<ul class="problems warnings">{items}</ul>'
        )
    parts.append("</section>")
    return "".join(parts)


def _criteria_table(criteria: list[criteria_stage.Criterion], reasons: list[str]) -> str:
    if not criteria:  # a table without the criteria's columns: the reasons as written
        return "<ul>" + "".join(f"<li>{_e(r)}</li>" for r in reasons) + "</ul>"
    rows = [
        [
            _e(c.name),
            _e(f"{_number(c.value)} {c.unit}".strip()),
            _e(f"≤ {_number(c.threshold)} {c.unit}".strip()),
            '<span class="pass">passed</span>' if c.passed else '<span class="fail">failed</span>',
        ]
        for c in criteria
    ]
    return _table(["criterion", "value", "threshold", ""], rows, css="criteria")


def _warning_list(entry: TrialEntry) -> str:
    items = [f"<li>{_e(w)}</li>" for w in entry.warnings]
    items += [
        f'<li class="diagnostic"><span class="tag">template self-consistency</span> {_e(w)}</li>'
        for w in entry.diagnostics
    ]
    return f"<ul>{''.join(items)}</ul>"


def _trials_table_section(entries: list[TrialEntry], results: ResultsFolder) -> str:
    columns = [c for c in TRIAL_TABLE_COLUMNS if c[0] in results.trials.columns]
    headers = ["trial", "animal", "status", *(h for _, h, _ in columns), "warnings"]
    titles = ["", "", "", *(t for _, _, t in columns), "warnings and diagnostics beyond threshold"]
    head = "".join(
        f'<th scope="col" title="{_e(t)}"><button type="button">{_e(h)}</button></th>'
        for h, t in zip(headers, titles)
    )
    body = []
    for e in entries:
        cells = [
            f'<td data-sort="{_e(e.trial_id)}"><a href="#{e.anchor}">{_e(e.trial_id)}</a></td>',
            f'<td data-sort="{_e(e.animal_id)}">{_e(e.animal_id)}</td>',
            f'<td data-sort="{_e(e.status)}"><span class="status {e.status}">{e.status}</span></td>',
        ]
        for column, _, _ in columns:
            value = _float(e.row.get(column)) if e.row is not None else math.nan
            interval = _interval(e.row, column) if e.row is not None else ""
            sort = "" if math.isnan(value) else repr(value)
            cells.append(f'<td class="num" data-sort="{sort}">{_e(_number(value))}{interval}</td>')
        n = len(e.warnings) + len(e.diagnostics)
        cells.append(f'<td class="num" data-sort="{n}">{n or ""}</td>')
        body.append(f'<tr data-trial="{_e(e.trial_id)}">{"".join(cells)}</tr>')
    return (
        '<section id="trials"><h2>Trials</h2>'
        '<p class="hint">Click a column header to sort; click again to reverse.'
        " Intervals, where the run computed them, follow each value in brackets.</p>"
        '<p><input type="search" id="trials-filter" aria-label="filter the trials" '
        'placeholder="show only the rows holding… (e.g. rejected, SQ2)" size="45"></p>'
        '<div class="scroll"><table class="sortable" id="trials-table">'
        f"<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table></div></section>"
    )


def _per_trial_section(entries: list[TrialEntry], results: ResultsFolder) -> str:
    # one pass over the steps (a DataFrame per trial costs more than the rest of the page)
    steps_by_trial: dict[str, list[dict]] = {}
    if "trial_id" in results.steps:
        for step in results.steps.to_dict("records"):
            steps_by_trial.setdefault(str(step["trial_id"]), []).append(step)
    step_columns = [c for c in STEP_TABLE_COLUMNS if c[0] in results.steps.columns]
    inputs = inputs_by_trial_folder(results.manifest.get("inputs") or [])
    # each lab description with the trial folders (relative, as the inputs') that used it
    labs = [
        (lab, {match_trial_folder(str(d), inputs) for d in lab.get("trial_dirs") or []})
        for lab in results.manifest.get("labs") or []
    ]
    options = results.manifest.get("options") or {}
    articles = [
        _trial_article(
            e, results, steps_by_trial.get(e.trial_id, []), step_columns, inputs, labs, options
        )
        for e in entries
    ]
    return (
        '<section id="each-trial"><h2>Each trial</h2>'
        + ("".join(articles) or "<p>No trials.</p>")
        + "</section>"
    )


def _trial_article(
    entry: TrialEntry,
    results: ResultsFolder,
    steps: list[dict],
    step_columns: list[tuple],
    inputs: dict[PurePath | None, list[dict]],
    labs: list[tuple[dict, set]],
    options: Mapping[str, Any],
) -> str:
    parts = [
        f'<article class="trial {entry.status}" id="{entry.anchor}">'
        f'<h3>{_e(entry.trial_id)} <span class="status {entry.status}">{entry.status}</span>'
        f"{f' <small>animal {_e(entry.animal_id)}</small>' if entry.animal_id else ''}</h3>"
    ]
    if entry.trial_dir:
        parts.append(f'<p class="path">{_e(entry.trial_dir)}</p>')
    if entry.status == "failed":
        parts.append(f'<p class="error">{_e(entry.error)}</p>')
    if entry.status == "rejected":
        parts.append(f"<h4>Criteria</h4>{_criteria_table(entry.criteria, entry.reject_reasons)}")
    if entry.warnings or entry.diagnostics:
        parts.append(f"<h4>Warnings</h4>{_warning_list(entry)}")
    if entry.status != "failed":
        figure = results.trial_figures.get(entry.trial_id)
        parts.append(_trial_figure(entry, figure, options))
    if steps:
        parts.append(f"<h4>Steps</h4>{_steps_table(steps, step_columns)}")
    folder = match_trial_folder(entry.trial_dir, inputs) if entry.trial_dir else None
    if folder is None:
        folder = match_trial_folder(entry.trial_id, inputs)
    files = list(inputs.get(folder, [])) if folder is not None else []
    used_labs = [lab for lab, users in labs if folder is not None and folder in users]
    parts.append(_input_files(files, folder, used_labs))
    parts.append('<p class="top"><a href="#trials">back to the trials table</a></p></article>')
    return "".join(parts)


def _trial_figure(entry: TrialEntry, figure: Figure | None, options: Mapping[str, Any]) -> str:
    if figure is None:
        why = (
            "the run was made with --no-check-figures"
            if options.get("check_figures") is False
            else f"figures/trials/{safe_name(entry.trial_id)}.png not found"
        )
        return f'<p class="missing">No check figure: {_e(why)}.</p>'
    if figure.image is None:
        return f'<p class="missing">Check figure {_e(figure.path)} could not be read: {_e(figure.problem)}.</p>'
    return _image(figure, f"check figure of trial {entry.trial_id}")


def _image(figure: Figure, alt: str) -> str:
    image = figure.image
    return (
        f'<figure><img class="lazy" alt="{_e(alt)}" width="{image.width}" height="{image.height}" '
        f'decoding="async" data-src="{image.data_url()}">'
        f"<figcaption>{_e(figure.path)}</figcaption></figure>"
    )


def _steps_table(steps: list[dict], columns: list[tuple]) -> str:
    rows = []
    for step in steps:
        cells = []
        for column, _, scale, _ in columns:
            value = step.get(column)
            if isinstance(value, bool | str) or column in ("step", "plate"):
                cells.append(_e(_text(value)))
            else:
                number = _float(value) * scale
                cells.append(_e(_number(number)) + _interval(step, column, scale=scale))
        rows.append(cells)
    return _table([h for _, h, _, _ in columns], rows, css="steps")


def _input_files(files: list[dict], folder: PurePath | None, labs: list[dict]) -> str:
    if not files and not labs:
        return '<p class="missing">Input files: none recorded in the manifest for this trial.</p>'
    rows = [
        [
            _e(str(PurePath(f["path"]).relative_to(folder)) if folder is not None else f["path"]),
            _e(str(f.get("bytes", ""))),
            f"<code>{_e(f.get('sha256', ''))}</code>",
        ]
        for f in files
    ]
    rows += [[_e(lab["path"]) + " (lab)", "", f"<code>{_e(lab['sha256'])}</code>"] for lab in labs]
    where = f" in {folder}" if folder is not None and str(folder) != "." else ""
    return (
        f"<details><summary>Input files ({len(rows)}){_e(where)}, SHA-256</summary>"
        f"{_table(['file', 'bytes', 'SHA-256'], rows, css='inputs')}</details>"
    )


def _statistics_section(results: ResultsFolder) -> str:
    if not results.statistics:
        return (
            '<section id="statistics"><h2>Tables 1 and 2</h2>'
            '<p class="missing">No statistics in stats/ (no trial was processed).</p></section>'
        )
    blocks = "".join(
        f'<div class="stats" data-file="{_e(name)}">{markdown_to_html(text)}'
        f'<p class="source">stats/{_e(name)}</p></div>'
        for name, text in results.statistics
    )
    return f'<section id="statistics"><h2>Tables 1 and 2</h2>{blocks}</section>'


def _figures_section(results: ResultsFolder) -> str:
    options = results.manifest.get("options") or {}
    parts = ['<section id="figures"><h2>Figures</h2>']
    if options.get("map"):
        parts.append(f"<p>The overlay's background is the saved map {_e(options['map'])}.</p>")
    for figure in results.batch_figures:
        name = PurePath(figure.path).name
        title, what = KNOWN_FIGURES.get(name, (name, ""))
        parts.append(f"<h3>{_e(title)}</h3>")
        if what:
            parts.append(f"<p>{_e(what)}.</p>")
        if figure.image is None:
            parts.append(
                f'<p class="missing">{_e(figure.path)} could not be read: {_e(figure.problem)}.</p>'
            )
        else:
            parts.append(_image(figure, title))
    if not results.batch_figures:
        parts.append('<p class="missing">No figures in figures/.</p>')
    parts.append("</section>")
    return "".join(parts)


# ----------------------------------------------------------------------------- helpers


def markdown_to_html(text: str) -> str:
    """The Markdown of ``stats/*.md`` as HTML: paragraphs and pipe tables, all text escaped.

    Only what the statistics files hold is understood; asterisks (the significance
    marks ``*`` and ``**``) stay as they are.

    Examples
    --------
    >>> markdown_to_html("Table 1. r < 0.5\\n\\n| a | b |\\n|---|---|\\n| 1** | 2 |")
    '<p>Table 1. r &lt; 0.5</p><div class="scroll"><table><thead><tr><th>a</th><th>b</th></tr></thead><tbody><tr><td>1**</td><td>2</td></tr></tbody></table></div>'
    """
    blocks: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.strip():
            blocks[-1].append(line.strip())
        elif blocks[-1]:
            blocks.append([])
    out = []
    for block in blocks:
        if not block:
            continue
        if all(line.startswith("|") for line in block) and len(block) >= 2:
            rows = [_pipe_cells(line) for line in block]
            body = rows[2:] if _is_separator(rows[1]) else rows[1:]
            out.append(_table([_e(c) for c in rows[0]], [[_e(c) for c in r] for r in body]))
        else:
            out.append(f"<p>{_e(' '.join(block))}</p>")
    return "".join(out)


def _pipe_cells(line: str) -> list[str]:
    inner = line.strip()
    inner = inner[1:] if inner.startswith("|") else inner
    inner = inner[:-1] if inner.endswith("|") else inner
    return [cell.strip().replace("\\|", "|") for cell in inner.replace("\\|", "\0").split("|")]


def _is_separator(cells: list[str]) -> bool:
    return all(cell and set(cell) <= set(":- ") for cell in cells)


def _table(headers: list[str], rows: list[list[str]], *, css: str = "") -> str:
    """A table of already-escaped cells."""
    head = "".join(f"<th>{h}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    attribute = f' class="{css}"' if css else ""
    return (
        f'<div class="scroll"><table{attribute}><thead><tr>{head}</tr></thead>'
        f"<tbody>{body}</tbody></table></div>"
    )


def _interval(row: Mapping[str, Any], column: str, *, scale: float = 1.0) -> str:
    low, high = _float(row.get(f"{column}_ci_low")), _float(row.get(f"{column}_ci_high"))
    if math.isnan(low) or math.isnan(high):
        return ""
    return f' <span class="ci">[{_e(_number(low * scale))}, {_e(_number(high * scale))}]</span>'


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _float(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _text(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return str(value)


def _number(value: float) -> str:
    """Four significant digits; an em dash for a missing value."""
    if not math.isfinite(value):
        return "—"
    return f"{value:.4g}"


def _json(value: Any) -> str:
    return json.dumps(value, ensure_ascii=False)


_STYLE = """
:root { --fail: #b00020; --warn: #a05a00; --ok: #1b6e20; --line: #d0d7de; }
body { font: 15px/1.45 system-ui, sans-serif; margin: 0; color: #1f2328; }
header { background: #24292f; color: #fff; padding: .6em 1.2em; }
header h1 { font-size: 1.25em; margin: 0; overflow-wrap: anywhere; }
nav { position: sticky; top: 0; background: #f6f8fa; border-bottom: 1px solid var(--line); z-index: 2; }
nav ul { display: flex; flex-wrap: wrap; gap: 1.2em; list-style: none; margin: 0; padding: .4em 1.2em; }
main { padding: 0 1.2em 3em; max-width: 1500px; }
section { margin-top: 1.5em; scroll-margin-top: 2.5em; }
article { border-top: 1px solid var(--line); padding-top: .5em; margin-top: 1.5em; scroll-margin-top: 2.5em; }
h2 { border-bottom: 2px solid #24292f; padding-bottom: .2em; }
.counts { display: flex; flex-wrap: wrap; gap: .8em; }
.count { border: 1px solid var(--line); border-radius: 6px; padding: .4em .9em; min-width: 7em; }
.count .n { display: block; font-size: 1.8em; font-weight: 600; }
.count small { display: block; color: #57606a; }
.count-failed .n { color: var(--fail); } .count-rejected .n { color: var(--warn); }
.count-accepted .n { color: var(--ok); }
dl.facts { display: grid; grid-template-columns: max-content auto; gap: .15em 1em; }
dl.facts dt { font-weight: 600; } dl.facts dd { margin: 0; overflow-wrap: anywhere; }
table { border-collapse: collapse; margin: .4em 0; font-size: .92em; }
th, td { border: 1px solid var(--line); padding: .2em .5em; text-align: left; vertical-align: top; }
thead th { background: #f6f8fa; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.scroll { overflow-x: auto; }
table.sortable th button { font: inherit; font-weight: 600; border: 0; background: none; cursor: pointer; padding: 0; }
table.sortable th[aria-sort="ascending"] button::after { content: " ▲"; }
table.sortable th[aria-sort="descending"] button::after { content: " ▼"; }
.status { font-size: .85em; font-weight: 600; padding: 0 .4em; border-radius: 4px; color: #fff; }
.status.accepted { background: var(--ok); } .status.rejected { background: var(--warn); }
.status.failed { background: var(--fail); }
.error { color: var(--fail); font-family: ui-monospace, monospace; overflow-wrap: anywhere; }
.fail { color: var(--fail); font-weight: 600; } .pass { color: var(--ok); }
.ok { color: var(--ok); } .missing { color: #57606a; font-style: italic; }
.path, .source { color: #57606a; font-family: ui-monospace, monospace; font-size: .85em; overflow-wrap: anywhere; }
.ci { color: #57606a; font-size: .85em; }
.tag { font-size: .8em; background: #ddf4ff; border-radius: 4px; padding: 0 .3em; }
ul.problems > li { margin-bottom: .6em; }
figure { margin: .5em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid var(--line); background: #fafafa; }
figcaption { color: #57606a; font-size: .85em; }
code { font-size: .85em; overflow-wrap: anywhere; }
.hint { color: #57606a; }
@media print { nav { display: none; } }
"""

# Loads each image as it comes near the viewport (and all of them before printing),
# filters the trials table by the words typed, and sorts a table.sortable by the
# clicked column (numbers as numbers, empty cells last).
_SCRIPT = r"""
(function () {
  "use strict";
  function show(img) {
    if (img.dataset.src) { img.src = img.dataset.src; img.removeAttribute("data-src"); }
  }
  function showAll() { document.querySelectorAll("img[data-src]").forEach(show); }
  if ("IntersectionObserver" in window) {
    var observer = new IntersectionObserver(function (seen) {
      seen.forEach(function (entry) {
        if (entry.isIntersecting) { show(entry.target); observer.unobserve(entry.target); }
      });
    }, { rootMargin: "1200px 0px" });
    document.querySelectorAll("img[data-src]").forEach(function (img) { observer.observe(img); });
  } else {
    showAll();
  }
  window.addEventListener("beforeprint", showAll);

  var filter = document.getElementById("trials-filter");
  if (filter) {
    filter.addEventListener("input", function () {
      var words = filter.value.toLowerCase().split(/\s+/).filter(Boolean);
      document.querySelectorAll("#trials-table tbody tr").forEach(function (row) {
        var text = row.textContent.toLowerCase();
        row.hidden = !words.every(function (w) { return text.indexOf(w) >= 0; });
      });
    });
  }

  function key(cell) {
    var text = cell.getAttribute("data-sort");
    return text === null ? cell.textContent.trim() : text;
  }
  document.querySelectorAll("table.sortable").forEach(function (table) {
    var headers = table.tHead.rows[0].cells;
    Array.prototype.forEach.call(headers, function (th, column) {
      th.querySelector("button").addEventListener("click", function () {
        var ascending = th.getAttribute("aria-sort") !== "ascending";
        Array.prototype.forEach.call(headers, function (h) { h.removeAttribute("aria-sort"); });
        th.setAttribute("aria-sort", ascending ? "ascending" : "descending");
        var body = table.tBodies[0];
        var rows = Array.prototype.slice.call(body.rows);
        var keys = rows.map(function (row) { return key(row.cells[column]); });
        var numeric = keys.every(function (k) { return k === "" || isFinite(Number(k)); });
        var order = rows.map(function (row, i) { return i; });
        order.sort(function (a, b) {
          var x = keys[a], y = keys[b];
          if (x === "" || y === "") { return (x === "") - (y === "") || a - b; }
          var c = numeric ? Number(x) - Number(y) : x.localeCompare(y, undefined, { numeric: true });
          return (ascending ? c : -c) || a - b;
        });
        order.forEach(function (i) { body.appendChild(rows[i]); });
      });
    });
  });
})();
"""
