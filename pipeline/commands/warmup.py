"""``groundrun warmup``: compile the solver once after installing, so that no command waits for it."""

from __future__ import annotations

import argparse
import sys
import time

from pipeline.settings import Settings

HELP = "compile the solver's numba kernels once after installing (about half a minute on 2 cores; later commands load them in a second)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--quiet``."""
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Compile or load each kernel group, saying which and how long it took."""
    # numba loads only when a command runs, not for `groundrun --help`
    from pipeline.maps.warmup import warm_up

    def report(line: str) -> None:
        print(f"groundrun warmup: {line}", file=sys.stderr, flush=True)

    began = time.perf_counter()
    warm_up(None if args.quiet else report)
    if not args.quiet:
        report(f"done in {time.perf_counter() - began:.1f} s; the compiled kernels are cached")
    return 0
