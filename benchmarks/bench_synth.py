"""Benchmark: ``groundrun synth`` writing 125 trials (target: <= 30 s on a 2-core machine).

Run: ``.venv/bin/python benchmarks/bench_synth.py [--repeats N] [--n 125] [--quick]``

Prints the processor, then
- the wall time of the whole command in a fresh process (``python -m pipeline synth --n N``:
  imports, the solver's cached compile, drawing, gait, skeleton, imaging, force signals, truth and
  writing), median over ``--repeats`` runs, with the CPU (user + system) time of the child;
- in one process after warm-up: the median time to build one trial in memory and to write it.
``--quick``: n = 25, one repeat.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import processor_name as _processor

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _command_run(n: int, seed: int) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "pipeline",
                "synth",
                "--n",
                str(n),
                "--seed",
                str(seed),
                "--out",
                out,
            ],
            cwd=ROOT,
            check=True,
            stdout=subprocess.DEVNULL,
        )
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _in_process(n: int) -> tuple[float, float]:
    from pipeline.settings import load_settings
    from pipeline.synth.trials import SynthOptions, build_trial, trial_rngs
    from pipeline.synth.writers import write_files

    settings = load_settings()
    options = SynthOptions()
    rngs = trial_rngs(99, n + 1)
    build_trial(rngs[0], trial_id="warm", animal_id="A", options=options, settings=settings)
    build_times, write_times = [], []
    with tempfile.TemporaryDirectory() as out:
        for i, rng in enumerate(rngs[1:]):
            t0 = time.perf_counter()
            trial = build_trial(
                rng, trial_id=f"T{i}", animal_id="A", options=options, settings=settings
            )
            t1 = time.perf_counter()
            write_files(Path(out) / trial.trial_id, trial.files)
            write_times.append(time.perf_counter() - t1)
            build_times.append(t1 - t0)
    return statistics.median(build_times), statistics.median(write_times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--n", type=int, default=125)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    n, repeats = (25, 1) if args.quick else (args.n, args.repeats)
    print(
        f"processor: {_processor()} ({os.cpu_count()} logical CPUs), python {platform.python_version()}"
    )
    runs = [_command_run(n, seed) for seed in range(1, repeats + 1)]
    walls = [w for w, _ in runs]
    cpus = [c for _, c in runs]
    print(f"groundrun synth --n {n}: median wall {statistics.median(walls):.2f} s over {repeats} run(s) "
          f"(min {min(walls):.2f}, max {max(walls):.2f}); child CPU median {statistics.median(cpus):.2f} s; target <= 30 s for 125")  # fmt: skip
    build, write = _in_process(min(n, 25))
    print(
        f"one trial in process (warm): build median {1000 * build:.1f} ms, write median {1000 * write:.1f} ms"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
