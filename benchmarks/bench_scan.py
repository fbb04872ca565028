"""Benchmark of the scan engine: per-point overhead, 1 -> 2 worker speed-up, 100³ memory.

Run from the repository root::

    .venv/bin/python benchmarks/bench_scan.py            # 24³, 3 repeats, memory of 100³
    .venv/bin/python benchmarks/bench_scan.py --n 12 --repeats 1 --skip-memory   # quick look

What is measured (medians over ``--repeats`` runs, side by side in one run):

- ``direct``: the real-cost evaluator (``pipeline.scan.fixed_point_eval``, the
  BSLIP solver's paper-style fixed-point search at every point) called
  in-process on every chunk of the n³ grid, one after another: the solver time.
- ``engine, 1 worker``: :func:`pipeline.scan.run_scan` on the local process
  pool with one worker, a fresh scan directory each time: everything the
  engine adds (pool start-up, imports and numba-cache loading in the worker,
  pickling, chunk files, NetCDF assembly).
- ``start-up``: the same engine on a one-point grid with the admissible
  evaluator (pool start-up + worker import + a tiny assembly).
- ``free evaluator``: the engine on the same grid with the admissible evaluator
  (microseconds per point): the engine's own cost for the same chunks
  (start-up, scheduling, pickling, chunk files, assembly), robust against a
  loaded machine.
- overhead = engine / direct - 1 (medians, and the median of per-repeat
  ratios), with and without the start-up; and free-evaluator engine / direct.
  The target is below 5 % on 24³.
- speed-up = engine(1 worker) / engine(2 workers).
- memory: a 100³ scan of the cheap admissible evaluator in a fresh process on
  the default pool: peak RSS of the client (``resource.getrusage``), the
  largest worker's peak RSS, and the client's tracemalloc peak.

The solver is compiled (numba, cached on disk) before any timing.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from _machine import processor_name  # noqa: E402

from pipeline.scan import chunks, make_grid, resolve_evaluator, run_scan  # noqa: E402
from pipeline.settings import load_settings  # noqa: E402


def paper_grid(n: int):
    return make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=n)


def time_direct(grid, spec, chunk_points: int) -> float:
    from pipeline.scan.evaluator import load_evaluator

    _, function = load_evaluator(spec.path)
    began = time.perf_counter()
    for chunk in chunks(grid, chunk_points):
        function(grid.points(chunk.start, chunk.stop), policy=grid.policy, options=spec.options)
    return time.perf_counter() - began


def time_engine(grid, spec, workers: int, settings, work: Path) -> tuple[float, object]:
    folder = Path(tempfile.mkdtemp(dir=work))
    began = time.perf_counter()
    report = run_scan(
        grid,
        spec,
        out=folder / "scan.nc",
        settings=settings,
        backend="pool",
        workers=workers,
        progress=False,
    )
    elapsed = time.perf_counter() - began
    shutil.rmtree(folder)
    return elapsed, report


MEMORY_SCRIPT = r"""
import json, os, sys, threading, time, tracemalloc
sys.path.insert(0, sys.argv[1])
import h5netcdf, psutil, tqdm, xarray  # imported before tracing: count the scan, not the imports
from pipeline.scan import make_grid, resolve_evaluator, run_scan


def vmhwm_mb(pid):
    # VmHWM (peak RSS of the address space), not ru_maxrss: Linux keeps ru_maxrss across exec,
    # so a child's would include its parent's RSS at fork time.
    with open(f"/proc/{pid}/status") as handle:
        return int(next(line for line in handle if line.startswith("VmHWM")).split()[1]) / 1024


peaks = {}
done = threading.Event()


def sample():
    # Pool workers are children of multiprocessing's forkserver, itself a child of this process.
    me = psutil.Process()
    while not done.wait(0.1):
        for child in me.children(recursive=True):
            try:
                peaks[child.pid] = max(peaks.get(child.pid, 0.0), vmhwm_mb(child.pid))
            except (OSError, StopIteration):
                pass


with open("/proc/self/status") as handle:
    after_imports_mb = int(next(line for line in handle if line.startswith("VmRSS")).split()[1]) / 1024
trace = sys.argv[3] == "1"
if trace:
    tracemalloc.start()
sampler = threading.Thread(target=sample, daemon=True)
sampler.start()
grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=int(sys.argv[4]))
began = time.perf_counter()
report = run_scan(grid, resolve_evaluator("admissible"), out=sys.argv[2], progress=False)
wall = time.perf_counter() - began
done.set()
sampler.join()
peak = tracemalloc.get_traced_memory()[1] if trace else None
print(json.dumps({
    "client_vmhwm_mb": vmhwm_mb(os.getpid()),
    "client_rss_after_imports_mb": after_imports_mb,
    "worker_vmhwm_mb": max(peaks.values(), default=float("nan")),
    "wall_s": wall, "n_chunks": report.n_chunks, "n_workers": report.n_workers,
    "compute_s": report.compute_seconds, "assemble_s": report.assemble_seconds,
    "tracemalloc_peak_mb": None if peak is None else peak / 2**20,
}))
"""


def memory_run(n: int, trace: bool, work: Path) -> dict:
    folder = Path(tempfile.mkdtemp(dir=work))
    out = folder / "scan.nc"
    result = subprocess.run(
        [sys.executable, "-c", MEMORY_SCRIPT, str(REPO), str(out), "1" if trace else "0", str(n)],
        capture_output=True,
        text=True,
        check=True,
    )
    record = json.loads(result.stdout.strip().splitlines()[-1])
    record["file_mb"] = out.stat().st_size / 2**20
    record["chunk_dir_mb"] = (
        sum(p.stat().st_size for p in (folder / "scan.nc.chunks").iterdir()) / 2**20
    )
    shutil.rmtree(folder)
    return record


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--n", type=int, default=24, help="points per axis of the overhead scan (default 24)"
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--memory-n", type=int, default=100, help="points per axis of the memory scan (default 100)"
    )
    parser.add_argument("--skip-memory", action="store_true")
    args = parser.parse_args()

    settings = load_settings()
    chunk_points = settings["scan"]["chunk_points"]
    work = Path(tempfile.mkdtemp(prefix="bench_scan."))
    print(
        f"processor: {processor_name()}; {os.cpu_count()} logical cores; python {platform.python_version()}"
    )
    print(f"load average at start: {os.getloadavg()}")

    if not args.skip_memory:
        print(
            f"memory scan: {args.memory_n}³ = {args.memory_n**3} points, admissible evaluator, default pool"
        )
        plain = memory_run(args.memory_n, False, work)
        traced = memory_run(args.memory_n, True, work)
        print(
            f"  wall {plain['wall_s']:.1f} s ({plain['compute_s']:.1f} s chunks, {plain['assemble_s']:.1f} s assembly), "
            f"{plain['n_chunks']} chunks, {plain['n_workers']} workers"
        )
        print(
            f"  peak RSS client {plain['client_vmhwm_mb']:.0f} MB (VmHWM; {plain['client_rss_after_imports_mb']:.0f} MB after imports), largest worker {plain['worker_vmhwm_mb']:.0f} MB (sampled VmHWM)"
        )
        print(
            f"  tracemalloc peak (client, Python + numpy allocations) {traced['tracemalloc_peak_mb']:.1f} MB"
        )
        print(
            f"  dataset file {plain['file_mb']:.0f} MB, chunk files {plain['chunk_dir_mb']:.0f} MB"
        )
    spec = resolve_evaluator("fixed-point", settings=settings)
    from pipeline.bslip.fixed_point import fixed_point

    fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0)  # compile / load the numba cache
    grid = paper_grid(args.n)
    time_engine(
        make_grid(k_hat=(5, 5), angle_deg=(60, 60), energy_hat=(10, 10), counts=1),
        spec,
        1,
        settings,
        work,
    )
    tiny = make_grid(k_hat=(5, 5), angle_deg=(60, 60), energy_hat=(10, 10), counts=1)
    cheap = resolve_evaluator("admissible")
    print(
        f"overhead scan: {args.n}³ = {grid.n_points} points, {len(chunks(grid, chunk_points))} chunks of {chunk_points}"
    )

    rows = {
        "direct": [],
        "engine1": [],
        "engine2": [],
        "startup": [],
        "null": [],
        "evaluator_in_engine1": [],
    }
    for repeat in range(args.repeats):
        rows["direct"].append(time_direct(grid, spec, chunk_points))
        elapsed, report = time_engine(grid, spec, 1, settings, work)
        rows["engine1"].append(elapsed)
        rows["evaluator_in_engine1"].append(report.evaluator_seconds)
        rows["engine2"].append(time_engine(grid, spec, 2, settings, work)[0])
        rows["startup"].append(time_engine(tiny, cheap, 1, settings, work)[0])
        rows["null"].append(time_engine(grid, cheap, 1, settings, work)[0])
        print(f"  repeat {repeat + 1}: " + ", ".join(f"{k} {v[-1]:.2f} s" for k, v in rows.items()))
    med = {k: statistics.median(v) for k, v in rows.items()}
    paired = [e / d - 1 for e, d in zip(rows["engine1"], rows["direct"])]
    in_run = [e / s - 1 for e, s in zip(rows["engine1"], rows["evaluator_in_engine1"])]
    per_point_ms = 1e3 * med["direct"] / grid.n_points
    print(f"solver time per point (direct, median): {per_point_ms:.3f} ms")
    print(f"direct (in-process, serial)       : {med['direct']:.2f} s")
    print(
        f"engine, pool, 1 worker            : {med['engine1']:.2f} s  (evaluator time inside: {med['evaluator_in_engine1']:.2f} s)"
    )
    print(f"engine, pool, 2 workers           : {med['engine2']:.2f} s")
    print(f"engine start-up (1-point scan)    : {med['startup']:.2f} s")
    print(
        f"overhead, everything              : {100 * (med['engine1'] / med['direct'] - 1):+.1f} %"
    )
    print(
        f"overhead, without start-up        : {100 * ((med['engine1'] - med['startup']) / med['direct'] - 1):+.1f} %"
    )
    print(f"overhead, median of paired ratios : {100 * statistics.median(paired):+.1f} %")
    print(
        f"engine wall / evaluator time in it: {100 * statistics.median(in_run):+.1f} % (incl. worker start-up)"
    )
    print(
        f"engine, ~free evaluator, 1 worker : {med['null']:.2f} s ({1e6 * med['null'] / grid.n_points:.1f} us/point)"
    )
    print(f"engine cost (free evaluator) / solver time: {100 * med['null'] / med['direct']:.1f} %")
    print(f"speed-up 1 -> 2 workers           : {med['engine1'] / med['engine2']:.2f}x")

    shutil.rmtree(work, ignore_errors=True)
    print(f"load average at end: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
