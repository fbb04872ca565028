"""Run a scan: submit chunks to a backend, write each as it completes, assemble the dataset.

One code path serves every backend. A backend is a
:class:`concurrent.futures.Executor`: a local process pool
(:class:`~concurrent.futures.ProcessPoolExecutor`, the default, all cores), a
Dask distributed cluster (:class:`pipeline.scan.cluster.DaskExecutor`: an existing
scheduler at ``tcp://HOST:8786``, or a :class:`distributed.LocalCluster` of N worker
processes), or the calling process itself (``"serial"``, for debugging and
measurements). The engine keeps a bounded number of chunks in flight,
collects them as they complete (:meth:`Backend.wait`), writes each to the scan directory at once,
and resubmits a chunk whose task failed -- a lost worker, a broken pool --
up to ``scan.max_retries`` times. A broken local pool fails every chunk in it,
also those whose worker lived; so a break counts against its chunks only when
the pool finished no chunk since it (re)started: a pool killed from outside
now and then (out of memory, an operator) never fails a long chunk, while a
chunk that kills every worker it meets still ends the scan. On Dask the same
rule holds per task: a chunk whose worker died (``KilledWorker``) is charged
only when no chunk finished since it was submitted.

A LocalCluster that groundrun starts restarts each killed worker however long
that takes (Dask's own default closes a nanny whose worker stayed away from
the scheduler for 15 s, after which the cluster waits for ever on no worker),
hands each worker only the task it runs (so that a death is charged to that
task alone) and reports every death at once, for the rule above. Any Dask
backend with no worker for :data:`NO_WORKER_SECONDS` is started again when
groundrun started it (up to ``scan.max_retries`` times) and otherwise ends the
scan (:class:`ScanFailed`, finished chunks kept). A chunk whose Dask task the scheduler
lost or forgot (:class:`~pipeline.scan.cluster.TaskLost`) is run again like one whose
worker died. Since a chunk's result depends only on its
points (see :mod:`pipeline.scan.evaluator`), and the dataset is always
assembled from the chunk files, the dataset is the same whichever backend
computed which chunk, in whatever order, in one run or several.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import DataError, GroundrunError, UsageError
from pipeline.scan.cluster import STALL_SECONDS, DaskExecutor, TaskLost
from pipeline.scan.evaluator import EvaluatorSpec, evaluate_chunk_task
from pipeline.scan.grid import Grid, chunks
from pipeline.scan.lifeline import exit_with_parent
from pipeline.scan.store import (
    assemble_dataset,
    build_manifest,
    finished_chunks,
    open_scan_dir,
    write_chunk,
)
from pipeline.settings import load_settings
from pipeline.validation import check_option

BACKENDS = ("pool", "dask", "serial")

#: Seconds a Dask backend may go without any worker before it is started again (a
#: LocalCluster groundrun started) or its remaining work fails: well above a worker's
#: restart (a few seconds, tens on a loaded machine).
NO_WORKER_SECONDS = 120.0

#: Dask settings of a LocalCluster that groundrun starts (module docstring).
_OWN_CLUSTER_CONFIG = {
    # the nanny restarts a killed worker however long it stays away
    "distributed.deploy.lost-worker-timeout": "3650 days",
    # a worker holds only the task it runs: a death charges that task alone
    "distributed.scheduler.worker-saturation": 1.0,
    # each death reaches the caller at once, to be charged by the caller's rule
    "distributed.scheduler.allowed-failures": 0,
}

#: How often a wait for results looks at the backend's workers (s).
_POLL_SECONDS = 1.0

#: A local pool with a dead worker that has not broken after this long never will
#: (:meth:`Backend.release_a_stuck_pool`); it breaks within milliseconds otherwise (s).
_STUCK_SECONDS = 10.0


def lost_its_worker(exc: BaseException) -> bool:
    """Whether a task's exception says the cluster lost it: its worker died (a Dask ``KilledWorker``), or :class:`~pipeline.scan.cluster.TaskLost`."""
    return isinstance(exc, TaskLost) or type(exc).__name__ == "KilledWorker"


class ScanFailed(GroundrunError):
    """A chunk failed more often than ``scan.max_retries`` allows (finished chunks are kept)."""


@dataclass(frozen=True)
class ScanReport:
    """What :func:`run_scan` did.

    Attributes
    ----------
    out : Path
        The NetCDF file.
    scan_dir : Path
    n_chunks : int
        Chunks of the grid.
    n_computed, n_reused : int
        Chunks computed in this run, and found finished in ``scan_dir``.
    n_retries : int
        Chunk resubmissions after failures.
    evaluator_seconds : float
        Sum over computed chunks of the time spent inside the evaluator (s).
    wall_seconds : float
        Wall time of :func:`run_scan`, backend start-up included (s).
    compute_seconds : float
        Wall time from the backend's start to the last chunk written (s).
    assemble_seconds : float
        Wall time of the NetCDF assembly (s).
    n_workers : int
        Workers of the backend (0 when nothing was computed).
    """

    out: Path
    scan_dir: Path
    n_chunks: int
    n_computed: int
    n_reused: int
    n_retries: int
    evaluator_seconds: float
    wall_seconds: float
    compute_seconds: float
    assemble_seconds: float
    n_workers: int


class _SerialExecutor(cf.Executor):
    """Runs each submission at once in the calling process (same code path, no parallelism)."""

    def submit(self, fn, /, *args, **kwargs):
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # delivered like a worker's failure
            if isinstance(exc, KeyboardInterrupt | SystemExit):
                raise
            future.set_exception(exc)
        return future


#: What a user without the optional Dask dependency is told to install.
CLUSTER_EXTRA_HINT = "pip install 'groundrun[cluster]'"


def _distributed(scheduler: str | None) -> tuple[Any, Any]:
    """``distributed.Client`` and ``LocalCluster``, or a one-line error naming the extra to install.

    Dask is an optional dependency (the ``cluster`` extra): a lab PC running trials and
    local maps does not need it. Asking for it without it is a usage error (exit status 2),
    like an option the command does not have, not a problem with the user's data.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        option = "--scheduler" if scheduler else "--workers"
        raise UsageError(
            f"{option} runs on a Dask cluster, which is not installed: {CLUSTER_EXTRA_HINT}"
        ) from None
    return Client, LocalCluster


class Backend:
    """An executor plus how to rebuild it after it broke (local pool, own cluster) and how to close it.

    ``executor`` is the :class:`concurrent.futures.Executor` to submit to; ``kind`` is
    one of :data:`BACKENDS`. Use :func:`open_backend`, which closes it.
    """

    def __init__(
        self,
        kind: str,
        *,
        workers: int | None,
        scheduler: str | None,
        client: Any,
        stall_seconds: float = STALL_SECONDS,
    ):
        self.kind = kind
        self._stall_seconds = stall_seconds
        self._workers = workers
        self._scheduler = scheduler
        self._client = client
        self._own_client = False
        self._cluster = None
        self._config = None  # the dask settings in force while an own LocalCluster runs
        self._workers_checked = time.monotonic()
        self._worker_seen = time.monotonic()
        self._dead_worker_seen: float | None = None
        self.executor: cf.Executor = self._start()

    def _start(self) -> cf.Executor:
        if self.kind == "serial":
            self.n_workers = 1
            return _SerialExecutor()
        if self.kind == "pool":
            import multiprocessing

            self.n_workers = self._workers or os.cpu_count() or 1
            # forkserver: no fork of a process that may run threads (tqdm, dask clients).
            return cf.ProcessPoolExecutor(
                self.n_workers,
                mp_context=multiprocessing.get_context("forkserver"),
                initializer=exit_with_parent,
                initargs=(os.getpid(),),
            )
        if self._client is None:
            Client, LocalCluster = _distributed(self._scheduler)
            if self._scheduler:
                try:
                    self._client = Client(self._scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise DataError(
                        "--scheduler", f"cannot reach dask scheduler {self._scheduler!r} ({exc})"
                    ) from None
                except ValueError as exc:  # a malformed address, before any connection
                    raise DataError(
                        "--scheduler", f"not a dask scheduler address {self._scheduler!r} ({exc})"
                    ) from None
            else:
                import dask  # with distributed (deferred with it)

                # in force until close(): the cluster reads some of them on each lost worker
                self._config = dask.config.set(_OWN_CLUSTER_CONFIG)
                try:
                    self._cluster = LocalCluster(
                        n_workers=self._workers or 1,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                    )
                    self._client = Client(self._cluster)
                except BaseException:
                    self._close_cluster()
                    raise
                # workers and nannies end with this process, also after a SIGKILL
                self._client.run(exit_with_parent, os.getpid(), nanny=True)
                self._client.run(exit_with_parent, os.getpid())
            self._own_client = True
        self.n_workers = max(1, len(self._client.scheduler_info()["workers"]))
        self._worker_seen = time.monotonic()
        return DaskExecutor(self._client, stall_seconds=self._stall_seconds)

    def wait(self, futures: Any, timeout: float) -> set[cf.Future]:
        """Those of ``futures`` (submitted to :attr:`executor`) that are done, waiting at most ``timeout`` s for the first."""
        if isinstance(self.executor, DaskExecutor):
            return self.executor.wait(futures, timeout)
        return cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)[0]

    def current_workers(self) -> int:
        """Workers now, at least 1 (a dask cluster may scale while the work runs)."""
        if self.kind == "dask" and time.monotonic() - self._workers_checked > 2.0:
            # A scheduler round trip: at most every 2 s, not once per task.
            self._workers_checked = time.monotonic()
            with contextlib.suppress(Exception):
                count = len(self._client.scheduler_info()["workers"])
                if count:
                    self._worker_seen = time.monotonic()
                self.n_workers = max(1, count)
        return self.n_workers

    def seconds_without_workers(self) -> float:
        """Seconds since a Dask backend last had a worker (looked at every 2 s; 0 for the others)."""
        if self.kind != "dask":
            return 0.0
        self.current_workers()
        return time.monotonic() - self._worker_seen

    @property
    def client(self) -> Any:
        """The ``distributed.Client`` of a Dask backend (None for the others)."""
        return self._client if self.kind == "dask" else None

    @property
    def restartable(self) -> bool:
        """Whether :meth:`restart` can bring back lost workers: a local pool or an own cluster."""
        return self.kind == "pool" or self._cluster is not None

    def describe(self) -> str:
        """Where the work runs, for messages (``"dask scheduler tcp://…"``, ``"a LocalCluster"``)."""
        if self.kind != "dask":
            return f"the {self.kind} backend"
        if self._cluster is not None:
            return "the LocalCluster groundrun started"
        return f"dask scheduler {self._scheduler}" if self._scheduler else "the given dask client"

    def release_a_stuck_pool(self) -> bool:
        """Break a local pool that a worker's death left waiting for ever; True when it did.

        CPython's pool reads a worker's result message to its end before it looks at its
        workers again: a worker killed while writing a large result (a chunk's arrays, a
        trial's tables) leaves the read waiting for bytes that never come, and the pool
        never sees the death (the other workers, and this process, keep the pipe open).
        A worker dead for :data:`_STUCK_SECONDS` without the pool breaking is that case:
        the other workers are killed and this process's copy of the pipe's write end is
        closed, so that the read ends and the pool breaks as it would have (every task in
        it fails with ``BrokenProcessPool``, to be run again).
        """
        processes = getattr(self.executor, "_processes", None) if self.kind == "pool" else None
        if not processes or not any(p.exitcode is not None for p in list(processes.values())):
            self._dead_worker_seen = None
            return False
        if self._dead_worker_seen is None:
            self._dead_worker_seen = time.monotonic()
        if time.monotonic() - self._dead_worker_seen < _STUCK_SECONDS:
            return False
        self._dead_worker_seen = None
        for process in list(processes.values()):
            with contextlib.suppress(Exception):
                process.kill()
        with contextlib.suppress(Exception):
            self.executor._result_queue._writer.close()
        return True

    def broken(self, exc: BaseException) -> bool:
        """Whether ``exc`` says the local pool broke (a worker died; every task in it failed)."""
        return isinstance(exc, cf.process.BrokenProcessPool)

    def restart(self) -> None:
        """A new pool, or a new LocalCluster in place of the one groundrun started."""
        self._dead_worker_seen = None
        with contextlib.suppress(Exception):
            self.executor.shutdown(wait=False, cancel_futures=True)
        if self.kind == "dask" and self._cluster is not None:
            self._close_cluster()
            self._client = None
        self.executor = self._start()

    def close(self) -> None:
        """Shut the executor down; close the client and cluster groundrun started."""
        with contextlib.suppress(Exception):
            self.executor.shutdown(wait=True, cancel_futures=True)
        if self._own_client:
            self._close_cluster()

    def _close_cluster(self) -> None:
        with contextlib.suppress(Exception):
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()
            self._cluster = None
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None


def run_scan(
    grid: Grid,
    evaluator: EvaluatorSpec,
    *,
    out: str | os.PathLike,
    scan_dir: str | os.PathLike | None = None,
    settings: Any = None,
    chunk_points: int | None = None,
    max_retries: int | None = None,
    in_flight_per_worker: int | None = None,
    backend: str = "pool",
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    progress: bool = True,
    no_worker_seconds: float = NO_WORKER_SECONDS,
    stall_seconds: float = STALL_SECONDS,
) -> ScanReport:
    """Evaluate ``evaluator`` on every point of ``grid``, resumably, and write the dataset.

    Parameters
    ----------
    grid : Grid
        The (k̂, φ0 | α0, Ê) grid (:func:`pipeline.scan.grid.make_grid`).
    evaluator : EvaluatorSpec
        From :func:`pipeline.scan.evaluator.resolve_evaluator`.
    out : path
        The NetCDF file to write (atomically).
    scan_dir : path, optional
        Where the manifest and the chunk files go; default ``<out>.chunks/``.
        Re-running with the same arguments computes only missing chunks.
    settings : pipeline.settings.Settings, optional
        Settings in effect (default: the packaged defaults). Recorded in the
        manifest (digest) and the dataset (JSON); ``scan.*`` keys supply the
        defaults of the next three parameters.
    chunk_points : int, optional
        Points per chunk (``scan.chunk_points``).
    max_retries : int, optional
        Resubmissions allowed per chunk after a failure (``scan.max_retries``).
    in_flight_per_worker : int, optional
        Chunks kept submitted per worker (``scan.in_flight_per_worker``).
    backend : {"pool", "dask", "serial"}
        Local process pool, Dask distributed, or the calling process.
    workers : int, optional
        Pool processes (default: all cores) or LocalCluster workers (default 1).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:8786``); implies ``"dask"``.
    client : distributed.Client, optional
        An existing Dask client to use (implies ``"dask"``; not closed).
    progress : bool
        Show a progress bar (stderr) with points, chunks and time left.
    no_worker_seconds : float
        A Dask backend without any worker for this long (s) is started again when
        groundrun started it (at most ``max_retries`` times); otherwise the scan stops.
    stall_seconds : float
        A chunk's Dask task held this long (s) by the scheduler in a state that does not
        move on, while its outcome has not reached the scan, is computed again
        (:class:`pipeline.scan.cluster.DaskExecutor`).

    Returns
    -------
    ScanReport

    Raises
    ------
    DataError
        If ``scan_dir`` holds a scan with another manifest (names the key).
    ScanFailed
        If a chunk fails more than ``max_retries`` times, or a Dask backend has had no
        worker for ``no_worker_seconds`` (and cannot be, or was too often, started again).
    EvaluatorError
        If the evaluator breaks its contract (never retried).
    """

    began = time.perf_counter()
    settings = load_settings() if settings is None else settings
    scan_settings = settings["scan"]
    chunk_points = scan_settings["chunk_points"] if chunk_points is None else chunk_points
    max_retries = scan_settings["max_retries"] if max_retries is None else max_retries
    in_flight = (
        scan_settings["in_flight_per_worker"]
        if in_flight_per_worker is None
        else in_flight_per_worker
    )
    if scheduler is not None or client is not None:
        backend = "dask"
    check_option(backend, BACKENDS, name="backend")

    out = Path(out)
    scan_dir = Path(scan_dir) if scan_dir is not None else out.with_name(out.name + ".chunks")
    chunk_list = chunks(grid, chunk_points)
    manifest = build_manifest(
        grid,
        chunk_points=chunk_points,
        evaluator=evaluator.path,
        evaluator_version=evaluator.version,
        options=evaluator.options,
        settings=settings.as_dict() if hasattr(settings, "as_dict") else dict(settings),
        settings_digest=settings.digest() if hasattr(settings, "digest") else "",
    )
    open_scan_dir(scan_dir, manifest)
    done = finished_chunks(scan_dir, len(chunk_list))
    missing = [c for c in chunk_list if c.index not in done]
    n_reused = len(done)

    evaluator_seconds = 0.0
    n_retries = 0
    n_workers = 0
    compute_began = time.perf_counter()
    if missing:
        runner = Backend(
            backend,
            workers=workers,
            scheduler=scheduler,
            client=client,
            stall_seconds=stall_seconds,
        )
        n_workers = runner.n_workers
        compute_began = time.perf_counter()
        bar = _progress_bar(
            grid.n_points,
            sum(chunk_list[i].n_points for i in done),
            len(chunk_list),
            n_reused,
            progress,
        )
        try:
            evaluator_seconds, n_retries = _run_chunks(
                runner,
                missing,
                grid,
                evaluator,
                scan_dir=scan_dir,
                fingerprint=manifest["fingerprint"],
                max_retries=max_retries,
                in_flight=in_flight,
                bar=bar,
                chunks_done=n_reused,
                n_chunks=len(chunk_list),
                no_worker_seconds=no_worker_seconds,
            )
        finally:
            bar.close()
            runner.close()
    compute_seconds = time.perf_counter() - compute_began
    assemble_began = time.perf_counter()
    assemble_dataset(
        scan_dir,
        out,
        grid=grid,
        chunk_list=chunk_list,
        manifest=manifest,
        variables=evaluator.variables,
    )
    return ScanReport(
        out=out,
        scan_dir=scan_dir,
        n_chunks=len(chunk_list),
        n_computed=len(missing),
        n_reused=n_reused,
        n_retries=n_retries,
        evaluator_seconds=evaluator_seconds,
        wall_seconds=time.perf_counter() - began,
        compute_seconds=compute_seconds if missing else 0.0,
        assemble_seconds=time.perf_counter() - assemble_began,
        n_workers=n_workers,
    )


def _run_chunks(
    runner: Backend,
    missing: list,
    grid: Grid,
    evaluator: EvaluatorSpec,
    *,
    scan_dir: Path,
    fingerprint: str,
    max_retries: int,
    in_flight: int,
    bar: Any,
    chunks_done: int,
    n_chunks: int,
    no_worker_seconds: float = NO_WORKER_SECONDS,
) -> tuple[float, int]:
    queue = deque(missing)
    pending: dict[cf.Future, Any] = {}
    attempts: dict[int, int] = {}
    submitted_after: dict[int, int] = {}  # chunk index -> chunks finished when it was submitted
    evaluator_seconds = 0.0
    n_retries = 0
    n_finished = 0
    cluster_restarts = 0

    def submit(chunk) -> BaseException | None:
        # A pool that broke since the last wait refuses new work: the chunk goes back to
        # the front of the queue (it never ran) and the refusal is handled as a break.
        points = grid.points(chunk.start, chunk.stop)
        try:
            future = runner.executor.submit(
                evaluate_chunk_task,
                evaluator.path,
                evaluator.version,
                points,
                grid.policy,
                evaluator.options,
            )
        except Exception as exc:
            if not runner.broken(exc):
                raise
            queue.appendleft(chunk)
            return exc
        pending[future] = chunk
        submitted_after[chunk.index] = n_finished
        return None

    def retry(chunk, exc: BaseException, *, charge: bool = True) -> None:
        nonlocal n_retries
        attempts[chunk.index] = attempts.get(chunk.index, 0) + int(charge)
        if attempts[chunk.index] > max_retries:
            raise ScanFailed(
                f"chunk {chunk.index} (points {chunk.start}..{chunk.stop - 1}) failed {attempts[chunk.index]} times; "
                f"last error: {type(exc).__name__}: {exc}; finished chunks are kept in {scan_dir}"
            ) from exc
        n_retries += 1
        queue.appendleft(chunk)

    finished_since_start = 0  # chunks the current pool finished: a break after some is not theirs
    try:
        while queue or pending:
            window = max(2, in_flight * runner.current_workers())
            broken = None
            while queue and len(pending) < window and broken is None:
                broken = submit(queue.popleft())
            finished = runner.wait(pending, timeout=_POLL_SECONDS) if pending else set()
            lost = []  # chunks of a broken pool: charged below, once the finished ones are counted
            for future in sorted(finished, key=lambda f: pending[f].index):
                chunk = pending.pop(future)
                try:
                    results, seconds = future.result()
                except GroundrunError:
                    raise  # a broken contract or bad input (EvaluatorError, DataError): retrying cannot help
                except Exception as exc:
                    if runner.broken(exc):
                        broken = exc
                        lost.append(chunk)
                    elif lost_its_worker(exc):
                        # a death is this chunk's fault only if nothing finished meanwhile
                        retry(chunk, exc, charge=n_finished == submitted_after[chunk.index])
                    else:
                        retry(chunk, exc)
                    continue
                write_chunk(scan_dir, chunk, results, fingerprint=fingerprint)
                finished_since_start += 1
                n_finished += 1
                evaluator_seconds += seconds
                chunks_done += 1
                bar.set_postfix_str(f"chunks {chunks_done}/{n_chunks}", refresh=False)
                bar.update(chunk.n_points)
            if broken is not None:
                # Every future of a broken pool fails; take them all back and start a new pool.
                lost += pending.values()
                for chunk in sorted(lost, key=lambda chunk: -chunk.index):
                    retry(chunk, broken, charge=finished_since_start == 0)
                pending.clear()
                runner.restart()
                finished_since_start = 0
            elif pending and not finished and runner.release_a_stuck_pool():
                pass  # its futures fail now (BrokenProcessPool): run again above
            elif pending and not finished and runner.seconds_without_workers() > no_worker_seconds:
                if not runner.restartable or cluster_restarts >= max_retries:
                    raise ScanFailed(
                        f"no dask worker for {no_worker_seconds:.0f} s on {runner.describe()}"
                        + (f" after {cluster_restarts} restarts" if cluster_restarts else "")
                        + f"; {len(queue) + len(pending)} chunks not computed; "
                        f"finished chunks are kept in {scan_dir}"
                    )
                # the chunks never ran to the end on it: back to the queue, not charged
                queue.extendleft(sorted(pending.values(), key=lambda chunk: -chunk.index))
                pending.clear()
                cluster_restarts += 1
                runner.restart()
    finally:
        for future in pending:
            future.cancel()
    return evaluator_seconds, n_retries


def _progress_bar(
    n_points: int, points_done: int, n_chunks: int, chunks_done: int, enabled: bool
) -> Any:
    from tqdm import tqdm

    bar = tqdm(
        total=n_points,
        initial=points_done,
        unit="pt",
        desc="scan",
        disable=not enabled,
        dynamic_ncols=True,
        smoothing=0.1,
    )
    bar.set_postfix_str(f"chunks {chunks_done}/{n_chunks}", refresh=False)
    return bar


@contextlib.contextmanager
def open_backend(
    kind: str = "pool",
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    stall_seconds: float = STALL_SECONDS,
):
    """One of the engine's backends, closed on exit.

    For work other than grid scans that wants the same backends (the batch of
    trials in :func:`pipeline.workflow.batch.process_trials`): ``"serial"`` (this
    process), ``"pool"`` (local processes, ``workers`` or all cores) or ``"dask"``
    (a LocalCluster of ``workers`` processes, or the scheduler at ``scheduler``).

    Yields
    ------
    Backend
        Submit to its ``executor``; :meth:`Backend.restart` replaces a broken pool or a
        LocalCluster that lost its workers, :meth:`Backend.seconds_without_workers`
        says how long a Dask backend has been without any.
    """
    backend = Backend(
        kind, workers=workers, scheduler=scheduler, client=None, stall_seconds=stall_seconds
    )
    try:
        yield backend
    finally:
        backend.close()
