"""Benchmark of the main job: 125 synthetic trials through ``groundrun run``.

Target: <= 60 s wall on a 2-core machine without the per-trial check
figures (``--no-check-figures``); the time with them is reported too. The trials
are written by ``groundrun synth`` into a temporary folder first (not timed).

Usage::

    .venv/bin/python benchmarks/bench_run.py [--n 125] [--repeats 1]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import processor_name


def timed(command: list[str]) -> float:
    start = time.perf_counter()
    completed = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if completed.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(command)} failed:\n{completed.stderr}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--n", type=int, default=125)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    groundrun = [sys.executable, "-m", "pipeline"]
    print(f"processor: {processor_name()}; python {platform.python_version()}")
    with tempfile.TemporaryDirectory() as tmp:
        trials = Path(tmp) / "trials"
        t_synth = timed(
            [*groundrun, "synth", "--n", str(args.n), "--seed", "2013", "--out", str(trials)]
        )
        print(f"synth {args.n} trials: {t_synth:.1f} s (not part of the target)")
        without, with_figures = [], []
        for repeat in range(args.repeats):
            without.append(
                timed(
                    [
                        *groundrun,
                        "run",
                        str(trials),
                        "--out",
                        str(Path(tmp) / f"r{repeat}"),
                        "--no-check-figures",
                        "--quiet",
                    ]
                )
            )
            with_figures.append(
                timed(
                    [
                        *groundrun,
                        "run",
                        str(trials),
                        "--out",
                        str(Path(tmp) / f"f{repeat}"),
                        "--quiet",
                    ]
                )
            )
        print(
            f"groundrun run, {args.n} trials, no check figures: median {statistics.median(without):.1f} s wall "
            f"(target <= 60 s) over {len(without)} run(s)"
        )
        print(
            f"groundrun run, {args.n} trials, with check figures: median {statistics.median(with_figures):.1f} s wall"
        )


if __name__ == "__main__":
    main()
