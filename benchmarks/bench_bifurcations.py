"""Benchmark: exact (variational) vs finite-difference derivatives, side by side in one process.

Run: ``.venv/bin/python benchmarks/bench_bifurcations.py [--repeats N] [--boundary]``

Per fixed-aperture parameter point and as medians over points (CPU time of this process):

- DP at the fixed point: exact (:func:`pipeline.bslip.variational.exact_jacobian`) vs
  central differences (four maps, :func:`pipeline.bslip.fixed_point.linearized_map`);
- the full :func:`fixed_point` (paper seeding, acceptance, DP) with ``derivatives="exact"``
  (Newton and DP from the variational equations) vs ``"finite_difference"`` (today's
  forward-difference Newton and central-difference DP). Target: exact <= 2x FD.

Accuracy: the eigenvalues of DP by each method against the exact DP at tight tolerances
(map rtol 1e-13, variational 1e-13), in correct significant digits, -log10(|Δλ| / |λ|).
The variational DP's tolerance check (1e-10 vs 1e-13) shows how many of its digits are
converged; finite differences at the project's h = 1e-5 and at the best h of 1e-3..1e-7.

With ``--boundary``: the complete boundary set of one (k̂, φ0) slice
(:func:`pipeline.maps.boundary.trace_slice`) against the grid method, timed.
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

POINTS = [  # (k_hat, phi0_deg, energy_hat), fixed-aperture points with fixed points
    (5.3, 65.0, 10.0),
    (4.0, 71.25, 9.6),
    (6.0, 62.5, 12.3),
    (8.0, 53.75, 12.3),
    (2.0, 80.0, 6.9),
    (10.0, 53.75, 15.0),
]
ATTACK_POINTS = [(5.556, 55.0, 6.0), (2.889, 25.0, 4.5), (5.3, 49.85, 10.0)]


def median_time(fn, repeats, inner=1):
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(inner):
            fn()
        times.append((time.process_time() - t0) / inner)
    return statistics.median(times)


def _digits(lam, ref):
    err = max(min(abs(a - b) for b in ref) for a in lam)
    scale = max(abs(z) for z in ref)
    # 16 digits = agreement to rounding (both computations identical)
    return 16.0 if err == 0 else min(16.0, -math.log10(err / scale))


def accuracy(points, policy):
    from pipeline.bslip import fixed_point
    from pipeline.bslip.fixed_point import linearized_map
    from pipeline.bslip.variational import exact_jacobian

    tight = {"rtol": 1e-13, "atol": 1e-14}
    rows = []
    for k, ang, e in points:
        kw = {"phi0_deg": ang} if policy == 0 else {"policy": "attack", "alpha0_deg": ang}
        fp = fixed_point(k, energy_hat=e, **kw)
        if not fp.ok:
            continue
        args = dict(k_hat=k, energy_hat=e, policy_code=policy, angle=math.radians(ang))
        _, J_ref, _ = exact_jacobian(fp.x_rel_hat, fp.y_hat, tol=1e-13, **args, **tight)
        ref = np.linalg.eigvals(J_ref)
        _, J_ex, _ = exact_jacobian(fp.x_rel_hat, fp.y_hat, **args)
        _, J_ex_loose, _ = exact_jacobian(fp.x_rel_hat, fp.y_hat, tol=1e-10, **args)
        _, J_fd = linearized_map(fp.x_rel_hat, fp.y_hat, step=1e-5, **args)
        best = -math.inf
        for h in (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 1e-7):
            _, J_h = linearized_map(fp.x_rel_hat, fp.y_hat, step=h, **args)
            best = max(best, _digits(np.linalg.eigvals(J_h), ref))
        rows.append(
            (
                (k, ang, e),
                _digits(np.linalg.eigvals(J_ex), ref),
                _digits(np.linalg.eigvals(J_ex_loose), ref),
                _digits(np.linalg.eigvals(J_fd), ref),
                best,
                fp.abs_lambda,
            )
        )
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--boundary", action="store_true")
    args = parser.parse_args()
    from pipeline.bslip import fixed_point
    from pipeline.bslip.fixed_point import linearized_map
    from pipeline.bslip.variational import exact_jacobian

    print(f"processor: {processor_name()}; load average {os.getloadavg()}")
    for k, phi0, e in POINTS[:1]:  # compile / warm
        fp = fixed_point(k, energy_hat=e, phi0_deg=phi0)
        fixed_point(k, energy_hat=e, phi0_deg=phi0, derivatives="finite_difference")
    dp_ex, dp_fd, fp_ex, fp_fd = [], [], [], []
    print("point (k, phi0, E)        DP exact  DP central   fixed_point exact  FD    ratio")
    for k, phi0, e in POINTS:
        fp = fixed_point(k, energy_hat=e, phi0_deg=phi0)
        a = dict(k_hat=k, energy_hat=e, policy_code=0, angle=math.radians(phi0))

        def dp_exact(fp=fp, a=a):
            return exact_jacobian(fp.x_rel_hat, fp.y_hat, **a)

        def dp_central(fp=fp, a=a):
            return linearized_map(fp.x_rel_hat, fp.y_hat, **a)

        def fp_exact(k=k, e=e, phi0=phi0):
            return fixed_point(k, energy_hat=e, phi0_deg=phi0, search="paper")

        def fp_finite(k=k, e=e, phi0=phi0):
            return fixed_point(
                k, energy_hat=e, phi0_deg=phi0, search="paper", derivatives="finite_difference"
            )

        t_dx = median_time(dp_exact, args.repeats, 5)
        t_df = median_time(dp_central, args.repeats, 5)
        t_fx = median_time(fp_exact, args.repeats, 3)
        t_ff = median_time(fp_finite, args.repeats, 3)
        dp_ex.append(t_dx)
        dp_fd.append(t_df)
        fp_ex.append(t_fx)
        fp_fd.append(t_ff)
        print(
            f"({k:5.2f}, {phi0:5.2f}, {e:5.2f})   {t_dx * 1e6:7.1f} µs {t_df * 1e6:7.1f} µs"
            f"   {t_fx * 1e3:7.3f} ms  {t_ff * 1e3:6.3f} ms  {t_fx / t_ff:5.2f}"
        )
    print(
        f"median                    {statistics.median(dp_ex) * 1e6:7.1f} µs "
        f"{statistics.median(dp_fd) * 1e6:7.1f} µs   {statistics.median(fp_ex) * 1e3:7.3f} ms  "
        f"{statistics.median(fp_fd) * 1e3:6.3f} ms  "
        f"{statistics.median(np.divide(fp_ex, fp_fd)):5.2f}  (target <= 2)"
    )
    print("\neigenvalue accuracy, correct digits (reference: exact DP at rtol 1e-13)")
    print("point                       exact  exact@1e-10  FD h=1e-5  FD best h   |λ|")
    for policy, pts in ((0, POINTS), (1, ATTACK_POINTS)):
        for p, d_ex, d_loose, d_fd, d_best, lam in accuracy(pts, policy):
            print(
                f"{'aperture' if policy == 0 else 'attack  '} {p!s:24} {d_ex:5.1f}  {d_loose:8.1f}"
                f"   {d_fd:8.1f}  {d_best:8.1f}  {lam:7.3f}"
            )
    if args.boundary:
        from pipeline.maps.boundary import benchmark_slice

        benchmark_slice()
    print(f"load average at the end {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
