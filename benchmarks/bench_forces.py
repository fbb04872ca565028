"""Benchmark: read + calibrate + synchronize one trial's force data.

One synthetic trial in the lab's format: an LVM file in volts with decimal
commas, 2 plates x 6 channels + a trigger channel, 2 s at 1 kHz; calibration by
6 x 6 matrices, bias window, CoP; then synchronization by the trigger onto
1.5 s of 1 kHz kinematic frames (a half-sample offset, so the forces are
resampled). Target: <= 50 ms median, imports excluded.

Run: ``.venv/bin/python benchmarks/bench_forces.py [--repeats N]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np
from _machine import processor_name as _processor
from tests.ingest.plate_fixtures import write_trial

from pipeline.settings import load_settings
from pipeline.timeseries import TimeSeries
from pipeline.trial import load_trial
from pipeline.workflow.forces import load_trial_forces
from pipeline.workflow.load import synchronize_trial

TARGET_S = 0.050


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args(argv)
    settings = load_settings()
    frames = np.arange(1500) + 1
    kinematics = TimeSeries(
        (frames - 1) / 1000.0, {"hip_r": np.zeros((frames.size, 3))}, info={"frames": frames}
    )
    with tempfile.TemporaryDirectory() as tmp:
        folder = write_trial(Path(tmp) / "Q1_T03")

        def once():
            trial = load_trial(folder)
            plates = load_trial_forces(trial, settings)
            return synchronize_trial(trial, kinematics, plates, settings)

        result = once()  # warm-up: caches the schema, imports npTDMS-free paths
        timings = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            once()
            timings.append(time.perf_counter() - start)
        # Split the stages once for the report.
        trial = load_trial(folder)
        t0 = time.perf_counter()
        plates = load_trial_forces(trial, settings)
        t1 = time.perf_counter()
        synchronize_trial(trial, kinematics, plates, settings)
        t2 = time.perf_counter()
    median = statistics.median(timings)
    print(f"processor: {_processor()}")
    print(
        f"read + calibrate + sync, 2 plates x 6 ch x 2 s @ 1 kHz (LVM, volts): median {median * 1e3:.1f} ms "
        f"over {args.repeats} runs (min {min(timings) * 1e3:.1f}, max {max(timings) * 1e3:.1f}); target <= {TARGET_S * 1e3:.0f} ms"
    )
    print(
        f"  one run split: load_trial_forces {1e3 * (t1 - t0):.1f} ms, synchronize_trial {1e3 * (t2 - t1):.1f} ms; "
        f"resampling {result.resampling!r}, offset {result.force_offset_s * 1e3:.3f} ms"
    )
    return 0 if median <= TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
