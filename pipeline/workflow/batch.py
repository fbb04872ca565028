"""A batch of trial folders: each processed on its own, the tables assembled, the outputs written.

A trial that cannot be processed gets one line in ``failed`` and the batch goes
on; trials run in this process, on a local process pool or on Dask (the scan
engine's backends), with the same results.

A trial whose worker process died is run again (:func:`run_tasks`), so that a
batch whose workers are killed now and then (out of memory, an operator) gives
the same outputs as an undisturbed one, while a trial that kills every worker it
meets ends as a failed trial.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from pipeline.errors import DataError, GroundrunError
from pipeline.fileio import write_csv_atomic
from pipeline.scan.cluster import TaskLost
from pipeline.scan.engine import NO_WORKER_SECONDS, Backend, lost_its_worker, open_backend
from pipeline.trial import find_trials, read_trial_json
from pipeline.workflow.figures import check_figure_png
from pipeline.workflow.outputs import (
    FAILED_COLUMNS,
    STEP_COLUMNS,
    TRIAL_COLUMNS,
    ProcessResult,
    check_output_folder,
    write_outputs,
)
from pipeline.workflow.process import TrialResult, process_trial
from pipeline.workflow.uncertainty import (
    STEP_CI_COLUMNS,
    TRIAL_CI_COLUMNS,
    process_trial_with_uncertainty,
    uncertainty_table,
)


def process_one(
    trial_dir: str | os.PathLike,
    settings: Mapping[str, Mapping[str, Any]],
    lab: str | None = None,
    uncertainty: tuple[int, int] | None = None,
    *,
    check_figure: bool = False,
    fits: bool = False,
) -> tuple[str, TrialResult | str]:
    """Process one trial and never raise: ``("ok", TrialResult)`` or ``("failed", one-line error)``.

    This is the unit of work a batch sends to its workers. ``uncertainty`` is
    ``(draws, seed)`` of the trial's Monte Carlo (:mod:`pipeline.workflow.uncertainty`).
    With ``check_figure`` the worker also draws the trial's check figure
    (``TrialResult.check_figure_png``), so that the figures are drawn in parallel with the
    other trials; a figure that cannot be drawn is left to the main process (``None``),
    which reports its error as before. ``fits`` also fits the BSLIP family to each stance
    (:mod:`pipeline.workflow.fits`).
    """
    try:
        if uncertainty is not None:
            draws, seed = uncertainty
            result = process_trial_with_uncertainty(
                trial_dir, settings=settings, n_draws=draws, seed=seed, lab=lab, fits=fits
            )
        else:
            result = process_trial(trial_dir, settings=settings, lab=lab, fits=fits)
    except GroundrunError as exc:
        return "failed", str(exc)
    except Exception as exc:  # a bug, not bad input: still one line, and the batch goes on
        return "failed", f"internal error: {type(exc).__name__}: {exc}".replace("\n", " ")
    if check_figure:
        result.check_figure_png = _draw_check_figure(result, settings)
    return "ok", result


def _draw_check_figure(result: TrialResult, settings: Mapping[str, Mapping[str, Any]]) -> bytes | None:  # fmt: skip
    # the row and steps as the batch's tables hold them, so that the figure is the one the
    # main process would draw from trials.csv and steps.csv
    extra_steps, extra_trials = (
        (STEP_CI_COLUMNS, TRIAL_CI_COLUMNS) if result.uncertainty is not None else ([], [])
    )
    trial = pd.DataFrame([result.trial], columns=TRIAL_COLUMNS + extra_trials).iloc[0]
    steps = pd.DataFrame(result.steps, columns=STEP_COLUMNS + extra_steps)
    layers = {}
    if result.fits is not None:
        from pipeline.workflow.fits import FIT_COLUMNS  # deferred, as with the fits themselves

        layers = {
            "fits": pd.DataFrame(result.fits, columns=FIT_COLUMNS),
            "fit_curves": result.fit_series,
        }
    try:
        return check_figure_png(
            trial,
            steps,
            result.series,
            gravity_m_s2=float(settings["com"]["gravity_m_s2"]),
            **layers,
        )
    except Exception:  # the main process draws it again and reports what fails
        return None


def collect(
    trial_dirs: list[Path], outcomes: list[tuple[str, TrialResult | str]], *, fits: bool = False
) -> ProcessResult:
    """Assemble the batch tables from :func:`process_one`'s outcomes, in trial order.

    With ``fits`` the result's ``fits`` table (:data:`~pipeline.workflow.fits.FIT_COLUMNS`) and
    ``fit_series`` are assembled too (empty when no trial was accepted).
    """
    step_rows: list[dict[str, Any]] = []
    trial_rows: list[dict[str, Any]] = []
    failed_rows: list[dict[str, Any]] = []
    series: dict[str, pd.DataFrame] = {}
    provenance: dict[str, dict[str, Any]] = {}
    monte_carlo: dict[str, Any] = {}
    fit_rows: list[dict[str, Any]] = []
    fit_series: dict[str, pd.DataFrame] = {}
    first_dir: dict[str, Path] = {}
    check_figures: dict[str, bytes] = {}
    for trial_dir, (status, value) in zip(trial_dirs, outcomes):
        if status == "failed":
            failed_rows.append(
                {"trial_dir": str(trial_dir), "trial_id": _trial_id_of(trial_dir), "error": value}
            )
            continue
        trial_id = value.trial["trial_id"]
        if trial_id in first_dir:
            # series/<trial_id>.parquet and users' joins are keyed by the id: a second
            # trial with it would overwrite the first's series and double its rows.
            error = DataError(
                Path(trial_dir) / "trial.json",
                f"trial id {trial_id!r} is already used by {first_dir[trial_id]}; "
                "trial ids must be unique within a batch",
                where="key 'trial_id'",
            )
            failed_rows.append(
                {"trial_dir": str(trial_dir), "trial_id": trial_id, "error": str(error)}
            )
            continue
        first_dir[trial_id] = Path(trial_dir)
        step_rows.extend(value.steps)
        trial_rows.append(value.trial)
        series[value.trial["trial_id"]] = value.series
        if value.provenance:
            provenance[trial_id] = value.provenance
        if value.check_figure_png is not None:
            check_figures[trial_id] = value.check_figure_png
        if value.uncertainty is not None:
            monte_carlo[trial_id] = value.uncertainty
        if value.fits:
            fit_rows.extend(value.fits)
        if value.fit_series is not None and len(value.fit_series):
            fit_series[trial_id] = value.fit_series
    # the interval columns only when a Monte Carlo ran: the tables are otherwise unchanged
    extra_steps, extra_trials = (STEP_CI_COLUMNS, TRIAL_CI_COLUMNS) if monte_carlo else ([], [])
    result = ProcessResult(
        steps=pd.DataFrame(step_rows, columns=STEP_COLUMNS + extra_steps),
        trials=pd.DataFrame(trial_rows, columns=TRIAL_COLUMNS + extra_trials),
        failed=pd.DataFrame(failed_rows, columns=FAILED_COLUMNS),
        series=series,
        provenance=provenance,
        check_figures=check_figures,
        uncertainty=uncertainty_table(monte_carlo) if monte_carlo else None,
        uncertainty_draws={k: v.draws for k, v in monte_carlo.items()},
    )
    if fits:
        # deferred with the fits themselves (numba and the BSLIP family)
        from pipeline.workflow.fits import FIT_COLUMNS

        result.fits = pd.DataFrame(fit_rows, columns=FIT_COLUMNS)
        result.fit_series = fit_series
    return result


def process_trials(
    trial_dirs: Iterable[str | os.PathLike],
    *,
    settings: Mapping[str, Mapping[str, Any]],
    out_dir: str | os.PathLike | None = None,
    progress: bool = True,
    backend: str = "serial",
    workers: int | None = None,
    scheduler: str | None = None,
    overwrite: bool = False,
    lab: str | os.PathLike | None = None,
    check_figures: bool = False,
    uncertainty: tuple[int, int] | None = None,
    fits: bool = False,
) -> ProcessResult:
    """Process a batch of trial folders; a trial that cannot be processed goes to ``failed``.

    Parameters
    ----------
    trial_dirs : iterable of path-like
        Trial folders (each holding ``trial.json``).
    settings : Settings
        From :func:`pipeline.settings.load_settings`.
    out_dir : path-like, optional
        Where to write the tables and series (atomically); nothing is written if None.
    progress : bool
        Show a tqdm progress bar on stderr.
    backend : {"serial", "pool", "dask"}
        Where trials run: in this process, on a local process pool (``workers``
        processes, default all cores), or on Dask (a LocalCluster of ``workers``
        processes, or the running scheduler at ``scheduler``) — the scan engine's
        backends (:mod:`pipeline.scan.engine`). Results do not depend on it.
    overwrite : bool
        Write into an ``out_dir`` holding files of the outputs' names that groundrun
        did not write (see :func:`pipeline.workflow.outputs.check_output_folder`).
    lab : path-like, optional
        The lab description (``--lab``) of ``schema_version`` 2 trials that name none.
    check_figures : bool
        Each worker also draws its trial's check figure (``ProcessResult.check_figures``,
        written by :func:`pipeline.workflow.figures.write_figures`).
    uncertainty : (int, int), optional
        ``(draws, seed)``: each trial's Monte Carlo runs in the worker that processes it
        (:mod:`pipeline.workflow.uncertainty`); its intervals do not depend on the backend.
    fits : bool
        Also fit the BSLIP family to each stance of each accepted trial (``fits.csv``,
        ``fits/<trial_id>.parquet``; :mod:`pipeline.workflow.fits`).

    Returns
    -------
    ProcessResult
        ``steps`` (one row per stance), ``trials`` (one row per processed trial,
        accepted or rejected), ``failed`` (trial folder, trial id if known, the
        one-line error) and ``series`` (per-trial time-series frames), in the
        order of ``trial_dirs``; with ``uncertainty``, the interval columns and the
        ``uncertainty`` table.
    """
    trial_dirs = [Path(p) for p in trial_dirs]
    if out_dir is not None:
        check_output_folder(out_dir, trial_dirs, overwrite=overwrite)
    if backend == "pool" and len(trial_dirs) <= 1:
        backend = "serial"  # no pool start-up for a single trial
    # the lab only when given: process_one's two-argument form stays the unit of work
    extra = () if lab is None else (os.fspath(lab),)
    options: dict[str, Any] = {} if uncertainty is None else {"uncertainty": tuple(uncertainty)}
    if check_figures:
        options["check_figure"] = True
    if fits:
        options["fits"] = True
    calls = [((str(d), settings, *extra), options) for d in trial_dirs]
    with open_backend(backend, workers=workers, scheduler=scheduler) as runner:
        with tqdm(total=len(trial_dirs), desc="trials", unit="trial", disable=not progress) as bar:
            outcomes = run_tasks(
                runner,
                process_one,
                calls,
                max_retries=int(settings["scan"]["max_retries"]),
                on_outcome=lambda index: bar.update(1),
            )
    result = collect(trial_dirs, outcomes, fits=fits)
    if out_dir is not None:
        write_outputs(result, out_dir)
    return result


def run_tasks(
    runner: Backend,
    fn: Callable[..., tuple[str, Any]],
    calls: list[tuple[tuple, dict[str, Any]]],
    *,
    max_retries: int,
    no_worker_seconds: float = NO_WORKER_SECONDS,
    on_outcome: Callable[[int], Any] | None = None,
) -> list[tuple[str, Any]]:
    """Run ``fn`` on each of ``calls`` (positional and keyword arguments) on ``runner``; a call whose worker died runs again.

    ``fn`` never raises (:func:`process_one`); an exception of its future is a lost
    worker or backend, and the call is run again, charged an attempt only when the
    death cannot be another's: on a local pool (where one death breaks the whole
    pool, failing every call in it) when the call ran alone in a pool that finished
    nothing -- after a break in a pool that finished nothing the calls are run one
    at a time until one finishes; on Dask (``KilledWorker``: the worker running it
    died, or :class:`~pipeline.scan.cluster.TaskLost`: the scheduler lost or forgot
    its task) when nothing finished since the call was submitted. A call charged more
    than ``max_retries`` times is a failed outcome, as is every call left when a Dask
    backend has had no worker for ``no_worker_seconds`` and cannot be started again
    (a LocalCluster groundrun started is, up to ``max_retries`` times). Calls are
    submitted in order and failed calls go first when run again, so the whole is
    bounded: a death that is not charged needs a call finished since.

    Parameters
    ----------
    runner : pipeline.scan.engine.Backend
        From :func:`pipeline.scan.engine.open_backend`.
    fn : callable
        Returns an outcome, ``("ok", value)`` or ``("failed", one-line error)``.
    calls : list of (args, kwargs)
    max_retries : int
        Charged attempts allowed per call after the first.
    no_worker_seconds : float
        How long (s) a Dask backend may have no worker.
    on_outcome : callable, optional
        Called with the call's index as each outcome is known.

    Returns
    -------
    list of (str, object)
        The outcomes, in the order of ``calls``.
    """
    outcomes: list[tuple[str, Any] | None] = [None] * len(calls)
    queue = deque(range(len(calls)))
    pending: dict[cf.Future, int] = {}
    charged: dict[int, int] = {}
    submitted_after: dict[int, int] = {}  # call -> calls finished when it was submitted
    n_finished = 0
    finished_since_start = 0  # by the current pool: a break after some is not its calls'
    alone = False  # after a break that no finished call explains: one call at a time
    cluster_restarts = 0

    def finish(index: int, outcome: tuple[str, Any]) -> None:
        nonlocal n_finished, finished_since_start, alone
        outcomes[index] = outcome
        n_finished += 1
        finished_since_start += 1
        alone = False
        if on_outcome is not None:
            on_outcome(index)

    def again(index: int, exc: BaseException, *, charge: bool) -> None:
        charged[index] = charged.get(index, 0) + int(charge)
        if charged[index] > max_retries:
            finish(index, ("failed", _died(exc, charged[index])))
        else:
            queue.appendleft(index)

    while queue or pending:
        broken = None
        # one at a time after an unexplained break, and in this process (serial), where
        # each call runs inside submit(): its outcome is reported before the next starts
        one_at_a_time = alone or runner.kind == "serial"
        while queue and not (one_at_a_time and pending):
            index = queue.popleft()
            args, kwargs = calls[index]
            try:
                future = runner.executor.submit(fn, *args, **kwargs)
            except Exception as exc:  # a pool that broke since the last wait refuses work
                if not runner.broken(exc):
                    raise
                queue.appendleft(index)
                broken = exc
                break
            pending[future] = index
            submitted_after[index] = n_finished
        done = runner.wait(pending, timeout=1.0) if pending else set()
        lost = []
        for future in sorted(done, key=pending.__getitem__):
            index = pending.pop(future)
            try:
                outcome = future.result()
            except Exception as exc:
                if runner.broken(exc):
                    broken = exc
                    lost.append(index)
                elif lost_its_worker(exc):
                    again(index, exc, charge=n_finished == submitted_after[index])
                else:  # the backend itself failed (a scheduler gone): no retry can help
                    finish(index, ("failed", _died(exc, 1)))
                continue
            finish(index, outcome)
        if broken is not None:
            lost += pending.values()
            pending.clear()
            # a pool that finished nothing: its calls run again one at a time, and a call
            # that broke a pool alone is charged for it
            for index in sorted(lost, reverse=True):
                again(index, broken, charge=alone and finished_since_start == 0)
            alone = finished_since_start == 0
            runner.restart()
            finished_since_start = 0
        elif pending and not done and runner.release_a_stuck_pool():
            pass  # its futures fail now (BrokenProcessPool): run again above
        elif pending and not done and runner.seconds_without_workers() > no_worker_seconds:
            if not runner.restartable or cluster_restarts >= max_retries:
                message = (
                    f"not processed: no dask worker for {no_worker_seconds:.0f} s on "
                    f"{runner.describe()}; run the batch again"
                )
                for index in [*pending.values(), *queue]:
                    finish(index, ("failed", message))
                pending.clear()
                queue.clear()
            else:
                queue.extendleft(sorted(pending.values(), reverse=True))
                pending.clear()
                cluster_restarts += 1
                runner.restart()
    return outcomes  # type: ignore[return-value]


def _died(exc: BaseException, times: int) -> str:
    # a dead worker (broken pool, KilledWorker), a task dask lost, or a lost backend, as one line
    count = "" if times <= 1 else f" {times} times"
    # dask's texts name a task key and worker logs, not the trial: the type says it
    detail = type(exc).__name__ if lost_its_worker(exc) else f"{type(exc).__name__}: {exc}"
    what = (
        "dask lost its task"
        if isinstance(exc, TaskLost)
        else "the worker process processing it died"
    )
    return f"{what}{count} ({detail}); run the batch again".replace("\n", " ")


def _trial_id_of(trial_dir: Path) -> str:
    try:
        _, spec = read_trial_json(trial_dir)
        return str(spec.get("trial_id", ""))
    except (GroundrunError, OSError):
        return ""


def process_roots(
    roots: Iterable[str | os.PathLike],
    *,
    settings: Mapping[str, Mapping[str, Any]],
    out_dir: str | os.PathLike,
    progress: bool = True,
    backend: str = "serial",
    workers: int | None = None,
    scheduler: str | None = None,
    overwrite: bool = False,
    lab: str | os.PathLike | None = None,
    fits: bool = False,
) -> ProcessResult:
    """:func:`process_trials` on every trial folder under ``roots``; a root without any goes to ``failed``.

    Parameters
    ----------
    roots : iterable of path-like
        Trial folders, or folders of trial folders (``groundrun process TRIALS...``).
    settings, out_dir, progress, backend, workers, scheduler, overwrite, lab, fits
        As for :func:`process_trials`.

    Returns
    -------
    ProcessResult
        With one more ``failed`` row (empty ``trial_id``) per root that is not a
        folder or holds no trial folder, also in ``out_dir/failed.csv``.
    """
    roots = list(roots)
    trial_dirs = []
    unreadable = []
    for root in roots:
        try:
            trial_dirs.extend(find_trials(root))
        except DataError as exc:
            unreadable.append((root, str(exc)))
    # A folder reached twice (given twice, or inside another root given) is one trial.
    unique: dict[Path, Path] = {}
    for trial_dir in trial_dirs:
        unique.setdefault(Path(trial_dir).resolve(), trial_dir)
    trial_dirs = list(unique.values())
    check_output_folder(out_dir, trial_dirs, roots=roots, overwrite=overwrite)
    result = process_trials(
        trial_dirs,
        settings=settings,
        out_dir=out_dir,
        progress=progress,
        backend=backend,
        workers=workers,
        scheduler=scheduler,
        overwrite=overwrite,
        lab=lab,
        fits=fits,
    )
    if unreadable:
        extra = pd.DataFrame(
            [{"trial_dir": str(r), "trial_id": "", "error": e} for r, e in unreadable]
        )
        result.failed = pd.concat([result.failed, extra], ignore_index=True)
        write_csv_atomic(Path(out_dir) / "failed.csv", result.failed)
    return result
