"""Benchmark of one trial's check figure (``check_figure_png``, what a batch worker draws).

The trials are processed once, by this checkout, and their rows, steps, series (and with
``--fits`` the fits) are handed to one child process per ``--root``; each child draws every
figure ``--repeats`` times in one process, as a worker does, after one untimed figure (the
imports and matplotlib's font cache). The roots run interleaved, round by round, so that a
before/after comparison sees the same load; the median seconds per figure (wall, and the
process's CPU time, which other processes on a shared machine disturb less) and the ratios
to the first root are printed with the 1-minute load average of each round.

A worker's figures reuse what earlier ones rasterized (texts, in this checkout), so the
first drawing of each trial in its process, as in a batch of distinct trials, is reported
apart (its CPU median; with ``--n`` trials, many of them).

Besides the trials as processed, each set holds a *rejected* copy of the first trial with
warnings and diagnostics (the red text under the figure), so that the longest figure is timed
too. ``--profile`` prints a cProfile of the figures of the first root instead; ``--png DIR``
writes each root's figures there, to look at.

Target: <= 0.15 s per trial on a 2-core machine (``bench_run.py`` measures the same cost end
to end, as (with - without figures) / trials).

Usage::

    .venv/bin/python benchmarks/bench_check_figures.py [--n 24] [--fits] [--repeats 5]
    .venv/bin/python benchmarks/bench_check_figures.py --root /path/to/main --root .  # before/after
    .venv/bin/python benchmarks/bench_check_figures.py --profile
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _machine import processor_name

REPO = Path(__file__).resolve().parent.parent
GRAVITY_KEY = ("com", "gravity_m_s2")


def _rejected_with_warnings(figure: dict) -> dict:
    import pandas as pd

    trial = pd.Series(figure["trial"]).copy()
    trial["trial_id"] = f"{trial['trial_id']}-rejected"
    trial["accepted"] = False
    trial["reject_reasons"] = "phase shift Ep-Ek 61.2 deg > 45 deg; |GRF_x| at mid-stance 0.21 BW > 0.1 BW"  # fmt: skip
    trial["warnings"] = "; ".join(
        f"plate {p}: force baseline drift {0.012 * p:.3f} N over the trial, above 0.01 N"
        for p in (1, 2)
    )
    trial["diagnostic_warnings"] = "; ".join(
        f"plate {p}: CoP outside the plate for {3 * p} ms (grf_point_along_m, {p} other)"
        for p in (1, 2, 3)
    )
    return {**figure, "trial": trial}


def prepare(n: int | None, fits: bool, folder: Path) -> Path:
    """Process the trials with this checkout and pickle each figure's inputs; their file."""
    import pandas as pd

    sys.path.insert(0, str(REPO))
    from pipeline.settings import load_settings
    from pipeline.workflow.batch import process_trials

    if n:
        trials = folder / "trials"
        subprocess.run(
            [sys.executable, "-m", "pipeline", "synth", "--n", str(n), "--seed", "2013",
             "--out", str(trials)],
            check=True, cwd=os.sep, env={**os.environ, "PYTHONPATH": str(REPO)},
        )  # fmt: skip
    else:
        trials = REPO / "examples" / "trials"
    trial_dirs = sorted(p.parent for p in trials.glob("*/trial.json"))
    settings = load_settings()
    result = process_trials(
        trial_dirs, settings=settings, backend="pool", progress=False, fits=fits
    )
    figures = []
    for row in result.trials.itertuples(index=False):
        trial = pd.Series(row._asdict())
        trial_id = trial["trial_id"]
        figure = {
            "trial": trial,
            "steps": result.steps[result.steps["trial_id"] == trial_id],
            "series": result.series[trial_id],
        }
        if result.fits is not None:
            figure["fits"] = result.fits[result.fits["trial_id"] == trial_id]
            figure["fit_curves"] = (result.fit_series or {}).get(trial_id)
        figures.append(figure)
    figures.append(_rejected_with_warnings(figures[0]))
    path = folder / "figures.pickle"
    gravity = float(settings[GRAVITY_KEY[0]][GRAVITY_KEY[1]])
    path.write_bytes(pickle.dumps({"gravity": gravity, "figures": figures}))
    return path


def child(inputs: Path, repeats: int, profile: bool, png: Path | None) -> None:
    """Draw every figure ``repeats`` times; print the seconds of each as JSON."""
    import time

    from pipeline.workflow.figures import check_figure_png

    data = pickle.loads(inputs.read_bytes())
    gravity, figures = data["gravity"], data["figures"]

    def draw(figure):
        return check_figure_png(
            figure["trial"], figure["steps"], figure["series"], gravity_m_s2=gravity,
            fits=figure.get("fits"), fit_curves=figure.get("fit_curves"),
        )  # fmt: skip

    draw(figures[0])  # imports, font cache
    if profile:
        import cProfile
        import pstats

        profiler = cProfile.Profile()
        profiler.enable()
        for figure in figures * repeats:
            draw(figure)
        profiler.disable()
        stats = pstats.Stats(profiler, stream=sys.stderr)
        stats.sort_stats("cumulative").print_stats(45)
        stats.sort_stats("tottime").print_stats(25)
    seconds, cpu_seconds = [], []  # the first drawing of each figure first, then the others
    for _ in range(repeats):
        for figure in figures:
            start, cpu_start = time.perf_counter(), time.process_time()
            drawn = draw(figure)
            seconds.append(time.perf_counter() - start)
            cpu_seconds.append(time.process_time() - cpu_start)
            if png is not None:
                png.mkdir(parents=True, exist_ok=True)
                (png / f"{figure['trial']['trial_id']}.png").write_bytes(drawn)
    print(json.dumps({"seconds": seconds, "cpu_seconds": cpu_seconds, "first": len(figures), "bytes": len(drawn)}))  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--n", type=int, help="synthetic trials (default: the bundled examples)")
    parser.add_argument("--fits", action="store_true", help="with the fitted-GRF layer")
    parser.add_argument("--repeats", type=int, default=5, help="figures of each trial per round")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds per root")
    parser.add_argument("--root", type=Path, action="append", help="checkout(s) to compare")
    parser.add_argument("--profile", action="store_true", help="cProfile the first root")
    parser.add_argument("--png", type=Path, help="write each root's figures to PNG/<n>/")
    parser.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child, args.repeats, args.profile, args.png)
        return
    roots = [r.resolve() for r in (args.root or [REPO])]
    print(f"processor: {processor_name()}; load average {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        inputs = prepare(args.n, args.fits, Path(tmp))
        n_figures = len(pickle.loads(inputs.read_bytes())["figures"])
        seconds: dict[Path, list[float]] = {root: [] for root in roots}
        cpu_seconds: dict[Path, list[float]] = {root: [] for root in roots}
        first_cpu_seconds: dict[Path, list[float]] = {root: [] for root in roots}
        loads = []
        rounds = 1 if args.profile else args.rounds
        for _ in range(rounds):
            loads.append(os.getloadavg()[0])
            for i, root in enumerate(roots):
                command = [sys.executable, __file__, "--child", str(inputs), "--repeats", str(args.repeats)]  # fmt: skip
                if args.profile and i == 0:
                    command.append("--profile")
                if args.png:
                    command += ["--png", str(args.png / str(i))]
                done = subprocess.run(
                    command, capture_output=True, text=True, check=False,
                    env={**os.environ, "PYTHONPATH": str(root)}, cwd=os.sep,
                )  # fmt: skip
                if done.returncode:
                    raise SystemExit(f"{root}: {done.stderr}")
                if args.profile and i == 0:
                    print(done.stderr)
                timings = json.loads(done.stdout.splitlines()[-1])
                seconds[root] += timings["seconds"]
                cpu_seconds[root] += timings["cpu_seconds"]
                first_cpu_seconds[root] += timings["cpu_seconds"][: timings["first"]]
    kind = "with the fits" if args.fits else "without fits"
    print(f"{n_figures} figures ({kind}, one rejected with warnings) x {args.repeats} x {rounds} "
          f"round(s); 1-min load average per round: {', '.join(f'{x:.1f}' for x in loads)}")  # fmt: skip
    first = statistics.median(seconds[roots[0]])
    first_cpu = statistics.median(cpu_seconds[roots[0]])
    for root in roots:
        median, cpu = statistics.median(seconds[root]), statistics.median(cpu_seconds[root])
        print(f"  {root}: {median:.3f} s per figure (median; CPU {cpu:.3f} s), "
              f"{first / median:.2f}x the first (CPU {first_cpu / cpu:.2f}x); the first drawing "
              f"of each trial in a process, as in a batch: CPU {statistics.median(first_cpu_seconds[root]):.3f} s")  # fmt: skip


if __name__ == "__main__":
    main()
