"""Benchmark of the periodic-solution maps: 24³ and 100³ fixed-aperture scans.

Measures the ``periodic`` evaluator (existence, fixed point, DP, eigenvalues and stability at
every point, plus the fixed-attack linearisation on every orbit) on the paper's domain
(k̂ 2–10, φ0 45–80°, Ê 1.5–15), after compilation and without process start-up: a pool of
worker processes is started and warmed (each compiles/loads the kernels on a small chunk)
before the clock runs; then the grid's chunks (``[scan] chunk_points``) are mapped onto the
pool, as the scan engine does. Medians over ``--repeat`` runs.

Usage::

    .venv/bin/python benchmarks/bench_maps.py                 # 24³ exhaustive, 100³ extrapolated
    .venv/bin/python benchmarks/bench_maps.py --search both   # also the paper's seeding
    .venv/bin/python benchmarks/bench_maps.py --full-100      # the whole 100³ once
    .venv/bin/python benchmarks/bench_maps.py --check-dense 400  # 24 samples vs 400: same solutions?
    .venv/bin/python benchmarks/bench_maps.py --end-to-end 100 --root /path/to/main  # groundrun map, both trees

``--end-to-end N`` times the whole command ``groundrun map --n N --out FILE`` (process start-up,
scan, NetCDF assembly, summary) with this checkout's default search, and with ``--root`` also
that checkout's, interleaved (``--e2e-search`` for both), medians over ``--repeat`` and the ratio.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from _machine import processor_name

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def grid_points(n: int) -> np.ndarray:
    from pipeline.scan import make_grid

    return make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=n).points()


def _evaluate(points: np.ndarray, options: dict) -> dict:
    from pipeline.maps.periodic import evaluate_chunk

    return evaluate_chunk(points, policy="aperture", options=options)


def _warm(options: dict) -> int:
    _evaluate(grid_points(3)[:8], options)
    return os.getpid()


def run_grid(
    pool: cf.Executor, points: np.ndarray, options: dict, chunk: int
) -> tuple[float, dict]:
    began = time.perf_counter()
    parts = list(pool.map(_evaluate, [points[i : i + chunk] for i in range(0, len(points), chunk)], [options] * ((len(points) + chunk - 1) // chunk)))  # fmt: skip
    seconds = time.perf_counter() - began
    merged = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
    return seconds, merged


def end_to_end(args) -> int:
    """``groundrun map --n N`` as a user runs it, in this checkout and ``--root``, interleaved."""
    import subprocess
    import tempfile

    roots = {"this": Path(__file__).resolve().parent.parent}
    if args.root is not None:
        roots["root"] = args.root.resolve()
    times = {name: [] for name in roots}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(args.repeat):
            for name, root in roots.items():
                out = Path(tmp) / f"{name}-{repeat}.nc"
                command = [sys.executable, "-m", "pipeline", "map", "--n", str(args.end_to_end),
                           "--out", str(out), "--quiet"]  # fmt: skip
                if args.e2e_search:
                    command += ["--search", args.e2e_search]
                load = os.getloadavg()[0]
                began = time.perf_counter()
                # from a neutral folder: `python -m` puts the working folder first on sys.path,
                # ahead of PYTHONPATH, so run from a checkout it would import that checkout
                done = subprocess.run(command, env={**os.environ, "PYTHONPATH": str(root)}, cwd=tmp, capture_output=True, text=True)  # fmt: skip
                seconds = time.perf_counter() - began
                if done.returncode:
                    raise SystemExit(done.stderr)
                times[name].append((seconds, load))
                print(f"{name} ({root}): {seconds:.1f} s wall, load average {load:.1f} at start", flush=True)  # fmt: skip
                out.unlink()
    medians = {name: statistics.median(t for t, _ in v) for name, v in times.items()}
    for name, median in medians.items():
        print(f"groundrun map --n {args.end_to_end}, {name}: median {median:.1f} s = {median / 60:.2f} min over {args.repeat}")  # fmt: skip
    if "root" in medians:
        print(f"ratio this / root: {medians['this'] / medians['root']:.3f}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--search", choices=("exhaustive", "both", "paper"), default="exhaustive")
    parser.add_argument(
        "--slice-points",
        type=int,
        default=20000,
        help="random 100³ points timed for the extrapolation",
    )
    parser.add_argument("--full-100", action="store_true", help="time the whole 100³ grid once")
    parser.add_argument(
        "--check-dense",
        type=int,
        default=0,
        metavar="N",
        help="compare the 24³ result with N residual samples",
    )
    parser.add_argument("--end-to-end", type=int, default=0, metavar="N",
                        help="time `groundrun map --n N` end to end instead")  # fmt: skip
    parser.add_argument("--root", type=Path, default=None, help="another checkout, side by side")
    parser.add_argument("--e2e-search", default=None, help="--search for both end-to-end runs")
    args = parser.parse_args(argv)
    if args.end_to_end:
        return end_to_end(args)

    from pipeline.maps.periodic import default_options
    from pipeline.settings import default_settings

    chunk = int(default_settings()["scan"]["chunk_points"])
    options = default_options()
    options["maps"]["search"] = args.search
    print(f"processor: {processor_name()} ({os.cpu_count()} logical cores); workers: {args.workers}; "
          f"search: {args.search}; residual_samples: {options['maps']['residual_samples']}; chunk_points: {chunk}")  # fmt: skip
    print("note: timings taken on a shared machine are upper bounds; the load average now is "
          f"{os.getloadavg()[0]:.2f}")  # fmt: skip
    ctx = multiprocessing.get_context("forkserver")
    with cf.ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
        pids = set(pool.map(_warm, [options] * (4 * args.workers)))
        print(f"warmed {len(pids)} worker processes (compilation / cache load excluded)")
        pts24 = grid_points(24)
        times = []
        for _ in range(args.repeat):
            seconds, out24 = run_grid(pool, pts24, options, chunk)
            times.append(seconds)
        med24 = statistics.median(times)
        n_per = int(out24["exists"].sum())
        print(f"24³ = {len(pts24)} points: median {med24:.2f} s wall over {args.repeat} runs "
              f"({', '.join(f'{t:.2f}' for t in times)}); target <= 10 s; periodic {n_per} "
              f"({n_per / len(pts24):.3f}); paper seeding {int(out24['found_by_paper'].sum())}")  # fmt: skip
        rng = np.random.default_rng(5)
        pts100 = grid_points(100)
        sample = pts100[np.sort(rng.choice(len(pts100), size=min(args.slice_points, len(pts100)), replace=False))]  # fmt: skip
        seconds, _ = run_grid(pool, sample, options, chunk)
        estimate = seconds * len(pts100) / len(sample)
        print(f"100³: {len(sample)} random points of the grid in {seconds:.2f} s wall -> "
              f"extrapolated {estimate:.0f} s = {estimate / 60:.1f} min for 10⁶ points; target <= 10 min")  # fmt: skip
        if args.full_100:
            seconds, out100 = run_grid(pool, pts100, options, chunk)
            print(f"100³ measured: {seconds:.0f} s = {seconds / 60:.1f} min wall; periodic "
                  f"{int(out100['exists'].sum())} ({out100['exists'].mean():.4f})")  # fmt: skip
    if args.check_dense:
        from pipeline.maps.periodic import search_points

        dense_opts = default_options()
        # an independent reference: dense uniform samples, no fold search
        dense_opts["maps"].update(
            search="exhaustive",
            residual_samples=args.check_dense,
            sample_spacing="uniform",
            fold_iterations=0,
        )
        dense = search_points(pts24, policy="aperture", options=dense_opts)
        same = np.array_equal(dense["n_fixed_points"], out24["n_fixed_points"])
        both = dense["exists"] & out24["exists"]
        dy = (
            float(np.nanmax(np.abs(dense["y_hat"][both] - out24["y_hat"][both])))
            if both.any()
            else 0.0
        )
        print(f"dense check: {args.check_dense} samples find {int(dense['found_by_exhaustive'].sum())} periodic points, "
              f"{options['maps']['residual_samples']} samples {int(out24['found_by_exhaustive'].sum())}; "
              f"identical fixed-point counts at every point: {same}; max |dy*| {dy:.2g}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
