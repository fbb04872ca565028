"""Benchmark of the Monte Carlo intervals (``groundrun run --uncertainty N``): coverage and time.

*Coverage*: ``--n`` synthetic trials (``groundrun synth``, default noise) are each given a
trial-description error drawn from the same ``[uncertainty]`` priors the intervals use (the
kinematic CoM's offset and drift, the stated body mass:
:func:`pipeline.workflow.uncertainty.description_error`); the landmark and force noise are
the generator's own, which the Monte Carlo measures from the DLT residuals and the unloaded
plates. For every trial the point estimate and ``--draws`` draws are computed, and the
table gives, per parameter, the share of trials whose 95 % interval holds the truth of
``truth.json`` (target 90-99 %), the median interval width and the median error.

*Time*: ``groundrun run TRIALS --uncertainty 200`` on ``--time-trials`` synthetic trials
(the paper's 18) against the same run without ``--uncertainty``, ``--repeats`` times
interleaved; medians, the difference (the Monte Carlo's cost) and the 1-minute load
average before each run. Target: 18 trials x 200 draws <= 60 s on 2 cores.

Usage::

    .venv/bin/python benchmarks/bench_uncertainty.py --coverage --n 100 --draws 200
    .venv/bin/python benchmarks/bench_uncertainty.py --timing --time-trials 18 --repeats 3
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from _machine import processor_name

REPO = Path(__file__).resolve().parent.parent
GROUNDRUN = [sys.executable, "-m", "pipeline"]
SEED = 16


def synth(n: int, out: Path) -> list[Path]:
    subprocess.run([*GROUNDRUN, "synth", "--n", str(n), "--seed", str(SEED), "--out", str(out)], check=True, capture_output=True)  # fmt: skip
    return sorted(p for p in out.iterdir() if (p / "trial.json").is_file())


def covered(trial_dir: str, draws: int) -> list[dict]:
    """One trial of the coverage study: a row per parameter with its truth and interval."""
    from pipeline.settings import load_settings
    from pipeline.trial import load_trial
    from pipeline.workflow.load import load_synchronized
    from pipeline.workflow.process import process_signals, trial_meta
    from pipeline.workflow.uncertainty import description_error, trial_uncertainty

    settings = load_settings()
    trial = load_trial(trial_dir)
    synced = load_synchronized(trial, settings, warnings=[])
    meta = trial_meta(trial, settings)
    offset, mass_error = description_error(
        synced.kinematics.time, trial_id=meta.trial_id, settings=settings, seed=SEED
    )
    meta = replace(meta, body_mass_kg=meta.body_mass_kg + mass_error)
    point = process_signals(
        synced.forces, synced.kinematics, meta, settings=settings, com_offset_m=offset
    )
    mc = trial_uncertainty(
        synced.forces, synced.kinematics, meta, point, settings=settings,
        n_draws=draws, seed=int(settings["uncertainty"]["seed"]), com_offset_m=offset,
    )  # fmt: skip
    truth = json.loads((Path(trial_dir) / "truth.json").read_text())
    true_values = {(0, k): truth["trial"][k] for k in ("alpha0_deg", "phi0_deg")}
    for stance in truth["stances"]:
        for k in ("k_hat", "psi", "gr"):
            true_values[(int(stance["step"]), k)] = stance[k]
    rows = []
    for row in mc.summary.itertuples():
        key = (int(row.step), row.parameter)
        if key not in true_values:
            continue
        rows.append(
            {
                "trial_id": meta.trial_id,
                "parameter": row.parameter,
                "truth": true_values[key],
                "estimate": row.estimate,
                "ci_low": row.ci_low,
                "ci_high": row.ci_high,
                "n_failed": row.n_failed,
            }
        )
    return rows


def coverage(n: int, draws: int, workers: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        trials = synth(n, Path(tmp) / "trials")
        start = time.perf_counter()
        with cf.ProcessPoolExecutor(workers) as pool:
            results = list(pool.map(covered, [str(t) for t in trials], [draws] * len(trials)))
        elapsed = time.perf_counter() - start
    table = pd.DataFrame([r for rows in results for r in rows])
    table["inside"] = (table["ci_low"] <= table["truth"]) & (table["truth"] <= table["ci_high"])
    table["width"] = table["ci_high"] - table["ci_low"]
    table["error"] = (table["estimate"] - table["truth"]).abs()
    summary = table.groupby("parameter").agg(
        cases=("inside", "size"),
        coverage=("inside", "mean"),
        median_width=("width", "median"),
        median_abs_error=("error", "median"),
        failed_draws=("n_failed", "sum"),
    )
    print(f"coverage of the 95 % intervals: {n} synthetic trials (seed {SEED}), {draws} draws each, {workers} workers")  # fmt: skip
    print(summary.to_string(float_format=lambda v: f"{v:.4g}"))
    print(f"all parameters: {table['inside'].mean():.3f} of {len(table)}; {elapsed:.0f} s")
    print(f"load average {os.getloadavg()}")


def timed(command: list[str]) -> tuple[float, float]:
    load = os.getloadavg()[0]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode not in (0, 1):
        raise SystemExit(done.stderr)
    return time.perf_counter() - start, load


def timing(n: int, draws: int, repeats: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        trials = Path(tmp) / "trials"
        synth(n, trials)
        base = [*GROUNDRUN, "run", str(trials), "--quiet", "--no-check-figures", "--processes", "2"]
        cases = {"without": [], f"--uncertainty {draws}": []}
        timed([*base, "--out", str(Path(tmp) / "warm")])  # compiles and caches the solver
        for _ in range(repeats):
            for name in cases:
                extra = [] if name == "without" else ["--uncertainty", str(draws)]
                cases[name].append(timed([*base, *extra, "--out", str(Path(tmp) / "out"), "--force"]))  # fmt: skip
    print(
        f"groundrun run, {n} synthetic trials, 2 processes, {repeats} repeats; {processor_name()}"
    )
    medians = {}
    for name, runs in cases.items():
        medians[name] = statistics.median(t for t, _ in runs)
        loads = ", ".join(f"{load:.1f}" for _, load in runs)
        print(f"  {name:>18}: median {medians[name]:.1f} s (runs {', '.join(f'{t:.1f}' for t, _ in runs)}; load {loads})")  # fmt: skip
    cost = medians[f"--uncertainty {draws}"] - medians["without"]
    print(f"  Monte Carlo: {cost:.1f} s for {n} x {draws} draws ({1e3 * cost / (n * draws):.1f} ms per draw)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--coverage", action="store_true")
    parser.add_argument("--timing", action="store_true")
    parser.add_argument("--n", type=int, default=100, help="coverage: synthetic trials")
    parser.add_argument("--draws", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--time-trials", type=int, default=18)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    os.chdir(REPO)
    if args.coverage:
        coverage(args.n, args.draws, args.workers)
    if args.timing:
        timing(args.time_trials, args.draws, args.repeats)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
