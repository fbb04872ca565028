"""Benchmark of the main job ``groundrun run``: cold and warm, with and without check figures.

*Cold* is the first run after a fresh install: numba's cache is empty (``NUMBA_CACHE_DIR``
points at a new empty folder for every cold run, so nothing compiled by an earlier run or
by the checkout's ``__pycache__`` is reused). *Warm* runs share one cache folder per
checkout that a first, untimed run filled. Every case (checkout x variant x cold/warm x
figures/no figures) runs ``--repeats`` times, the cases interleaved within each repeat so
that a change of the machine's load hits them alike; the medians are printed with the
1-minute load average before each run (other processes on the machine slow every figure
here).

Checkouts: ``--root`` (repeatable; default this one) compares, say, main and a branch side
by side in one run. Variants: ``--variant default`` (the run as a user starts it) and
``--variant no-background-solver`` (``groundrun run --no-background-solver``: the overlay's
solver compiled or loaded and run in the main process after the statistics; skipped for a
checkout without the option).

The trials are the bundled examples (``--examples``, the README's first command) or
``--n`` synthetic trials written by ``groundrun synth`` first (not timed). Targets on a
2-core machine: the bundled examples cold <= 20 s; 125 synthetic trials without figures
<= 60 s warm; check figures <= 0.15 s per trial ((with - without) / trials).

Usage::

    .venv/bin/python benchmarks/bench_run.py --examples --repeats 2
    .venv/bin/python benchmarks/bench_run.py --examples --repeats 2 --root /work/main --root .
    .venv/bin/python benchmarks/bench_run.py --examples --variant default --variant no-background-solver
    .venv/bin/python benchmarks/bench_run.py --n 125 --warm-only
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
VARIANTS = {"default": [], "no-background-solver": ["--no-background-solver"]}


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


def has_option(root: Path, option: str) -> bool:
    """Whether ``groundrun run`` of the checkout ``root`` knows ``option``."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    shown = subprocess.run(
        [sys.executable, "-m", "pipeline", "run", "--help"],
        capture_output=True,
        text=True,
        env=env,
        cwd=os.sep,
    )
    return option in shown.stdout


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--n", type=int, default=125, help="synthetic trials (without --examples)")
    parser.add_argument("--examples", action="store_true", help="the bundled examples/trials")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--warm-only", action="store_true", help="skip the cold runs")
    parser.add_argument("--cold-only", action="store_true", help="skip the warm runs")
    parser.add_argument(
        "--no-figures-only", action="store_true", help="only runs with --no-check-figures"
    )
    parser.add_argument(
        "--after-warmup",
        action="store_true",
        help="also the README's first run: `groundrun warmup` into an empty cache (timed apart), then run",
    )
    parser.add_argument(
        "--root",
        type=Path,
        action="append",
        help="checkout whose pipeline runs (repeatable, compared side by side; default: this one)",
    )
    parser.add_argument(
        "--variant",
        choices=sorted(VARIANTS),
        action="append",
        help="how `groundrun run` is started (repeatable; default: default)",
    )
    args = parser.parse_args()
    roots = [root.resolve() for root in (args.root or [REPO])]
    variants = args.variant or ["default"]
    groundrun = [sys.executable, "-m", "pipeline"]
    print(
        f"processor: {processor_name()}; {os.cpu_count()} cores; python {platform.python_version()}",
        flush=True,
    )
    temperatures = (
        ("warm",) if args.warm_only else ("cold",) if args.cold_only else ("cold", "warm")
    )
    if args.after_warmup:
        temperatures = (*temperatures, "after-warmup")
    figure_cases = (False,) if args.no_figures_only else (False, True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trials_of = {}
        for index, root in enumerate(roots):
            env = {**os.environ, "PYTHONPATH": str(root)}
            if args.examples:
                trials_of[root] = root / "examples" / "trials"
            elif index == 0:
                trials = tmp / "trials"
                seconds, _ = timed(
                    [*groundrun, "synth", "--n", str(args.n), "--seed", "2013", "--out", str(trials)],
                    env,
                )  # fmt: skip
                print(f"synth {args.n} trials: {seconds:.1f} s (not timed)")
            if not args.examples:
                trials_of[root] = tmp / "trials"
        n_trials = sum(1 for _ in trials_of[roots[0]].glob("*/trial.json"))
        cases: dict[tuple, list[tuple[float, float]]] = {}
        for index, root in enumerate(roots):
            usable = [v for v in variants if not VARIANTS[v] or has_option(root, VARIANTS[v][0])]
            for variant in sorted(set(variants) - set(usable)):
                print(f"{root}: no variant {variant} (its `groundrun run` has no such option)")
            for temperature in temperatures:
                for variant in usable:
                    for figures in figure_cases:
                        cases[(index, variant, temperature, figures)] = []
            if "warm" in temperatures:
                env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(tmp / f"warm-{index}")}  # fmt: skip
                run = [*groundrun, "run", str(trials_of[root]), "--quiet"]
                timed([*run, "--out", str(tmp / f"fill-{index}")], env)
        warmups = []
        for repeat in range(args.repeats):
            for (index, variant, temperature, figures), times in cases.items():
                root = roots[index]
                cache = (
                    tmp / f"warm-{index}"
                    if temperature == "warm"
                    else tmp / f"{temperature}-{index}-{variant}-{figures}-{repeat}"
                )
                env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(cache)}
                if temperature == "after-warmup":
                    # the README's set-up: `groundrun warmup` into an empty cache, then the run
                    warmups.append(timed([*groundrun, "warmup", "--quiet"], env))
                out = tmp / f"out-{index}-{variant}-{temperature}-{figures}-{repeat}"
                command = [
                    *groundrun, "run", str(trials_of[root]), "--quiet", "--out", str(out),
                    *VARIANTS[variant], *([] if figures else ["--no-check-figures"]),
                ]  # fmt: skip
                times.append(timed(command, env))
                wall, load = times[-1]
                label = "with check figures" if figures else "no check figures"
                print(f"  run {repeat + 1}: checkout {index} {temperature} {variant} {label}: "
                      f"{wall:.1f} s (1-min load {load:.1f})", flush=True)  # fmt: skip
        print(f"groundrun run on {n_trials} trials, median over {args.repeats} run(s):")
        for index, root in enumerate(roots):
            print(f"  checkout {index}: {root}")
            for (i, variant, temperature, figures), times in cases.items():
                if i != index:
                    continue
                walls = [t for t, _ in times]
                loads = ", ".join(f"{load:.1f}" for _, load in times)
                label = "with check figures" if figures else "no check figures"
                print(
                    f"    {temperature:4s} {variant:20s} {label:19s} {statistics.median(walls):7.1f} s "
                    f"wall (runs: {', '.join(f'{w:.1f}' for w in walls)}; 1-min load at start: {loads})"
                )  # fmt: skip
            for temperature in temperatures:
                for variant in variants:
                    with_f = cases.get((index, variant, temperature, True))
                    without = cases.get((index, variant, temperature, False))
                    if with_f and without:
                        per_trial = (
                            statistics.median(t for t, _ in with_f)
                            - statistics.median(t for t, _ in without)
                        ) / n_trials
                        print(f"    {temperature} {variant} check figures: {per_trial:.3f} s per trial")  # fmt: skip
        if warmups:
            loads = ", ".join(f"{load:.1f}" for _, load in warmups)
            print(f"  groundrun warmup into an empty cache: {statistics.median(t for t, _ in warmups):.1f} s "
                  f"median (1-min load average at start: {loads})")  # fmt: skip


if __name__ == "__main__":
    main()
