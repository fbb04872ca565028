"""Execution options shared by the batch commands (``run``, ``process``).

Trials run on the scan engine's backends (:func:`pipeline.scan.engine.open_backend`):
a local process pool by default, or Dask.
"""

from __future__ import annotations

import argparse
from typing import Any


def add_execution_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--processes``, ``--workers`` and ``--scheduler``."""
    group = parser.add_argument_group("execution (default: a local process pool on all cores)")
    group.add_argument("--processes", type=int, metavar="N", help="size of the local process pool")
    backend = group.add_mutually_exclusive_group()
    backend.add_argument(
        "--workers", type=int, metavar="N", help="start a dask LocalCluster of N worker processes"
    )
    backend.add_argument(
        "--scheduler", metavar="ADDR", help="use a running dask scheduler, e.g. tcp://HOST:8786"
    )


def execution_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """``backend``, ``workers`` and ``scheduler`` keyword arguments for :func:`pipeline.workflow.batch.process_trials`."""
    from pipeline.errors import UsageError

    for name in ("processes", "workers"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise UsageError(f"--{name} must be at least 1; got {value}")
    if args.workers is not None or args.scheduler is not None:
        return {"backend": "dask", "workers": args.workers, "scheduler": args.scheduler}
    return {"backend": "pool", "workers": args.processes, "scheduler": None}
