"""Benchmark of the steps-to-fall experiment: every periodic point of a 24³ map, both orders.

Run from the repository root::

    .venv/bin/python benchmarks/bench_perturb.py                       # 24³, 2 workers, 3 repeats
    .venv/bin/python benchmarks/bench_perturb.py --map MAP.nc           # an existing map (groundrun map)
    .venv/bin/python benchmarks/bench_perturb.py --n 12 --repeats 1     # quick look
    .venv/bin/python benchmarks/bench_perturb.py --rules                # also the rule-sensitivity table

What is measured (medians over ``--repeats`` runs):

- ``map``: when no ``--map`` is given, the fixed-aperture map of fixed points over the
  paper's domain (k̂ 2–10, φ0 45–80°, Ê 1.5–15, n³) is made once with the scan engine's
  ``fixed-point`` evaluator (not timed as part of the target).
- ``scan wall``: :func:`pipeline.perturb.map_scan.perturbation_scan` over that map on the
  local process pool with ``--workers`` workers, both orders, h = 0.1·l̂0, a fresh scan
  directory each time: everything from pool start-up to the NetCDF written. Target
  <= 120 s on a 2-core machine.
- ``in-process``: the evaluator called on all points in this process (one core): the
  pure cost of the runs, and the cost per run.

The kernels are compiled (numba, cached on disk) before any timing.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from _machine import processor_name  # noqa: E402

from pipeline.perturb.map_scan import perturbation_options, perturbation_scan  # noqa: E402
from pipeline.perturb.scan_eval import evaluate_chunk  # noqa: E402
from pipeline.scan import load_scan, make_grid, resolve_evaluator, run_scan, scan_metadata  # noqa: E402
from pipeline.settings import load_settings  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--map", type=Path, default=None, help="an existing map (default: make one)"
    )
    parser.add_argument("--n", type=int, default=24, help="points per axis of the map made here")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--height", type=float, default=0.1)
    parser.add_argument("--rules", action="store_true", help="print the rule-sensitivity table too")
    args = parser.parse_args()
    settings = load_settings()
    work = Path(tempfile.mkdtemp(prefix="bench_perturb_"))
    try:
        if args.map is None:
            grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=args.n)
            spec = resolve_evaluator("fixed-point", settings=settings)
            began = time.perf_counter()
            map_file = run_scan(
                grid,
                spec,
                out=work / "map.nc",
                settings=settings,
                workers=args.workers,
                progress=False,
            ).out
            print(
                f"map {args.n}³ made in {time.perf_counter() - began:.1f} s (fixed-point evaluator)"
            )
        else:
            map_file = args.map
        ds = load_scan(map_file)
        grid = scan_metadata(ds)["grid"]
        n_periodic = int((ds["status"].values == "ok").sum()) if "status" in ds else -1
        print(f"processor: {processor_name()}; map {grid.shape}, {n_periodic} periodic points")
        options = perturbation_options(map_file, settings, height_fraction=args.height)
        points = grid.points()
        evaluate_chunk(points[:50], policy=grid.policy, options=options)  # compile / load caches
        walls = []
        for repeat in range(args.repeats):
            out = work / f"perturb{repeat}.nc"
            began = time.perf_counter()
            report = perturbation_scan(
                map_file, out=out, settings=settings, height_fraction=args.height,
                workers=args.workers, backend="pool", progress=False,
            )  # fmt: skip
            walls.append(time.perf_counter() - began)
            print(f"  repeat {repeat + 1}: scan wall {walls[-1]:.1f} s ({report.n_chunks} chunks)")
        began = time.perf_counter()
        evaluate_chunk(points, policy=grid.policy, options=options)
        in_process = time.perf_counter() - began
        runs = 2 * max(n_periodic, 1)
        print(
            f"scan wall (pool, {args.workers} workers, both orders, h = {args.height:g} l0): median "
            f"{statistics.median(walls):.1f} s over {args.repeats} (target <= 120 s)"
        )
        print(
            f"in-process, one core: {in_process:.1f} s, {1e3 * in_process / runs:.2f} ms per run ({runs} runs)"
        )
        if args.rules:
            from pipeline.perturb.sensitivity import rule_sensitivity, sensitivity_table

            print(
                sensitivity_table(
                    rule_sensitivity(map_file, settings=settings, height_fraction=args.height)
                )
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
