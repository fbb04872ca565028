"""``groundrun map``: scan a (k̂, φ0 | α0, Ê) grid with an evaluator and save the dataset.

The command is a thin layer over :func:`pipeline.scan.run_scan`. Its default
evaluator is the periodic-solution evaluator
(``pipeline.maps.periodic:evaluate_chunk``, alias ``periodic``); any other
evaluator honouring the contract of :mod:`pipeline.scan.evaluator` runs with
``--evaluator module:function`` (``--evaluator admissible``: the cheap,
exact admissible-LTP evaluator). Evaluator options come from the settings
through the evaluator module's ``options_from_settings(settings)``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pipeline.fileio import hold_output_lock
from pipeline.maps.command import add_map_arguments, after_scan, settings_for_map
from pipeline.scan import EvaluatorError, resolve_evaluator, run_scan
from pipeline.scan.cli_args import (
    add_backend_arguments,
    add_grid_arguments,
    backend_from_args,
    check_scan_outputs,
    grid_from_args,
    sigterm_as_interrupt,
)
from pipeline.scan.grid import check_scan_size, format_bytes
from pipeline.settings import Settings

HELP = "scan a (k_hat, phi0|alpha0, E_hat) grid (resumable; local pool or dask) and save a NetCDF dataset"

DEFAULT_EVALUATOR = "periodic"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Grid, execution and output options (the first two shared with ``groundrun perturb --map``)."""
    add_grid_arguments(parser)
    add_backend_arguments(parser)
    parser.add_argument(
        "--out", metavar="FILE.nc", required=True, help="the NetCDF dataset to write"
    )
    parser.add_argument(
        "--evaluator",
        metavar="NAME",
        default=DEFAULT_EVALUATOR,
        help="'periodic' (default), 'admissible', or any importable 'module:function'",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="run a grid whose estimated memory exceeds this machine's, and replace an existing "
        "--out/--attack-out file that is not a groundrun scan (both refused otherwise)",
    )
    add_map_arguments(parser)


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Resolve the grid, backend and evaluator; run the scan; print where the dataset went."""
    grid = grid_from_args(args)
    backend = backend_from_args(args)
    settings, search_note = settings_for_map(args, settings, n_points=grid.n_points)
    try:
        evaluator = resolve_evaluator(args.evaluator, settings=settings)
    except EvaluatorError as exc:
        if args.evaluator != DEFAULT_EVALUATOR:
            raise
        raise EvaluatorError(
            f"{exc}; the periodic-solution evaluator is not installed, "
            "use --evaluator admissible or module:function"
        ) from None
    estimate = check_scan_size(grid, len(evaluator.variables), force=args.force)
    check_scan_outputs(
        {
            "--out": args.out,
            "--attack-out": args.attack_out,
            "--summary-json": args.summary_json,
        },
        {"--plots": args.plots, "--scan-dir": args.scan_dir},
        overwrite=args.force,
    )
    if not args.quiet:
        print(
            f"groundrun map: {grid.n_points} points ({' x '.join(map(str, grid.shape))}), "
            f"about {format_bytes(estimate)} of memory",
            file=sys.stderr,
        )
        if search_note is not None:
            print(f"groundrun map: {search_note}", file=sys.stderr)
    # numba and the solver load only when a command runs, not for `groundrun --help`
    from pipeline.maps.periodic import search_is_compiled

    if not args.quiet and args.evaluator == DEFAULT_EVALUATOR and not search_is_compiled():
        print(
            "groundrun map: compiling the solver in each worker (first run only; about half a minute; "
            "`groundrun warmup` does this ahead) ...",
            file=sys.stderr,
            flush=True,
        )
    out = Path(args.out)
    # one scan at a time writes a dataset (and its chunks): a second is refused at once
    with hold_output_lock(out.with_name(f".{out.name}.lock"), command="groundrun map", target=out):
        with sigterm_as_interrupt():
            report = run_scan(grid, evaluator, out=out, settings=settings, **backend)
        if not args.quiet:
            print(
                f"groundrun map: {grid.n_points} points in {report.n_chunks} chunks "
                f"({report.n_computed} computed, {report.n_reused} reused) -> {report.out}",
                file=sys.stderr,
            )
        after_scan(args, settings, grid, evaluator, backend)
    return 0
