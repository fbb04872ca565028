"""Reader fuzzing with a large budget: seeded corruptions of real files through every reader.

Each case (truncation, flipped bytes, an inserted or deleted line, a number made text
or NaN; :mod:`tests.io.fuzzing`) must end in a ``DataError`` or a read. A case that
raises anything else is a crash; one that runs longer than ``--case-timeout`` seconds
is a hang (also counted as a crash). Prints one line per reader and the crashes.
Exit status 1 if any reader crashed.

Run: ``.venv/bin/python benchmarks/fuzz_readers.py [--cases 10000] [--reader lvm ...] [--seed 0]``
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _machine import processor_name as _processor

from tests.io.fuzzing import READERS, fuzz_reader


class CaseHang(BaseException):
    """A case ran past the time limit (a BaseException: no reader's ``except Exception`` hides it)."""


def time_limit(seconds: float):
    @contextlib.contextmanager
    def guard():
        def expire(signum, frame):
            raise CaseHang(f"no answer within {seconds:g} s")

        previous = signal.signal(signal.SIGALRM, expire)
        signal.setitimer(signal.ITIMER_REAL, seconds)
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)

    return guard


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000, help="cases per reader")
    parser.add_argument("--reader", action="append", choices=sorted(READERS), default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--case-timeout", type=float, default=30.0)
    args = parser.parse_args(argv)
    print(f"machine: {_processor()}")
    total_crashes = 0
    for name in args.reader or sorted(READERS):
        began = time.perf_counter()
        with tempfile.TemporaryDirectory() as folder:
            report = fuzz_reader(
                name, args.cases, Path(folder), seed=args.seed, guard=time_limit(args.case_timeout)
            )
        seconds = time.perf_counter() - began
        total_crashes += len(report.crashes)
        print(
            f"{name:13s} cases {report.cases:6d}  reads {report.reads:6d}  "
            f"DataError {report.data_errors:6d}  crashes {len(report.crashes):3d}  "
            f"({seconds:.0f} s, {1000 * seconds / max(report.cases, 1):.1f} ms/case)",
            flush=True,
        )
        for crash in report.crashes[:20]:
            print(f"    {crash}")
    print(f"total crashes: {total_crashes}")
    return 1 if total_crashes else 0


if __name__ == "__main__":
    sys.exit(main())
