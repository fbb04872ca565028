"""Benchmark: the statistics of ``groundrun run`` (Table 1, Table 2 and the mixed models' bootstraps).

Run: ``.venv/bin/python benchmarks/bench_stats.py RESULTS [--repeats N] [--root ROOT ...]``

``RESULTS`` is a results folder of ``groundrun run`` (its ``steps.csv`` and ``trials.csv``; for
example ``groundrun run examples/trials --out RESULTS``). Each repeat starts a fresh Python
process per checkout (``--root``, repeatable: compared side by side, the checkouts interleaved
within each repeat so that a change of the machine's load hits them alike) that calls
:func:`pipeline.workflow.stats.compute_statistics` with the default settings: once cold
(statsmodels is imported by the first call) and then ``--calls`` times warm. Printed per
checkout: the medians over the repeats of the first call and of the warm calls' median, and the
ratio to the first checkout, with the 1-minute load average.

``--blas-threads N`` sets ``OPENBLAS_NUM_THREADS`` for the processes (``groundrun`` itself
runs with one BLAS thread unless the user chose a number; default here: the environment's).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks._machine import processor_name  # noqa: E402

CHILD = """
import json, statistics, sys, time
import pandas as pd
from pipeline.settings import load_settings
from pipeline.workflow import stats
results, calls = sys.argv[1], int(sys.argv[2])
settings = load_settings(None)
steps = pd.read_csv(f"{results}/steps.csv")
trials = pd.read_csv(f"{results}/trials.csv")
kwargs = dict(
    pairs=tuple(tuple(p) for p in settings["stats"]["regressions"]),
    accepted_only=bool(settings["stats"]["accepted_only"]),
    options=stats.statistics_options(settings),
)
times = []
for _ in range(calls + 1):
    started = time.perf_counter()
    stats.compute_statistics(steps, trials, **kwargs)
    times.append(time.perf_counter() - started)
print(json.dumps({"first": times[0], "warm": statistics.median(times[1:])}))
"""


def measure(root: Path, results: Path, calls: int, env: dict) -> dict:
    """One fresh process of checkout ``root``: its first and warm ``compute_statistics`` times."""
    # started outside any checkout: the working directory would come first on sys.path
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(results.resolve()), str(calls)],
        capture_output=True,
        text=True,
        env={**env, "PYTHONPATH": str(root)},
        cwd=os.sep,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--calls", type=int, default=3, help="warm calls per process")
    parser.add_argument("--root", type=Path, action="append", help="checkout (repeatable)")
    parser.add_argument("--blas-threads", type=int, default=None)
    args = parser.parse_args()
    roots = [r.resolve() for r in (args.root or [ROOT])]
    env = dict(os.environ)
    if args.blas_threads is not None:
        env["OPENBLAS_NUM_THREADS"] = str(args.blas_threads)
    print(
        f"{processor_name()}, {os.cpu_count()} cores; OPENBLAS_NUM_THREADS="
        f"{env.get('OPENBLAS_NUM_THREADS', '(unset)')}"
    )
    runs: dict[Path, list[dict]] = {root: [] for root in roots}
    loads = []
    for _ in range(args.repeats):
        for root in roots:
            loads.append(os.getloadavg()[0])
            runs[root].append(measure(root, args.results, args.calls, env))
    first_warm = None
    for root in roots:
        first = statistics.median(r["first"] for r in runs[root])
        warm = statistics.median(r["warm"] for r in runs[root])
        first_warm = first_warm or (first, warm)
        print(
            f"{root}: first call {first:.2f} s (with statsmodels' import), warm {warm:.2f} s "
            f"(medians of {args.repeats}); ratio to {roots[0].name}: first "
            f"{first / first_warm[0]:.2f}, warm {warm / first_warm[1]:.2f}"
        )
    print(
        f"1-minute load average before the runs: median {statistics.median(loads):.2f} "
        f"(min {min(loads):.2f}, max {max(loads):.2f})"
    )


if __name__ == "__main__":
    main()
