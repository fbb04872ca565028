"""Benchmark: boundary curves by two-parameter continuation vs a grid of equal boundary resolution.

Run: ``.venv/bin/python benchmarks/bench_boundary_curves.py [--energy E | --gr G] [--n 24] [--repeats 3]``

On one (k̂, φ0) slice, in this process (no pool, so that both sides use one core):

1. the one-parameter sweep along the n×n grid's lines (:func:`pipeline.maps.boundary.trace_slice`,
   which includes its n×n grid search), once: it gives the seeds;
2. the curves (:func:`pipeline.maps.curves.trace_curves`), median wall time of ``--repeats``;
3. the curves' resolution: the median spacing of consecutive curve points in cells of the
   n-grid (max of |Δk̂|/Δk̂_cell and |Δφ0|/Δφ0_cell). A grid locates a boundary to one of its
   cells, so the grid with that cell size, n_eq = (n − 1)/spacing + 1 lines per axis, is the
   grid of equal boundary resolution (generous to the grid: the curve points are exact,
   1e-10, and the curve between them smooth);
4. that grid's exhaustive search (the grid method of the maps): its cost per point measured on
   a ``--sample-n``² grid (median of ``--repeats``) times n_eq² (the search is per point, so its
   time is linear in the points; a 500² search would take many minutes).

Printed: times, ratios, and the load averages before and after (the machine is shared).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from _machine import processor_name

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _median_wall(fn, repeats):
    times = []
    result = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--energy", type=float, default=None)
    where.add_argument("--gr", type=float, default=None)
    parser.add_argument("--n", type=int, default=24)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--sample-n", type=int, default=48, help="grid lines for the per-point cost"
    )
    args = parser.parse_args()
    from pipeline.maps.boundary import _grid_search, trace_slice
    from pipeline.maps.curves import trace_curves

    energy = args.energy if args.energy is not None or args.gr is not None else 9.717391304347826
    print(f"processor: {processor_name()}; load average before {os.getloadavg()}")
    trace_slice(energy if args.gr is None else math.nan, gr=args.gr, n=4)  # compile / warm
    t0 = time.perf_counter()
    sb = trace_slice(energy if args.gr is None else math.nan, gr=args.gr, n=args.n)
    t_sweep = time.perf_counter() - t0
    where = f"GR = {args.gr:g}" if args.gr is not None else f"Ê = {energy:.4g}"
    print(
        f"slice {where}, {args.n}x{args.n} grid: one-parameter sweep (its grid search included) "
        f"{t_sweep:.2f} s, {len(sb.points)} located events"
    )
    t_curves, all_c, result = _median_wall(lambda: trace_curves(sb), args.repeats)
    curves = result["curves"]
    dk = float(np.diff(sb.k_axis).mean())
    dp = float(np.diff(sb.phi0_axis).mean())
    gaps = np.concatenate(
        [np.maximum(np.abs(np.diff(c.k_hat)) / dk, np.abs(np.diff(c.angle_deg)) / dp) for c in curves]
    )  # fmt: skip
    n_points = sum(len(c) for c in curves)
    spacing = float(np.median(gaps))
    print(
        f"curves: {len(curves)} curves, {n_points} points in {t_curves:.2f} s (median of "
        f"{args.repeats}: {', '.join(f'{t:.2f}' for t in all_c)}); point spacing median "
        f"{spacing:.3f} cell, p95 {np.percentile(gaps, 95):.3f}, max {gaps.max():.3f}"
    )
    n_eq = math.ceil((args.n - 1) / spacing) + 1
    # the grid search costs the same per point at any size: measured on --sample-n lines per
    # axis (median of --repeats), scaled to n_eq² (a full n_eq² search would take minutes)
    n_s = min(n_eq, args.sample_n)
    k_axis = np.linspace(sb.k_axis[0], sb.k_axis[-1], n_s)
    p_axis = np.linspace(sb.phi0_axis[0], sb.phi0_axis[-1], n_s)
    t_sample, all_g, _ = _median_wall(
        lambda: _grid_search(k_axis, p_axis, sb.energy_hat, None, gr=sb.gr, policy=sb.policy),
        args.repeats,
    )
    per_point = t_sample / (n_s * n_s)
    t_grid = per_point * n_eq * n_eq
    print(
        f"grid search: {n_s}x{n_s} points in {t_sample:.2f} s (median of {args.repeats}: "
        f"{', '.join(f'{t:.2f}' for t in all_g)}), {per_point * 1e3:.3f} ms per point"
    )
    print(
        f"grid of equal boundary resolution: {n_eq}x{n_eq} = {n_eq * n_eq} points, "
        f"{t_grid:.1f} s at that cost per point"
    )
    print(
        f"ratio grid / curves: {t_grid / t_curves:.1f}x; grid / (sweep + curves): "
        f"{t_grid / (t_sweep + t_curves):.1f}x"
    )
    print(f"load average after {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
