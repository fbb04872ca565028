"""Benchmark of the main job ``groundrun run``: cold and warm, with and without check figures.

*Cold* is the first run after a fresh install: numba's cache is empty (``NUMBA_CACHE_DIR``
points at a new empty folder for every cold run, so nothing compiled by an earlier run or
by the checkout's ``__pycache__`` is reused). *Warm* runs share one cache folder that a
first, untimed run filled. Each of the four cases (cold/warm x figures/no figures) runs
``--repeats`` times, interleaved, and the medians are printed with the 1-minute load
average before each run (other processes on the machine slow every figure here).

The trials are the bundled examples (``--examples``, the README's first command) or
``--n`` synthetic trials written by ``groundrun synth`` first (not timed). Targets on a
2-core machine: the bundled examples cold <= 20 s; 125 synthetic trials without figures
<= 60 s warm; check figures <= 0.15 s per trial ((with - without) / trials).

Usage::

    .venv/bin/python benchmarks/bench_run.py --examples [--repeats 3]
    .venv/bin/python benchmarks/bench_run.py --n 125 --warm-only
    .venv/bin/python benchmarks/bench_run.py --examples --root /path/to/other/checkout  # before/after
    .venv/bin/python benchmarks/bench_run.py --examples --after-warmup  # warmup, then the first run
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import processor_name

REPO = Path(__file__).resolve().parent.parent


def timed(command: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall seconds, 1-minute load average at the start) of one command.

    Run from the file system's root: ``python -m`` puts the working folder first on
    ``sys.path``, ahead of ``PYTHONPATH``, so started inside a checkout it would import
    that checkout whatever ``--root`` says.
    """
    load = os.getloadavg()[0]
    start = time.perf_counter()
    completed = subprocess.run(command, capture_output=True, text=True, env=env, cwd=os.sep)
    elapsed = time.perf_counter() - start
    if completed.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(command)} failed:\n{completed.stderr}")
    return elapsed, load


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--n", type=int, default=125, help="synthetic trials (without --examples)")
    parser.add_argument("--examples", action="store_true", help="the bundled examples/trials")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--warm-only", action="store_true", help="skip the cold runs")
    parser.add_argument(
        "--after-warmup",
        action="store_true",
        help="also the README's first run: `groundrun warmup` into an empty cache (timed apart), then run",
    )
    parser.add_argument(
        "--root", type=Path, default=REPO, help="checkout whose pipeline runs (default: this one)"
    )
    args = parser.parse_args()
    args.root = args.root.resolve()
    env = {**os.environ, "PYTHONPATH": str(args.root.resolve())}
    groundrun = [sys.executable, "-m", "pipeline"]
    print(f"processor: {processor_name()}; python {platform.python_version()}; root {args.root}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if args.examples:
            trials = args.root / "examples" / "trials"
            n_trials = sum(1 for _ in trials.glob("*/trial.json"))
        else:
            trials = tmp / "trials"
            n_trials = args.n
            seconds, _ = timed(
                [*groundrun, "synth", "--n", str(args.n), "--seed", "2013", "--out", str(trials)],
                env,
            )
            print(f"synth {args.n} trials: {seconds:.1f} s (not timed)")
        warm_cache = tmp / "warm-cache"
        run = [*groundrun, "run", str(trials), "--quiet"]
        timed([*run, "--out", str(tmp / "fill")], {**env, "NUMBA_CACHE_DIR": str(warm_cache)})
        cases = {}
        temperatures = ("warm",) if args.warm_only else ("cold", "warm")
        if args.after_warmup:
            temperatures = (*temperatures, "after-warmup")
        for temperature in temperatures:
            for figures in (False, True):
                cases[(temperature, figures)] = []
        warmups = []
        for repeat in range(args.repeats):
            for (temperature, figures), times in cases.items():
                cache = (
                    warm_cache
                    if temperature == "warm"
                    else tmp / f"{temperature}-{repeat}-{figures}"
                )
                if temperature == "after-warmup":
                    # the README's set-up: `groundrun warmup` into an empty cache, then the run
                    warmups.append(
                        timed(
                            [*groundrun, "warmup", "--quiet"],
                            {**env, "NUMBA_CACHE_DIR": str(cache)},
                        )
                    )
                out = tmp / f"{temperature}-{figures}-{repeat}"
                command = [*run, "--out", str(out), *([] if figures else ["--no-check-figures"])]
                times.append(timed(command, {**env, "NUMBA_CACHE_DIR": str(cache)}))
        print(f"groundrun run on {n_trials} trials, median over {args.repeats} run(s):")
        for (temperature, figures), times in cases.items():
            walls = [t for t, _ in times]
            loads = ", ".join(f"{load:.1f}" for _, load in times)
            label = "with check figures" if figures else "no check figures"
            print(
                f"  {temperature:4s} {label:19s} {statistics.median(walls):7.1f} s wall "
                f"(1-min load average at start: {loads})"
            )
        if warmups:
            loads = ", ".join(f"{load:.1f}" for _, load in warmups)
            print(f"  groundrun warmup into an empty cache: {statistics.median(t for t, _ in warmups):.1f} s "
                  f"median (1-min load average at start: {loads})")  # fmt: skip
        for temperature in temperatures:
            if (temperature, True) in cases:
                with_f = statistics.median(t for t, _ in cases[(temperature, True)])
                without = statistics.median(t for t, _ in cases[(temperature, False)])
                print(
                    f"  {temperature} check figures: {(with_f - without) / n_trials:.3f} s per trial"
                )


if __name__ == "__main__":
    main()
