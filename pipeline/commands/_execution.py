"""Execution options shared by the batch commands (``run``, ``process``).

Trials run on the scan engine's backends (:func:`pipeline.scan.engine.open_backend`):
a local process pool by default, or Dask. The options are the scan commands' own
(:mod:`pipeline.scan.cli_args`), with ``--processes`` for the pool's size.
"""

from __future__ import annotations

import argparse
import sys
import time

from pipeline.scan.cli_args import add_backend_arguments, execution_from_args

__all__ = [
    "StageReporter",
    "add_execution_arguments",
    "execution_from_args",
    "print_trial_diagnostics",
]


def add_execution_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--processes``, ``--workers`` and ``--scheduler``.

    ``execution_from_args`` turns them into the ``backend``, ``workers`` and
    ``scheduler`` keyword arguments of :func:`pipeline.workflow.batch.process_trials`.
    """
    add_backend_arguments(parser, scan_dir=False, pool_size=True, quiet=False)


class StageReporter:
    """Prints each stage of a batch on stderr as it begins, and how long the last one took.

    ``begin(description)`` is the ``on_stage`` callback of
    :func:`pipeline.workflow.run.run_batch`; ``end()`` closes the last stage. A stage
    of a second or more gets its duration, so that nothing long happens silently.
    """

    def __init__(self, *, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream
        self._current: tuple[str, float] | None = None

    def begin(self, description: str) -> None:
        self.end()
        self._current = (description, time.monotonic())
        self._print(f"{description} ...")

    def end(self) -> None:
        if self._current is None:
            return
        description, started = self._current
        self._current = None
        seconds = time.monotonic() - started
        if seconds >= 1.0:
            self._print(f"{description}: done in {seconds:.1f} s")

    def _print(self, line: str) -> None:
        if self.enabled:
            print(line, file=self.stream or sys.stderr, flush=True)


def print_trial_diagnostics(trials, failed, *, stream=None) -> None:
    """Each trial's warnings and each failed trial's error on stderr, one line each.

    The diagnostics of ``groundrun run`` and ``groundrun process``, as ``groundrun validate``
    prints its own: ``warning: TRIAL_ID: ...`` for every warning and diagnostic beyond its
    threshold (``trials.csv``'s ``warnings`` and ``diagnostic_warnings``), ``failed: ...``
    for every trial that could not be processed (``failed.csv``). ``--quiet`` never hides
    them.
    """
    stream = stream or sys.stderr
    for row in trials.itertuples():
        for column in ("warnings", "diagnostic_warnings"):
            text = getattr(row, column, "")
            if isinstance(text, str):
                for warning in filter(None, text.split("; ")):
                    print(f"warning: {row.trial_id}: {warning}", file=stream)
    for row in failed.itertuples():
        where = f"{row.trial_dir}: " if row.trial_dir and not str(row.error).startswith(str(row.trial_dir)) else ""  # fmt: skip
        print(f"failed: {where}{row.error}", file=stream)
