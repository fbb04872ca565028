"""The main job: trials → parameters → statistics → overlay, with figures and a manifest.

:func:`run_batch` is what ``groundrun run TRIALS/ --out RESULTS/`` calls:

1. every trial folder below ``TRIALS/`` is processed (:func:`pipeline.workflow.batch.process_trials`),
   in parallel on a local process pool by default or on Dask (the same backends as the
   parameter scans); a trial that cannot be processed is listed in ``failed.csv`` and
   never stops the batch;
2. the steps, trials and failed tables and the per-trial series are written
   (:func:`pipeline.workflow.outputs.write_outputs`);
3. the paper's Table 1 and Table 2 (with mixed models) go to ``RESULTS/stats/``;
4. the accepted trials' (k̂, φ0, GR) are overlaid on the periodic-solution map
   (``RESULTS/overlay.csv`` and ``RESULTS/figures/overlay.png``);
5. batch and per-trial check figures go to ``RESULTS/figures/``;
   with ``fits``, each BSLIP family model is fitted to each stance of each accepted trial
   (``RESULTS/fits.csv``, ``RESULTS/fits/``; :mod:`pipeline.workflow.fits`), drawn in the check
   figures and in ``figures/grf_fitted.png``;
6. ``RESULTS/manifest.json`` records the input files' SHA-256, the settings, the
   package version and the time, every output with its SHA-256, and — for a rerun into
   the same folder — whether the outputs are byte for byte the previous run's; outputs of
   the previous run that this one did not write (check figures of trials no longer in the
   batch) are deleted (:mod:`pipeline.workflow.rerun`);
7. ``RESULTS/report.html`` shows it all on one self-contained page
   (:mod:`pipeline.workflow.report`).
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from pipeline import __version__
from pipeline.errors import DataError
from pipeline.fileio import LOCK_NAME, hold_output_lock, sha256_of_file, write_csv_atomic
from pipeline.maps.curves import read_curves
from pipeline.maps.periodic import search_is_compiled
from pipeline.trial import find_lab_file, find_trials, read_trial_json
from pipeline.workflow import background_overlay, figures, overlay, report, stats
from pipeline.workflow.batch import process_trials
from pipeline.workflow.outputs import (
    ProcessResult,
    check_output_folder,
    unrecorded_outputs,
    write_outputs,
)
from pipeline.workflow.rerun import (
    RunJournal,
    compare_and_clean,
    finish_run,
    output_hashes,
    read_previous_run,
)
from pipeline.workflow.solver_process import SolverProcess


@dataclass
class RunResult:
    """What :func:`run_batch` produced."""

    process: ProcessResult
    statistics: stats.StatisticsResult
    overlay: pd.DataFrame | None
    written: list[Path] = field(default_factory=list)
    manifest: dict[str, Any] = field(default_factory=dict)


def input_files(trial_dirs: list[Path]) -> list[Path]:
    """Every file of the trial folders (what the run read), sorted."""
    files = []
    for trial_dir in trial_dirs:
        files += [p for p in sorted(Path(trial_dir).rglob("*")) if p.is_file()]
    return files


def lab_files(trial_dirs: list[Path], *, lab: str | os.PathLike | None = None) -> list[dict]:
    """The lab descriptions the trials resolve against: path, SHA-256 and the trial folders using each."""
    users: dict[Path, list[str]] = {}
    for trial_dir in trial_dirs:
        try:
            folder, spec = read_trial_json(trial_dir)
            if spec.get("schema_version") != 2:
                continue
            path = find_lab_file(folder, spec, lab=lab, source=str(folder / "trial.json"))
        except DataError:
            continue  # the trial failed and is in failed.csv
        if path is not None:
            users.setdefault(path, []).append(str(trial_dir))
    return [
        {"path": str(path), "sha256": sha256_of_file(path), "trial_dirs": dirs}
        for path, dirs in sorted(users.items())
    ]


def build_manifest(
    trials_root: Path,
    trial_dirs: list[Path],
    settings,
    *,
    started: str,
    options: dict,
    lab: str | os.PathLike | None = None,
) -> dict:
    """The run manifest: inputs and lab descriptions with SHA-256, settings, versions, time, options."""
    return {
        "groundrun_version": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "started_utc": started,
        "finished_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "trials_root": str(trials_root),
        "options": options,
        "inputs": [
            {
                "path": os.path.relpath(p, trials_root),
                "sha256": sha256_of_file(p),
                "bytes": p.stat().st_size,
            }
            for p in input_files(trial_dirs)
        ],
        "labs": lab_files(trial_dirs, lab=lab),
        "settings_source": settings.source,
        "settings_digest": settings.digest(),
        "settings": settings.as_dict(),
    }


def run_batch(
    trials_root: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    settings,
    map_path: str | os.PathLike | None = None,
    curves_path: str | os.PathLike | None = None,
    check_figures: bool = True,
    backend: str = "pool",
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    on_stage: Callable[[str], None] | None = None,
    overwrite: bool = False,
    lab: str | os.PathLike | None = None,
    uncertainty_draws: int = 0,
    fits: bool = False,
    background_solver: bool | SolverProcess = True,
) -> RunResult:
    """Run the whole job on a folder of trial folders (see the module docstring).

    Parameters
    ----------
    trials_root : path-like
        A trial folder or a folder of trial folders.
    out_dir : path-like
        The results folder (created; must not be inside a trial folder).
    settings : Settings
    map_path : path-like, optional
        A saved fixed-aperture map (``groundrun map --out``) for the overlay's
        background; without one each GR band's slice is computed (see :mod:`pipeline.workflow.overlay`).
    curves_path : path-like, optional
        Traced boundary curves (``groundrun boundary --gr G``'s ``*_curves.csv``): the
        fixed-GR slice nearest the overlay's GR is drawn on it.
    check_figures : bool
        Also draw one check figure per trial.
    backend, workers, scheduler
        ``"pool"`` (local processes, default), ``"dask"`` (``workers`` for a
        LocalCluster or ``scheduler`` an address) or ``"serial"``.
    progress : bool
        Progress bars on stderr.
    on_stage : callable, optional
        Called with a short description as each stage after the trials begins
        (writing the tables, statistics, the overlay, figures, the manifest), so
        that a caller can show that work goes on (``groundrun run`` prints them).
    overwrite : bool
        Write into an ``out_dir`` holding files of the outputs' names that groundrun
        did not write (``--force``; see :func:`pipeline.workflow.outputs.check_output_folder`).
    lab : path-like, optional
        The lab description (``--lab``) of ``schema_version`` 2 trials that name none;
        every lab file used is recorded with its SHA-256 in the manifest.
    uncertainty_draws : int
        Monte Carlo draws per trial (``--uncertainty N``; :mod:`pipeline.workflow.uncertainty`,
        seeded by ``[uncertainty] seed``): interval columns in the tables,
        ``uncertainty.csv``, and error bars and each bird's share of draws inside the
        periodic domain on the overlay. 0: none.
    fits : bool
        Fit the BSLIP family to each stance (``--fits``; about 0.6 s of CPU per accepted trial).
    background_solver : bool or SolverProcess
        Compile or load the overlay's solver in a process of its own from the start, and
        compute the overlay there while this process computes the statistics
        (:mod:`pipeline.workflow.solver_process`; the results are the same), or in the
        given one (started earlier, as ``groundrun run`` does before it loads the
        pipeline; closed here once the inputs are accepted, else by its starter). False:
        this process does it all, after the statistics (``--no-background-solver``).

    Raises
    ------
    UsageError
        Before any work, for an output folder that cannot take the results
        (:func:`pipeline.workflow.outputs.check_output_folder`), that another command is
        writing into (:func:`pipeline.fileio.hold_output_lock`), or that an earlier groundrun
        left without a manifest (:func:`pipeline.workflow.outputs.unrecorded_outputs`, unless
        ``overwrite``).
    DataError
        Before any work, for no trial folder, an unreadable previous manifest, or a ``--map``
        or ``--curves`` file that cannot be used.
    """
    stage = on_stage or (lambda description: None)
    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    root = Path(trials_root)
    out = Path(out_dir)
    trial_dirs = find_trials(root)
    if not trial_dirs:
        raise DataError(root, "no trial folders (folders with a trial.json) found")
    check_output_folder(out_dir, trial_dirs, roots=[root], overwrite=overwrite)
    # one run at a time writes into a folder: a second is refused here, before any work
    with hold_output_lock(out / LOCK_NAME, command="groundrun run", target=out_dir):
        previous = read_previous_run(out, overwrite=overwrite)  # before this run replaces anything
        if previous is None:  # a folder of an earlier groundrun without its record?
            previous = unrecorded_outputs(out, overwrite=overwrite)
        if map_path is not None:
            overlay.check_overlay_map(map_path)
        curves = None if curves_path is None else overlay_curves(curves_path)
        # from here on the folder's manifest says its run is in progress and the journal
        # records each write (held here as long as the run), until finish_run writes the manifest
        journal = RunJournal.start(out, previous, started_utc=started, command="run")  # noqa: F841
        solver = _start_solver(background_solver, progress) if background_solver else None
        try:
            return _run(
                root, out, trial_dirs, settings, stage, started=started, previous=previous,
                solver=solver, map_path=map_path, curves_path=curves_path, curves=curves,
                check_figures=check_figures, backend=backend, workers=workers,
                scheduler=scheduler, progress=progress, lab=lab,
                uncertainty_draws=uncertainty_draws, fits=fits,
            )  # fmt: skip
        finally:
            if solver is not None:
                solver.close()


def _start_solver(background_solver: bool | SolverProcess, progress: bool) -> SolverProcess:
    # the kernels compile (first run after installing) or load while the trials run
    compiling = not search_is_compiled()
    if progress and compiling:
        print("compiling the solver in the background while the trials run (first run after installing only; `groundrun warmup` does this ahead) ...", file=sys.stderr, flush=True)  # fmt: skip

    def note(line: str) -> None:
        if progress:
            print(f"  solver: {line}", file=sys.stderr, flush=True)

    if isinstance(background_solver, SolverProcess):
        background_solver.on_note, background_solver.kernel_notes = note, compiling
        return background_solver
    return SolverProcess(on_note=note, kernel_notes=compiling)


def _run(
    root: Path,
    out: Path,
    trial_dirs: list[Path],
    settings,
    stage: Callable[[str], None],
    *,
    started: str,
    previous,
    solver: SolverProcess | None,
    map_path,
    curves_path,
    curves,
    check_figures: bool,
    backend: str,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
    lab,
    uncertainty_draws: int,
    fits: bool,
) -> RunResult:
    trial_backend = batch_backend(
        backend, workers, len(trial_dirs), heavy=bool(fits or uncertainty_draws)
    )
    processed = process_trials(
        trial_dirs,
        settings=settings,
        backend=trial_backend,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        lab=lab,
        # workers draw their trials' check figures beside them; this process draws them in the
        # figures stage, while the solver process computes the overlay, which starts sooner so
        check_figures=check_figures and trial_backend != "serial",
        uncertainty=(
            (int(uncertainty_draws), int(settings["uncertainty"]["seed"]))
            if uncertainty_draws
            else None
        ),
        fits=fits,
    )
    stage("writing steps.csv, trials.csv, failed.csv and the series")
    written = write_outputs(processed, out)

    statistics = None
    overlay_table = None
    if len(processed.trials):
        pairs = tuple(tuple(p) for p in settings["stats"]["regressions"])
        accepted_only = bool(settings["stats"]["accepted_only"])
        uncertainty = (processed.trials, processed.uncertainty_draws)
        trial_table = stats.trial_level_table(
            processed.steps, processed.trials, accepted_only=accepted_only
        )
        in_background = solver is not None and not trial_table.empty
        if in_background:
            # the overlay is computed in the solver process while the statistics are here
            solver.submit(
                background_overlay.overlay_task,
                trial_table,
                map_path=map_path,
                uncertainty=uncertainty,
            )
        elif solver is not None:
            solver.close()  # no accepted trial: nothing to overlay
        stage("statistics (Table 1, Table 2, mixed models)")
        statistics = stats.compute_statistics(
            processed.steps,
            processed.trials,
            pairs=pairs,
            accepted_only=accepted_only,
            options=stats.statistics_options(settings),
        )
        written += stats.write_statistics(statistics, out / "stats")
        if in_background:
            # drawn while the solver process finishes the overlay
            written += _figures_stage(processed, out, settings, stage, check_figures=check_figures)
        stage(
            "overlay on the periodic-solution map"
            + (f" of {map_path}" if map_path else " (computing a slice per GR band of the birds)")
        )
        overlay_table, overlay_files = _overlay(
            trial_table,
            out,
            map_path=map_path,
            progress=progress,
            curves=curves,
            uncertainty=uncertainty,
            solver=solver if in_background else None,
        )
        written += overlay_files
        if in_background:
            solver.close()  # its memory is free for the report
        else:
            written += _figures_stage(processed, out, settings, stage, check_figures=check_figures)
    else:
        if solver is not None:
            solver.close()
        written += _figures_stage(processed, out, settings, stage, check_figures=check_figures)

    options = {
        "map": str(map_path) if map_path else None,
        "curves": str(curves_path) if curves_path else None,
        "check_figures": check_figures,
        "backend": backend,
        "workers": workers,
        "scheduler": scheduler,
        "lab": None if lab is None else str(lab),
        "fits": fits,
    }
    if uncertainty_draws:
        options["uncertainty_draws"] = int(uncertainty_draws)
    stage("manifest (SHA-256 of every input and output file)")
    manifest = build_manifest(root, trial_dirs, settings, started=started, options=options, lab=lab)
    hashes = output_hashes(out, written)
    # report.html is made from this record (so it cannot carry its own hash) and shows the
    # run's time: listed, never compared
    stamped = ("report.html",)
    manifest["outputs"] = sorted({*hashes, *stamped})
    manifest["output_sha256"] = hashes
    manifest["previous_run"] = compare_and_clean(out, previous, hashes, stamped=stamped)
    manifest["n_trials"] = len(trial_dirs)
    manifest["n_processed"] = len(processed.trials)
    manifest["n_failed"] = len(processed.failed)
    # the page shows the manifest's contents, and is one of the outputs the manifest lists
    stage("report.html (the run on one page)")
    written.append(report.write_report(out, out / "report.html", manifest=manifest))
    written.append(finish_run(out, manifest))  # replaces the record of a run in progress
    return RunResult(
        process=processed,
        statistics=statistics,
        overlay=overlay_table,
        written=written,
        manifest=manifest,
    )


def overlay_curves(path: str | os.PathLike) -> pd.DataFrame:
    """Read a boundary-curves file for the overlay: it must hold fixed-aperture curves at fixed GR.

    Raises
    ------
    DataError
        Naming the file: not a curves table (line and column), or none of its curves can be
        drawn on the overlay's (k̂, φ0) plane at one GR.
    """
    table = read_curves(path)
    usable = table[(table["policy"] == "aperture") & table["slice_gr"].notna()]
    if usable.empty:
        raise DataError(
            path,
            "has no fixed-aperture curves traced at fixed GR, which the overlay draws "
            "(write them with `groundrun boundary --gr G --out DIR`)",
        )
    return usable


def _overlay(
    trial_table: pd.DataFrame,
    out: Path,
    *,
    map_path,
    progress: bool = False,
    curves=None,
    uncertainty=None,
    solver: SolverProcess | None = None,
) -> tuple[pd.DataFrame | None, list[Path]]:
    if trial_table.empty:
        return None, []
    figure = out / "figures" / "overlay.png"
    if solver is not None:
        # the solver process and this one share the margins (the solver process does the
        # rest), and this one draws the figure as soon as it can
        points, _ = background_overlay.collect_overlay(
            solver, trial_table, map_path=map_path, uncertainty=uncertainty,
            draw=lambda points, panels: overlay.overlay_figure(panels, points, figure, curves=curves),
        )  # fmt: skip
        return points, [write_csv_atomic(out / "overlay.csv", points), figure]
    if progress and not search_is_compiled():
        print("compiling the solver (first run only; about half a minute; `groundrun warmup` does this ahead) ...", file=sys.stderr, flush=True)  # fmt: skip
    points, panels = overlay.overlay_layers(trial_table, map_path=map_path, uncertainty=uncertainty)
    files = [write_csv_atomic(out / "overlay.csv", points)]
    overlay.overlay_figure(panels, points, figure, curves=curves)
    files.append(figure)
    return points, files


def _figures_stage(
    processed: ProcessResult, out: Path, settings, stage, *, check_figures: bool
) -> list[Path]:
    stage("figures" + (" (and one check figure per trial)" if check_figures else ""))
    return figures.write_figures(
        processed,
        out / "figures",
        gravity_m_s2=float(settings["com"]["gravity_m_s2"]),
        check_figures=check_figures,
    )


#: Most trials that the default local pool leaves to this process: each of its workers first
#: imports the pipeline (about 3 s of CPU on a 2-core machine, more than processing six
#: trials takes), and a first run's solver process is compiling on the other core meanwhile.
SERIAL_TRIALS_AT_MOST = 8


def batch_backend(backend: str, workers: int | None, n_trials: int, *, heavy: bool) -> str:
    """The backend the trials run on: ``backend``, or ``"serial"`` where a pool is not worth starting.

    The default local pool (``"pool"`` without a size) gives way to this process for a
    batch of at most :data:`SERIAL_TRIALS_AT_MOST` trials without Monte Carlo draws or
    stance fits (``heavy``, each several times a trial's processing); a pool of a
    requested size (``--processes N``) and Dask are always used. The results do not
    depend on the backend.

    Examples
    --------
    >>> batch_backend("pool", None, 6, heavy=False), batch_backend("pool", None, 125, heavy=False)
    ('serial', 'pool')
    >>> batch_backend("pool", 2, 6, heavy=False), batch_backend("pool", None, 6, heavy=True)
    ('pool', 'pool')
    """
    if backend == "pool" and workers is None and not heavy and n_trials <= SERIAL_TRIALS_AT_MOST:
        return "serial"
    return backend


def summary_line(processed: ProcessResult) -> str:
    """The line ``groundrun run`` ends with: trials processed, accepted, failed, and the warnings.

    Each trial with warnings is named with the diagnostics beyond their thresholds
    (``trials.csv:diagnostic_warnings``) and the number of its other warnings.
    """
    trials = processed.trials
    accepted = int(trials["accepted"].astype(bool).sum()) if len(trials) else 0
    line = f"{len(trials)} trials processed ({accepted} accepted), {len(processed.failed)} failed"
    flagged = []
    for row in trials.itertuples():
        diagnostic = _split(getattr(row, "diagnostic_warnings", ""))
        other = _split(getattr(row, "warnings", ""))
        if not diagnostic and not other:
            continue
        names = sorted({w.split(": ", 1)[-1].split(" = ", 1)[0] for w in diagnostic})
        parts = names + ([f"{len(other)} other"] if other else [])
        flagged.append(f"{row.trial_id} ({', '.join(parts)})")
    if flagged:
        line += f"; warnings in {len(flagged)}: " + ", ".join(flagged)
    return line


def _split(text) -> list[str]:
    if not isinstance(text, str) or not text.strip():
        return []
    return [w for w in text.split("; ") if w]
