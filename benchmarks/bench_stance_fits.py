"""What the stance fits (``--fits``) add to processing a trial, measured side by side.

Run: ``.venv/bin/python benchmarks/bench_stance_fits.py TRIALS/ [--repeats 3] [--limit N]``

For every trial folder under ``TRIALS/`` (the bundled ``examples/trials`` by default): process
CPU time of :func:`pipeline.workflow.process.process_trial` without and with ``fits=True``,
alternated in one process after one warm-up of each (numba's caches loaded), medians over the
repeats per trial; then the sums over the trials and the ratio. Rejected trials are not fitted
(they add nothing). Prints the load average: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import processor_name

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "trials"


def _cpu(fun, *args, **kwargs) -> float:
    start = time.process_time()
    fun(*args, **kwargs)
    return time.process_time() - start


def main(argv=None) -> int:
    """Measure and print; exit 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trials", nargs="?", default=str(EXAMPLES))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--limit", type=int, default=0, help="only the first N trials")
    args = parser.parse_args(argv)

    from pipeline.settings import load_settings
    from pipeline.trial import find_trials
    from pipeline.workflow.process import process_trial

    settings = load_settings()
    trials = find_trials(args.trials)
    if args.limit:
        trials = trials[: args.limit]
    print(f"{processor_name()}, {os.cpu_count()} cores, load {os.getloadavg()}")
    process_trial(trials[0], settings=settings, fits=True)  # warm-up: compile or load caches
    plain, fitted, accepted = [], [], 0
    for trial in trials:
        try:
            result = process_trial(trial, settings=settings, fits=True)
        except Exception as exc:  # a trial that fails is not timed
            print(f"  {trial.name}: skipped ({exc})")
            continue
        accepted += bool(result.trial["accepted"])
        a, b = [], []
        for _ in range(args.repeats):
            a.append(_cpu(process_trial, trial, settings=settings))
            b.append(_cpu(process_trial, trial, settings=settings, fits=True))
        plain.append(statistics.median(a))
        fitted.append(statistics.median(b))
    n = len(plain)
    total_plain, total_fitted = sum(plain), sum(fitted)
    print(f"{n} trials ({accepted} accepted), medians of {args.repeats} per trial, CPU s:")
    print(f"  processing             {total_plain:8.2f} s  ({total_plain / n:.3f} s per trial)")
    print(f"  processing + fits      {total_fitted:8.2f} s  ({total_fitted / n:.3f} s per trial)")
    added = total_fitted - total_plain
    print(f"  added by the fits      {added:8.2f} s  ({added / max(accepted, 1):.3f} s per accepted trial)")  # fmt: skip
    print(f"  ratio                  {total_fitted / total_plain:8.2f}x")
    print(f"load {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
