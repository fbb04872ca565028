"""Reader fuzzing with a large budget: seeded corruptions of real files through every reader.

Each case (truncation, flipped bytes, an inserted or deleted line, a number made text
or NaN; :mod:`tests.io.fuzzing`) must end in a ``DataError`` or a read. A case that
raises anything else is a crash. Each reader runs in a child process, so that a case
that kills it (a segmentation fault in a compiled library) or gives no answer within
``--case-timeout`` seconds (a hang, the child is killed) is counted as a crash too and
the cases after it still run. Prints one line per reader and the crashes. Exit
status 1 if any reader crashed.

Run: ``.venv/bin/python benchmarks/fuzz_readers.py [--cases 10000] [--reader lvm ...] [--seed 0]``
"""

from __future__ import annotations

import argparse
import multiprocessing
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _machine import processor_name as _processor

from tests.io.fuzzing import READERS, FuzzReport, fuzz_reader


def _fuzz_in_child(name: str, n_cases: int, first_case: int, seed: int, connection) -> None:
    # Before each case its number and the counts so far; at the end the whole report.
    with tempfile.TemporaryDirectory() as folder:
        report = fuzz_reader(
            name,
            n_cases,
            Path(folder),
            seed=seed,
            first_case=first_case,
            on_case=lambda case, so_far: connection.send(("case", case, so_far)),
        )
    connection.send(("report", None, report))


def fuzz_isolated(name: str, n_cases: int, *, seed: int, case_timeout: float) -> FuzzReport:
    """:func:`tests.io.fuzzing.fuzz_reader` in child processes, restarted after a fatal case."""
    context = multiprocessing.get_context("spawn")
    total = FuzzReport(name)
    first_case = 0
    while first_case < n_cases:
        receiver, sender = context.Pipe(duplex=False)
        child = context.Process(
            target=_fuzz_in_child, args=(name, n_cases, first_case, seed, sender), daemon=True
        )
        child.start()
        sender.close()
        case, so_far, fatal = None, FuzzReport(name), None
        while True:
            # the first message waits for the child's imports and seed reads too
            if not receiver.poll(case_timeout if case is not None else 10 * case_timeout):
                child.kill()
                fatal = f"no answer within {case_timeout:g} s (hang; the child was killed)"
                break
            try:
                kind, number, report = receiver.recv()
            except EOFError:
                child.join()
                code = child.exitcode
                cause = (
                    f"signal {signal.Signals(-code).name}"
                    if code and code < 0
                    else f"exit status {code}"
                )
                fatal = f"the reader's process died ({cause})"
                break
            if kind == "report":
                so_far = report
                break
            case, so_far = number, report
        child.join(timeout=10)
        total.cases += so_far.cases
        total.reads += so_far.reads
        total.data_errors += so_far.data_errors
        total.crashes += so_far.crashes
        if fatal is None:
            break
        if case is None:
            total.crashes.append(f"{name}: {fatal} before the first case")
            break
        total.cases += 1
        total.crashes.append(f"case {case}: {fatal}")
        first_case = case + 1
    return total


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
        report = fuzz_isolated(name, args.cases, seed=args.seed, case_timeout=args.case_timeout)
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
