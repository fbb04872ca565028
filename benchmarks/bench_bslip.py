"""Benchmark: compiled BSLIP path vs plain scipy, side by side in one process on the same points.

Run: ``.venv/bin/python benchmarks/bench_bslip.py [--repeats N] [--quick]``

Prints the processor, then per parameter point and as medians over points:
- one Poincaré-map evaluation at the fixed point (fast path; scipy's solve_ivp DOP853
  rtol 1e-10 atol 1e-12 with terminal events, "plain scipy" = no step-size cap,
  and the reference path with the project's default max_step_size);
- one converged fixed point from the paper's seeding (ten starts, Newton to 1e-9 with
  forward-difference Jacobians; the search only, as in the original 100 ms baseline), and
  the full :func:`fixed_point` (search + acceptance + central-difference DP);
- a new process ready: ``import`` + cached compile + one fixed point (subprocess).
Ratios are plain-scipy time / fast time. Targets: map <= 25 µs, fixed point
<= 0.5 ms, ratios >= 200, new process < 2 s.
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import subprocess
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


def median_time(fn, repeats, inner=1):
    """Median CPU time of this process per call (s): robust on a shared machine, where wall
    time also counts the time the scheduler gives to other processes."""
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(inner):
            fn()
        times.append((time.process_time() - t0) / inner)
    return statistics.median(times)


def search_fast(k, phi0, e, opt, symmetric=False):
    """The fast path's search from the paper's seeds, as :func:`fixed_point` runs it
    (``fast.newton_nb`` per seed, the paper's 2-D Newton); ``symmetric=True``: the
    alternative ``fast.symmetric_newton_nb`` (secant on the symmetric residual first)."""
    from pipeline.bslip import fast
    from pipeline.bslip.model import paper_seeds

    out = np.empty(2)
    n = 16
    logs = (np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros((n, 4)), np.zeros((n, 2)))
    args = (
        e, 0, math.radians(phi0), k, 1e-9, 30, opt["newton_fd_step"], opt["fast_rtol"],
        opt["fast_atol"], opt["max_step_time"], opt["max_step_size"],
        opt["max_integrator_steps"], out, *logs,
    )  # fmt: skip
    for y in paper_seeds(k, e):
        if symmetric:
            st, it, _ = fast.symmetric_newton_nb(float(y), *args)
        else:
            st, it, _ = fast.newton_nb(0.0, float(y), *args)
        if st == 0 and it >= 0:
            return out.copy()
    return None


def search_scipy(k, phi0, e, opt, h_max, counter):
    from pipeline.bslip import reference
    from pipeline.bslip.model import ltp_speed, paper_seeds

    angle = math.radians(phi0)

    def p(xr, yy):
        counter["maps"] += 1
        v = ltp_speed(xr, yy, e, k)
        if not math.isfinite(v):
            return None
        r = reference.step(
            [xr, yy, v, 0.0], 0.0, 0.0, 0.0, policy_code=0, angle=angle, l0=k, allow_flight=True,
            mode=0, rtol=1e-10, atol=1e-12, t_max=opt["max_step_time"], h_max=h_max,
        )  # fmt: skip
        counter["rhs"] += r.n_rhs
        if r.status != 0:
            return None
        return np.array([r.state[0] - r.events[-1][3][0], r.state[1]])

    h = opt["newton_fd_step"]
    for y in paper_seeds(k, e):
        s = np.array([0.0, float(y)])
        for _ in range(31):
            ps = p(*s)
            if ps is None:
                break
            f = ps - s
            if np.max(np.abs(f)) < 1e-9:
                return s
            px, py = p(s[0] + h, s[1]), p(s[0], s[1] + h)
            if px is None or py is None:
                break
            J = np.column_stack([(px - ps) / h, (py - ps) / h]) - np.eye(2)
            s = s - np.linalg.solve(J, f)
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats per measurement")
    parser.add_argument("--quick", action="store_true", help="two points, three repeats")
    args = parser.parse_args()
    points = POINTS[:2] if args.quick else POINTS
    repeats = 3 if args.quick else args.repeats

    from pipeline.bslip import fast
    from pipeline.bslip.fixed_point import fixed_point
    from pipeline.bslip.options import SolverOptions
    from pipeline.bslip.poincare import map_raw

    opt = SolverOptions.default().to_dict()
    print(
        f"processor: {processor_name()}  (python {platform.python_version()}, {platform.machine()})"
    )
    print(
        "medians of process CPU time over repeats; on a shared machine the figures are upper bounds"
    )
    t0 = time.perf_counter()
    fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0)  # load the cached kernels
    print(f"first call in this process (cache load): {time.perf_counter() - t0:.2f} s")

    rows = []
    for k, phi0, e in points:
        fp = fixed_point(k, energy_hat=e, phi0_deg=phi0)
        assert fp.ok, (k, phi0, e, fp.status)
        x, y = fp.x_rel_hat, fp.y_hat
        angle = math.radians(phi0)
        n = 16
        logs = (np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros((n, 4)), np.zeros((n, 2)))
        out = np.empty(2)

        def fast_map(x=x, y=y, k=k, e=e, angle=angle, out=out, logs=logs):
            fast.poincare_map_nb(
                x, y, e, 0, angle, k, True, opt["fast_rtol"], opt["fast_atol"],
                opt["max_step_time"], opt["max_step_size"], opt["max_integrator_steps"], out, *logs,
            )  # fmt: skip

        counter = {"maps": 0, "rhs": 0}
        from pipeline.bslip import reference
        from pipeline.bslip.model import ltp_speed

        v = ltp_speed(x, y, e, k)

        def scipy_map(h_max, x=x, y=y, v=v, k=k, angle=angle, counter=counter):
            r = reference.step(
                [x, y, v, 0.0], 0.0, 0.0, 0.0, policy_code=0, angle=angle, l0=k,
                allow_flight=True, mode=0, rtol=1e-10, atol=1e-12, h_max=h_max,
            )  # fmt: skip
            counter["rhs"] += r.n_rhs
            counter["maps"] += 1

        t_fast_map = median_time(fast_map, repeats, inner=200)
        t_scipy_map = median_time(lambda: scipy_map(math.inf), repeats)
        rhs_per_map = counter["rhs"] / counter["maps"]
        t_ref_map = median_time(lambda: scipy_map(opt["max_step_size"]), repeats)
        st, *_ = map_raw(x, y, energy_hat=e, k_hat=k, policy_code=0, angle=angle)
        assert st == 0

        t_fast_fp = median_time(
            lambda k=k, phi0=phi0, e=e: search_fast(k, phi0, e, opt), repeats, inner=20
        )
        t_symmetric_fp = median_time(
            lambda k=k, phi0=phi0, e=e: search_fast(k, phi0, e, opt, symmetric=True),
            repeats,
            inner=20,
        )
        found = search_fast(k, phi0, e, opt, symmetric=True)
        assert found is not None and max(abs(found[0] - x), abs(found[1] - y)) < 1e-9
        counter = {"maps": 0, "rhs": 0}
        t_scipy_fp = median_time(
            lambda k=k, phi0=phi0, e=e, c=counter: search_scipy(k, phi0, e, opt, math.inf, c),
            max(3, repeats // 2),
        )
        maps_per_fp = counter["maps"] / max(3, repeats // 2)
        t_fast_full = median_time(lambda k=k, phi0=phi0, e=e: fixed_point(k, energy_hat=e, phi0_deg=phi0), repeats, inner=10)  # fmt: skip
        rows.append(
            (k, phi0, e, t_fast_map, t_scipy_map, t_ref_map, rhs_per_map, t_fast_fp, t_scipy_fp, maps_per_fp, t_fast_full, t_symmetric_fp)
        )  # fmt: skip

    print()
    print(
        f"{'k_hat':>6} {'phi0':>6} {'E':>5} | {'map fast':>9} {'scipy':>8} {'ratio':>6} {'ref*':>8} {'rhs':>5} |"
        f" {'fp fast':>8} {'scipy':>8} {'ratio':>6} {'maps':>5} | {'fixed_point()':>13} | {'fp symmetric':>13} {'ratio':>6}"
    )
    for k, phi0, e, tfm, tsm, trm, rhs, tff, tsf, maps, tfull, tnf in rows:
        print(
            f"{k:6.2f} {phi0:6.2f} {e:5.1f} | {tfm * 1e6:7.1f}us {tsm * 1e3:6.2f}ms {tsm / tfm:6.0f} {trm * 1e3:6.2f}ms {rhs:5.0f} |"
            f" {tff * 1e3:6.3f}ms {tsf * 1e3:6.1f}ms {tsf / tff:6.0f} {maps:5.1f} | {tfull * 1e3:11.3f}ms |"
            f" {tnf * 1e3:11.3f}ms {tsf / tnf:6.0f}"
        )
    med = [statistics.median(col) for col in zip(*rows)]
    print(
        f"median              | {med[3] * 1e6:7.1f}us {med[4] * 1e3:6.2f}ms {med[4] / med[3]:6.0f} {med[5] * 1e3:6.2f}ms {med[6]:5.0f} |"
        f" {med[7] * 1e3:6.3f}ms {med[8] * 1e3:6.1f}ms {med[8] / med[7]:6.0f} {med[9]:5.1f} | {med[10] * 1e3:11.3f}ms |"
        f" {med[11] * 1e3:11.3f}ms {med[8] / med[11]:6.0f}"
    )
    print("ref* = reference path with the default max_step_size; rhs = scipy RHS calls per map;")
    print("maps = scipy map evaluations per converged fixed point (search from the paper's seeds)")
    print(
        "fp fast = fast.newton_nb per seed (the paper's 2-D Newton), as fixed_point() runs it;\n"
        "fp symmetric = the alternative fast.symmetric_newton_nb per seed (secant on the symmetric"
        " residual, then 2-D Newton; not the default), ratio against the same scipy search"
    )

    code = (
        "import time; t=time.perf_counter(); from pipeline.bslip import fixed_point; "
        "r=fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0); print(time.perf_counter()-t)"
    )
    import resource

    walls, cpus, inner = [], [], []
    for _ in range(3):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        res = subprocess.run(
            [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
        )
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        inner.append(float(res.stdout.strip()))
    print(
        "\nnew process ready (interpreter + import + cached compile + one fixed point): "
        f"median {statistics.median(walls):.2f} s wall, {statistics.median(cpus):.2f} s CPU; "
        f"import + first fixed point inside it {statistics.median(inner):.2f} s wall"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
