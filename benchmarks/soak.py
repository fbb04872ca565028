"""Soak: a map that survives worker kills and a killed main process, and a batch that does not depend on its backend.

``map``: ``groundrun map --n 48`` (the fixed-aperture periodic-solution map, 110 592
points) runs while one of its pool workers is SIGKILLed every ``--kill-every`` seconds on
average (seeded; each kill also waits for a chunk to finish since the previous one, see
:class:`WorkerKiller`); once a third of its chunks are on disk its main process is SIGKILLed
too, and the map is run again, still under worker kills, to resume from the finished
chunks. The resumed dataset must be ``identical`` (xarray: every variable, coordinate and
attribute, value for value) to an undisturbed ``groundrun map`` of the same grid, and no
process of the killed run may survive it. The NetCDF files' bytes are compared too
and reported.

``run``: ``groundrun synth --n 125`` trials run by ``groundrun run`` on the local
process pool undisturbed and on a Dask LocalCluster (``--workers 2``) whose workers
are SIGKILLed at random, each kill after a trial finished since the previous one
(the nannies restart the workers and the batch runs their trials again, see
:func:`pipeline.workflow.batch.run_tasks`). Every output file must be byte for byte
the same but ``report.html``, which shows the run's date and options; the manifests
may differ only in their times and the backend options.

Exit status 1 when a claim does not hold. Run by ``.ci/run`` after the test suite
(``python benchmarks/soak.py``, under a hard time limit); ``--part map|run`` runs one
half, ``--n`` and ``--trials`` shrink it for a quick look.

Run: ``.venv/bin/python benchmarks/soak.py [--part both] [--n 48] [--trials 125] [--seed 0]``
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from _machine import processor_name as _processor  # noqa: E402

GROUNDRUN = [sys.executable, "-m", "pipeline"]
# What two runs of the same trials may differ in: the manifest (times, options) and the
# page made from it (it shows them).
RUN_STAMPED = {"manifest.json", "report.html"}


def _children() -> dict[int, list[int]]:
    # Every process's children, from /proc (Linux).
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        children.setdefault(parent, []).append(int(entry))
    return children


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def descendants(pid: int) -> list[int]:
    """Every process below ``pid``."""
    tree, found, stack = _children(), [], [pid]
    while stack:
        for child in tree.get(stack.pop(), []):
            found.append(child)
            stack.append(child)
    return found


def workers_of(pid: int) -> list[int]:
    """The worker processes of a groundrun command.

    A local pool's workers are the children of its forkserver (a child of the command);
    a LocalCluster's worker processes are children of the command itself (its nannies
    run inside it). Resource trackers and the forkserver are left alone.
    """
    tree = _children()
    workers = []
    for child in tree.get(pid, []):
        command = _cmdline(child)
        if "resource_tracker" in command:
            continue
        if "forkserver" in command:
            workers += tree.get(child, [])
        else:
            workers.append(child)
    return workers


class WorkerKiller:
    """SIGKILL a random worker of a running command at random intervals (seeded).

    Waits ``uniform(0.5, 1.5) * mean_s`` seconds between kills, and, given ``progress``
    (a callable counting finished work), also for the count to grow since the last
    kill: a pool that is killed faster than it restarts makes no progress at all, and
    the scan engine then rightly gives up (``scan.max_retries``).
    """

    def __init__(self, rng: np.random.Generator, mean_s: float, progress=None):
        self.rng = rng
        self.mean_s = mean_s
        self.progress = progress
        self.kills = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, pid: int) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, args=(pid,), daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def _loop(self, pid: int) -> None:
        done_at_last_kill = self.progress() if self.progress else 0
        while not self._stop.wait(self.rng.uniform(0.5, 1.5) * self.mean_s):
            while self.progress and self.progress() <= done_at_last_kill:
                if self._stop.wait(0.2):
                    return
            workers = sorted(workers_of(pid))
            if workers:
                victim = workers[int(self.rng.integers(len(workers)))]
                try:
                    os.kill(victim, signal.SIGKILL)
                    self.kills += 1
                except ProcessLookupError:
                    pass
            done_at_last_kill = self.progress() if self.progress else 0


class _TrialProgress:
    """Trials finished so far, from the ``trials: … N/M`` progress bar on a command's stderr."""

    def __init__(self):
        self.done = 0

    def count(self) -> int:
        return self.done

    def follow(self, stream) -> str:
        # text mode turns tqdm's carriage returns into line ends: one line per update
        text = []
        for line in stream:
            text.append(line)
            found = re.search(r"trials:[^|]*\|[^|]*\|\s*(\d+)/\d+", line)
            if found:
                self.done = int(found.group(1))
        return "".join(text)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _run(argv: list[str], **kwargs) -> subprocess.CompletedProcess:
    done = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, **kwargs)
    if done.returncode != 0:
        raise SystemExit(f"failed ({done.returncode}): {' '.join(argv)}\n{done.stderr[-2000:]}")
    return done


def soak_map(folder: Path, *, n: int, rng: np.random.Generator, kill_every: float) -> bool:
    """The map half (module docstring); True when the claims hold."""
    from pipeline.scan import load_scan

    folder.mkdir(parents=True, exist_ok=True)
    grid = ["map", "--n", str(n), "--quiet"]
    began = time.perf_counter()
    _run([*GROUNDRUN, *grid, "--out", str(folder / "whole.nc")])
    whole_s = time.perf_counter() - began
    print(f"map {n}^3 undisturbed: {whole_s:.0f} s", flush=True)

    out = folder / "soak.nc"
    chunks = folder / "soak.nc.chunks"
    n_chunks = -(-(n**3) // 512)
    killer = WorkerKiller(rng, kill_every, progress=lambda: len(list(chunks.glob("chunk_*.npz"))))
    began = time.perf_counter()
    main = subprocess.Popen(
        [*GROUNDRUN, *grid, "--out", str(out)],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    killer.start(main.pid)
    target = n_chunks // 3
    while main.poll() is None and len(list(chunks.glob("chunk_*.npz"))) < target:
        time.sleep(0.1)
    started = descendants(main.pid)
    if main.poll() is not None:
        killer.stop()
        print(f"map ended before the main kill: {main.stderr.read()[-2000:]}")
        return False
    main.send_signal(signal.SIGKILL)
    main.wait()
    killer.stop()
    on_disk = len(list(chunks.glob("chunk_*.npz")))
    time.sleep(15)  # the lifeline's watchdog: workers notice their parent is gone
    survivors = [pid for pid in started if Path(f"/proc/{pid}").exists()]
    first_kills = killer.kills
    print(
        f"map killed after {time.perf_counter() - began:.0f} s with {on_disk}/{n_chunks} chunks "
        f"on disk; {first_kills} worker kills before; survivors after 15 s: {survivors}",
        flush=True,
    )
    for pid in survivors:  # the claim failed; do not leave them running
        os.kill(pid, signal.SIGKILL)

    resumed = subprocess.Popen(
        [*GROUNDRUN, *grid[:-1], "--out", str(out)],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    killer.start(resumed.pid)
    _, stderr = resumed.communicate()
    killer.stop()
    summary = [line for line in stderr.splitlines() if "reused" in line]
    print(
        f"resume: exit {resumed.returncode}, {killer.kills - first_kills} worker kills; "
        f"{summary[-1].strip() if summary else stderr[-1000:]}",
        flush=True,
    )
    if resumed.returncode != 0:
        return False
    identical = load_scan(out).identical(load_scan(folder / "whole.nc"))
    same_bytes = _sha(out) == _sha(folder / "whole.nc")
    print(f"map: identical {identical}, same bytes {same_bytes}", flush=True)
    return identical and not survivors


def soak_run(
    folder: Path, *, n_trials: int, rng: np.random.Generator, kill_every: float, seed: int
) -> bool:
    """The batch half (module docstring); True when the claims hold."""
    folder.mkdir(parents=True, exist_ok=True)
    trials = folder / "trials"
    began = time.perf_counter()
    _run([*GROUNDRUN, "synth", "--n", str(n_trials), "--seed", str(seed), "--out", str(trials)])
    print(f"synth {n_trials} trials: {time.perf_counter() - began:.0f} s", flush=True)
    began = time.perf_counter()
    _run([*GROUNDRUN, "run", str(trials), "--out", str(folder / "pool"), "--quiet"])
    print(f"run on the local pool: {time.perf_counter() - began:.0f} s", flush=True)

    progress = _TrialProgress()
    killer = WorkerKiller(rng, kill_every, progress=progress.count)
    began = time.perf_counter()
    command = subprocess.Popen(
        [*GROUNDRUN, "run", str(trials), "--out", str(folder / "dask"), "--workers", "2"],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    killer.start(command.pid)
    stderr = progress.follow(command.stderr)
    command.wait()
    killer.stop()
    print(
        f"run on a LocalCluster of 2: exit {command.returncode}, {killer.kills} worker kills, "
        f"{time.perf_counter() - began:.0f} s",
        flush=True,
    )
    if command.returncode != 0:
        print(stderr[-2000:])
        return False
    files = {
        p.relative_to(folder / "pool").as_posix()
        for p in (folder / "pool").rglob("*")
        if p.is_file()
    }
    other = {
        p.relative_to(folder / "dask").as_posix()
        for p in (folder / "dask").rglob("*")
        if p.is_file()
    }
    differing = sorted(
        name
        for name in files & other
        if name not in RUN_STAMPED and _sha(folder / "pool" / name) != _sha(folder / "dask" / name)
    )
    manifests = [json.loads((folder / f / "manifest.json").read_text()) for f in ("pool", "dask")]
    keys = {
        k
        for k in manifests[0].keys() | manifests[1].keys()
        if manifests[0].get(k) != manifests[1].get(k)
    }
    options = {
        k
        for k in manifests[0]["options"].keys() | manifests[1]["options"].keys()
        if manifests[0]["options"].get(k) != manifests[1]["options"].get(k)
    }
    print(
        f"run: {len(files)} files; only in one: {sorted(files ^ other)}; differing bytes: "
        f"{differing}; manifest keys differing: {sorted(keys)} (options: {sorted(options)})",
        flush=True,
    )
    return (
        files == other
        and not differing
        and keys <= {"started_utc", "finished_utc", "options"}
        and options <= {"backend", "workers", "scheduler"}
    )


def _stop_everything(signum, frame) -> None:
    # SIGTERM (``timeout`` in .ci/run): the commands run in sessions of their own, out of
    # reach of a signal to this process group, so they are killed here, with all below them
    for pid in descendants(os.getpid()):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    raise SystemExit(f"soak: stopped by signal {signum}")


def main(argv=None) -> int:
    signal.signal(signal.SIGTERM, _stop_everything)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("map", "run", "both"), default="both")
    parser.add_argument("--n", type=int, default=48, help="map points per axis")
    parser.add_argument("--trials", type=int, default=125)
    parser.add_argument("--seed", type=int, default=0, help="the kills' and the trials' seed")
    parser.add_argument(
        "--kill-every", type=float, default=5.0, help="mean seconds between worker kills"
    )
    args = parser.parse_args(argv)
    print(f"machine: {_processor()}; load average {os.getloadavg()}", flush=True)
    rng = np.random.default_rng(args.seed)
    ok = True
    with tempfile.TemporaryDirectory(prefix="groundrun-soak-") as folder:
        if args.part in ("map", "both"):
            ok &= soak_map(Path(folder) / "map", n=args.n, rng=rng, kill_every=args.kill_every)
        if args.part in ("run", "both"):
            ok &= soak_run(
                Path(folder) / "run",
                n_trials=args.trials,
                rng=rng,
                kill_every=args.kill_every,
                seed=args.seed,
            )
    print("soak: all claims hold" if ok else "soak: FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
