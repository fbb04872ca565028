"""Execution options shared by the batch commands (``run``, ``process``).

Trials run on the scan engine's backends (:func:`pipeline.scan.engine.open_backend`):
a local process pool by default, or Dask. The options are the scan commands' own
(:mod:`pipeline.scan.cli_args`), with ``--processes`` for the pool's size.
"""

from __future__ import annotations

import argparse

from pipeline.scan.cli_args import add_backend_arguments, execution_from_args

__all__ = ["add_execution_arguments", "execution_from_args"]


def add_execution_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--processes``, ``--workers`` and ``--scheduler``.

    ``execution_from_args`` turns them into the ``backend``, ``workers`` and
    ``scheduler`` keyword arguments of :func:`pipeline.workflow.batch.process_trials`.
    """
    add_backend_arguments(parser, scan_dir=False, pool_size=True, quiet=False)
