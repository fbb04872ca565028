"""Benchmark of numba's cold compile: the kernels ``groundrun run`` and ``groundrun map`` need.

A fresh installation has an empty numba cache, so its first ``run`` (the overlay's fixed-point
searches and branch continuation) and every worker of its first ``map`` (the search loop)
compile the solver before they compute anything. This benchmark times that compile alone,
each repeat in a new process whose ``NUMBA_CACHE_DIR`` is a new empty folder:

``run``
    :func:`pipeline.maps.warmup.warm_up`, every kernel group (what ``run`` and ``groundrun
    warmup`` compile);
``map``
    the search loop alone (:func:`pipeline.maps.periodic.search_points` on one point), what
    each worker of a ``map`` compiles.

Each cold process is followed by a *warm* one on the same cache folder (loading the compiled
kernels from disk, what every later command pays). With ``--speed`` the warm process also
times the compiled search on the 24³ map's points (a slice of them, the searches each map
chunk runs) and one Poincaré map, so that a compile-time change can be checked for its run
time in the same run (CPU time of the process, fastest of a few repeats). Wall and CPU seconds (user + system of the process: less sensitive than
wall time to other processes on a shared machine) are printed as medians over ``--repeats``,
with the 1-minute load average before each run.

``--root`` adds another checkout (e.g. main before a change), run interleaved with this one,
and prints the ratios. Processes start from the file system's root with ``PYTHONPATH`` set
to the checkout, so that each imports its own ``pipeline``.

Usage::

    .venv/bin/python benchmarks/bench_compile.py                    # run and map, 2 repeats
    .venv/bin/python benchmarks/bench_compile.py --repeats 3 --speed --root /path/to/main
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _machine import processor_name

REPO = Path(__file__).resolve().parent.parent

# runs in the child process: times one case and prints a JSON line
_CHILD = r"""
import json, math, resource, sys, time

def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime

case, speed = sys.argv[1], sys.argv[2] == "1"
began_wall, began_cpu = time.perf_counter(), cpu()
import numpy as np
if case == "run":
    from pipeline.maps.warmup import warm_up
    warm_up()
else:
    from pipeline.maps.periodic import search_points
    search_points(np.array([[5.3, math.radians(65.0), 10.0]]), policy="aperture")
result = {"wall": time.perf_counter() - began_wall, "cpu": cpu() - began_cpu}
if speed:
    from pipeline.bslip.poincare import map_raw
    from pipeline.maps.periodic import search_points
    from pipeline.scan import make_grid

    points = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=24).points()
    points = points[::23]  # 601 of 13 824 points, spread over the grid
    # CPU time of this process: the machine's other processes slow wall time at random
    search = []
    for _ in range(3):
        t = time.process_time()
        search_points(points, policy="aperture", options={"maps": {"search": "both"}})
        search.append(time.process_time() - t)
    y_star = 4.020911871702355
    maps = []
    for _ in range(5):
        t = time.process_time()
        for _ in range(2000):
            map_raw(0.0, y_star, energy_hat=10.0, k_hat=5.3, policy_code=0, angle=math.radians(65.0))
        maps.append((time.process_time() - t) / 2000)
    result["search_ms_per_point"] = 1e3 * min(search) / len(points)
    result["map_us"] = 1e6 * min(maps)
print(json.dumps(result))
"""


def run_child(root: Path, case: str, cache: Path, speed: bool) -> dict:
    """One process on ``root`` with ``NUMBA_CACHE_DIR=cache``; its JSON result and the load."""
    env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(cache)}
    load = os.getloadavg()[0]
    command = [sys.executable, "-c", _CHILD, case, "1" if speed else "0"]
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=os.sep)
    if done.returncode != 0:
        raise SystemExit(f"{case} on {root} failed:\n{done.stderr}")
    return {**json.loads(done.stdout.strip().splitlines()[-1]), "load": load}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--repeats", type=int, default=2, help="cold processes per case and checkout"
    )
    parser.add_argument("--cases", nargs="+", choices=("run", "map"), default=["run", "map"])
    parser.add_argument(
        "--speed", action="store_true", help="also time the compiled kernels (warm)"
    )
    parser.add_argument("--root", type=Path, default=None, help="another checkout, side by side")
    args = parser.parse_args()
    roots = {"this": REPO}
    if args.root is not None:
        roots["root"] = args.root.resolve()
    print(
        f"processor: {processor_name()}; python {platform.python_version()}; cores {os.cpu_count()}"
    )
    for label, root in roots.items():
        print(f"  {label}: {root}")
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(args.repeats):
            for case in args.cases:
                for label, root in roots.items():
                    cache = Path(tmp) / f"{label}-{case}-{repeat}"
                    cache.mkdir()
                    cold = run_child(root, case, cache, speed=False)
                    warm = run_child(root, case, cache, speed=args.speed and case == "map")
                    results.setdefault((case, label), []).append({"cold": cold, "warm": warm})
    print(f"median over {args.repeats} process(es) each; 1-min load average before each run:")
    for (case, label), runs in results.items():
        cold = [r["cold"] for r in runs]
        warm = [r["warm"] for r in runs]
        loads = ", ".join(f"{r['load']:.1f}" for r in cold + warm)
        line = (
            f"  {case:3s} {label:4s} cold {statistics.median(r['wall'] for r in cold):6.1f} s wall "
            f"{statistics.median(r['cpu'] for r in cold):6.1f} s CPU; warm load "
            f"{statistics.median(r['wall'] for r in warm):5.2f} s wall"
        )
        if "map_us" in warm[0]:
            line += (
                f"; search {statistics.median(r['search_ms_per_point'] for r in warm):.2f} ms/point, "
                f"map {statistics.median(r['map_us'] for r in warm):.1f} µs"
            )
        print(f"{line} (load {loads})")
    if args.root is not None:
        print("ratios this / root (medians):")
        for case in args.cases:
            this, other = results[(case, "this")], results[(case, "root")]

            def ratio(which, key, this=this, other=other):
                return statistics.median(r[which][key] for r in this) / statistics.median(
                    r[which][key] for r in other
                )

            parts = [
                f"cold CPU {ratio('cold', 'cpu'):.3f}",
                f"cold wall {ratio('cold', 'wall'):.3f}",
            ]
            if "map_us" in this[0]["warm"]:
                parts.append(f"search time {ratio('warm', 'search_ms_per_point'):.3f}")
                parts.append(f"map time {ratio('warm', 'map_us'):.3f}")
            print(f"  {case}: " + ", ".join(parts))


if __name__ == "__main__":
    main()
