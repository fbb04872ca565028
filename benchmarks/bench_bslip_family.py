"""Benchmark of the BSLIP family: map, balanced fixed point, 24³ variant map, stance fits.

Run: ``.venv/bin/python benchmarks/bench_bslip_family.py [--map] [--fit] [--repeats 5]``

- map: one Poincaré-map evaluation of the 7 %-lengthening member (fast path, process CPU
  time), the conservative member on the same path and the conservative solver's compiled
  map side by side, medians over four points of the domain;
- fixed point: ``balanced_fixed_point`` from the conservative orbit (fast path, CPU time);
- ``--map``: the 24³ map of the variant (``pipeline.maps.family_eval``) on the local
  process pool with 2 workers, wall time including pool start-up (target <= 60 s);
- ``--fit``: fitting every model of the family to the two stances of one synthetic trial
  (``pipeline.bslip.family.fit``), wall time (target <= 2 s).

Prints the processor and the load average: the machine is shared, so give the load with
every figure.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import processor_name

POINTS = [(5.3, 65.0, 10.0), (4.0, 60.0, 6.0), (6.5, 62.0, 9.0), (5.05, 64.4, 5.73)]


def _cpu(fun, args, n):
    t = time.process_time()
    for _ in range(n):
        fun(*args)
    return (time.process_time() - t) / n


def bench_map(repeats: int) -> None:
    from pipeline.bslip import fast as CF
    from pipeline.bslip import fixed_point
    from pipeline.bslip.family.fixed_point import balanced_fixed_point
    from pipeline.bslip.family.model import FamilyParams
    from pipeline.bslip.family.poincare import FastMap

    rows = []
    fp_times = []
    for k_hat, phi0, energy in POINTS:
        cons = fixed_point(k_hat, energy_hat=energy, phi0_deg=phi0)
        fam = balanced_fixed_point(
            FamilyParams(k_hat, epsilon=0.07), angle_deg=phi0, energy_hat=energy
        )
        if cons.status != "ok" or fam.status != "ok":
            print(f"skip {k_hat, phi0, energy}: {cons.status}, {fam.status}")
            continue
        variant = FastMap(fam.params, "aperture", phi0)
        plain = FastMap(FamilyParams(k_hat), "aperture", phi0)
        z_c = np.array([cons.x_rel_hat, cons.y_hat, cons.gr, math.radians(cons.td_angle_deg)])
        buffers = (np.empty(2), np.zeros(16, np.int64), np.zeros(16), np.zeros((16, 4)),
                   np.zeros((16, 2)))  # fmt: skip
        conservative_args = (cons.x_rel_hat, cons.y_hat, energy, 0, math.radians(phi0), k_hat,
                             False, 1e-11, 1e-12, 30.0, 0.1, 100000, *buffers)  # fmt: skip
        calls = [
            (variant.raw, (fam.z,)),
            (plain.raw, (z_c,)),
            (CF.poincare_map_nb, conservative_args),
        ]
        for fun, fargs in calls:
            fun(*fargs)
        per = [[_cpu(fun, fargs, 200) for fun, fargs in calls] for _ in range(repeats)]
        rows.append(np.median(np.array(per), axis=0))
        for _ in range(repeats):
            t = time.process_time()
            balanced_fixed_point(
                FamilyParams(k_hat, epsilon=0.07), angle_deg=phi0, energy_hat=energy
            )
            fp_times.append(time.process_time() - t)
    rows = np.array(rows)
    med = np.median(rows, axis=0)
    print(f"map, variant (eps 0.07, balancing c_hat): {med[0] * 1e6:.1f} us")
    print(f"map, conservative member of the family:   {med[1] * 1e6:.1f} us")
    print(
        f"map, conservative solver (bslip.fast):     {med[2] * 1e6:.1f} us  (family/conservative {med[1] / med[2]:.1f}x)"
    )
    print(
        f"balanced fixed point incl. conservative seed and DP: {statistics.median(fp_times) * 1e3:.2f} ms"
    )


def bench_scan() -> None:
    from pipeline.scan import make_grid, resolve_evaluator, run_scan

    grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=24)
    spec = resolve_evaluator("pipeline.maps.family_eval:evaluate_chunk", options={})
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        report = run_scan(
            grid, spec, out=Path(tmp) / "fam24.nc", backend="pool", workers=2, progress=False
        )
        wall = time.perf_counter() - t
    print(
        f"24^3 variant map, pool of 2 workers: {wall:.1f} s wall (evaluator {report.evaluator_seconds:.1f} s)"
    )


def bench_fit(repeats: int) -> None:
    from pipeline.bslip.family.fit import fit_trial_models, synthetic_stances

    # a trial of the paper's kind has two stances (two consecutive steps)
    data = [synthetic_stances(epsilon=0.05, seed=3), synthetic_stances(epsilon=0.05, seed=4)]
    fit_trial_models(data)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fit_trial_models(data)
        times.append(time.perf_counter() - t)
    print(
        f"fit all models to one trial's stances: {statistics.median(times):.2f} s wall (median of {repeats})"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--map", action="store_true", help="also the 24^3 variant map (~1 min)")
    parser.add_argument("--fit", action="store_true", help="also the stance fits")
    args = parser.parse_args()
    print(f"processor: {processor_name()}, load average: {os.getloadavg()}")
    bench_map(args.repeats)
    if args.fit:
        bench_fit(args.repeats)
    if args.map:
        bench_scan()
    print(f"load average at the end: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
